#include <imucal/service/shard.hpp>

#include <fnmatch.h>

#include <charconv>
#include <optional>

namespace imucal::service {

namespace {

std::optional<std::uint64_t> number(std::string_view t) {
  std::uint64_t v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec != std::errc() || end != t.data() + t.size()) return std::nullopt;
  return v;
}

}  // namespace

Result<ShardFilter, std::string> ShardFilter::parseShard(std::string_view text) {
  const std::string quoted = "--shard '" + std::string(text) + "'";
  const auto slash = text.find('/');
  if (slash == std::string_view::npos) return Unexpected{std::string(quoted + ": expected i/n (e.g. 0/2: the first of two shards)")};
  const auto i = number(text.substr(0, slash));
  const auto n = number(text.substr(slash + 1));
  if (!i || !n) return Unexpected{std::string(quoted + ": i and n must be whole numbers (i/n, e.g. 0/2)")};
  if (*n < 1 || *n > 65536) return Unexpected{std::string(quoted + ": n must be 1..65536 shards")};
  if (*i >= *n) return Unexpected{std::string(quoted + ": i must be 0.." + std::to_string(*n - 1) + " (shards count from 0)")};
  ShardFilter f;
  f.index_ = *i;
  f.count_ = *n;
  f.text_ = std::to_string(*i) + "/" + std::to_string(*n);
  return f;
}

Result<ShardFilter, std::string> ShardFilter::parseGlobs(std::string_view text) {
  ShardFilter f;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string_view g = text.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    if (g.empty()) return Unexpected{std::string("--sensors '" + std::string(text) + "': an empty pattern (GLOB[,GLOB...])")};
    f.globs_.emplace_back(g);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  f.text_ = "glob:" + std::string(text);
  return f;
}

bool ShardFilter::owns(std::string_view sensor_id) const {
  if (count_ != 0) return fnv1a64(sensor_id) % count_ == index_;
  if (globs_.empty()) return true;
  const std::string id(sensor_id);  // fnmatch needs the terminating NUL
  for (const std::string& g : globs_) {
    if (::fnmatch(g.c_str(), id.c_str(), 0) == 0) return true;
  }
  return false;
}

std::string ShardFilter::describe() const { return text_; }

}  // namespace imucal::service
