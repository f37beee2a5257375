#include <imucal/service/state_compact.hpp>

#include <imucal/service/json_guard.hpp>
#include <imucal/service/text.hpp>
#include <imucal/version.hpp>

#include "state_doc.hpp"

#include <nlohmann/json.hpp>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include <fcntl.h>
#include <unistd.h>

namespace imucal::service {

namespace {

using json = nlohmann::json;

/// The self-described CBOR tag 55799 (RFC 8949, 3.4.6): the first bytes of every compact file.
constexpr std::string_view kMagic = "\xd9\xd9\xf7";

std::string at(std::size_t pos) { return "byte " + std::to_string(pos); }

std::uint64_t randomGeneration() {
  std::random_device rd;
  std::uint64_t g = 0;
  while (g == 0) g = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  return g;
}

/// The CBOR of doc with its checksum (over the CBOR of doc without it), behind the magic.
std::string sealed(json doc) {
  const std::vector<std::uint8_t> body = json::to_cbor(doc);
  doc["checksum"] = detail::checksumOf(std::string_view(reinterpret_cast<const char*>(body.data()), body.size()));
  const std::vector<std::uint8_t> all = json::to_cbor(doc);
  std::string out(kMagic);
  out.append(reinterpret_cast<const char*>(all.data()), all.size());
  return out;
}

/// Parses one sealed document (magic, a scanned CBOR item of exactly bytes.size(), the checksum);
/// the error starts with where. checksum_bad: set when only the checksum is wrong.
Result<json, std::string> unseal(std::string_view bytes, const std::string& where, const char* format,
                                 bool* checksum_bad = nullptr) {
  if (bytes.substr(0, kMagic.size()) != kMagic) return Unexpected{where + ": not a compact imucal state (no CBOR tag 55799 at its start)"};
  const std::string_view item = bytes.substr(kMagic.size());
  auto size = cborItemSize(bytes, kMaxJsonDepth, kMagic.size());  // offsets in messages: of the file
  if (!size) return Unexpected{where + ": not valid CBOR (truncated or corrupt?): " + size.error()};
  if (size.value() != item.size()) {
    return Unexpected{where + ": " + std::to_string(item.size() - size.value()) + " bytes after the document at " +
                      at(kMagic.size() + size.value())};
  }
  json doc;
  try {
    doc = json::from_cbor(item.begin(), item.end());
  } catch (const std::exception& e) {
    return Unexpected{where + ": not valid CBOR (truncated or corrupt?): " + jsonErrorText(e)};
  }
  if (auto why = detail::formatProblem(doc, format, where)) return Unexpected{*why};
  auto c = doc.find("checksum");
  if (c == doc.end() || !c->is_string()) return Unexpected{where + ": no checksum"};
  const std::string stored = c->get<std::string>();
  json body = doc;
  body.erase("checksum");
  const std::vector<std::uint8_t> cbor = json::to_cbor(body);
  const std::string actual = detail::checksumOf(std::string_view(reinterpret_cast<const char*>(cbor.data()), cbor.size()));
  if (stored != actual) {
    if (checksum_bad) *checksum_bad = true;
    return Unexpected{where + ": checksum mismatch (stored " + printableBytes(stored) + ", content " + actual +
                      "): the file was modified or damaged"};
  }
  return doc;
}

Result<std::uint64_t, std::string> generationOf(const json& doc, const std::string& where) {
  auto g = doc.find("generation");
  if (g == doc.end() || !g->is_number_unsigned() || g->get<std::uint64_t>() == 0) {
    return Unexpected{where + ": generation: missing or not a positive integer"};
  }
  return g->get<std::uint64_t>();
}

/// The writer and settings fields of a document.
Result<json, std::string> headDocument(const std::string& writer_unused, const OnlineSettings& settings) {
  (void)writer_unused;
  auto s = detail::settingsDocument(settings);
  if (!s) return Unexpected{s.error()};
  return json{{"writer", kVersionText}, {"settings", std::move(s).value()}};
}

std::optional<std::string> appendAll(int fd, std::string_view body) {
  std::size_t off = 0;
  while (off < body.size()) {
    const ssize_t n = ::write(fd, body.data() + off, body.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      return std::string("write failed: ") + std::strerror(errno);
    }
    off += static_cast<std::size_t>(n);
  }
  return std::nullopt;
}

}  // namespace

bool isCompactStatePath(std::string_view path) {
  constexpr std::string_view ext = ".cbor";
  return path.size() > ext.size() && path.substr(path.size() - ext.size()) == ext;
}

bool isCompactState(std::string_view bytes) { return bytes.substr(0, kMagic.size()) == kMagic; }

std::string compactJournalPath(const std::string& path) { return path + ".journal"; }

Result<std::size_t, std::string> cborItemSize(std::string_view b, int max_depth, std::size_t from) {
  std::size_t pos = from;
  std::vector<std::uint64_t> open{1};  // items still to read in each open array or map (the top: 1)
  while (!open.empty()) {
    if (open.back() == 0) {
      open.pop_back();
      continue;
    }
    --open.back();
    if (pos >= b.size()) return Unexpected{"truncated at " + at(pos)};
    const std::size_t head = pos;
    const auto byte = static_cast<std::uint8_t>(b[pos++]);
    const int major = byte >> 5;
    const int info = byte & 31;
    std::uint64_t arg = static_cast<std::uint64_t>(info);
    if (info >= 24 && info <= 27) {
      const std::size_t n = std::size_t{1} << (info - 24);
      if (b.size() - pos < n) return Unexpected{"truncated at " + at(head)};
      arg = 0;
      for (std::size_t i = 0; i < n; ++i) arg = (arg << 8) | static_cast<std::uint8_t>(b[pos++]);
    } else if (info == 31) {
      return Unexpected{"an indefinite length at " + at(head) + " (imucal writes none)"};
    } else if (info > 27) {
      return Unexpected{"a reserved value at " + at(head)};
    }
    switch (major) {
      case 0:
        break;
      case 1:
        if (arg > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
          return Unexpected{"a negative integer beyond 64 bits at " + at(head)};
        }
        break;
      case 2:
      case 3:
        if (b.size() - pos < arg) return Unexpected{"truncated in the string at " + at(head)};
        if (major == 3) {
          std::string_view s = b.substr(pos, static_cast<std::size_t>(arg));
          while (!s.empty()) {
            const std::ptrdiff_t n = utf8SequenceLength(s);
            if (n <= 0) return Unexpected{"a text that is not valid UTF-8 at " + at(head)};
            s.remove_prefix(static_cast<std::size_t>(n));
          }
        }
        pos += static_cast<std::size_t>(arg);
        break;
      case 4:
      case 5: {
        if (static_cast<int>(open.size()) > max_depth) {
          return Unexpected{"nested deeper than " + std::to_string(max_depth) + " levels at " + at(head)};
        }
        const std::uint64_t items = major == 4 ? arg : 2 * arg;
        if ((major == 5 && arg > std::numeric_limits<std::uint64_t>::max() / 2) || items > b.size() - pos) {
          return Unexpected{"truncated: " + std::to_string(arg) + (major == 4 ? " entries" : " pairs") +
                            " announced at " + at(head) + ", fewer bytes left"};
        }
        open.push_back(items);
        break;
      }
      case 6:
        return Unexpected{"a tag at " + at(head) + " (imucal writes none inside)"};
      default:  // 7: false, true, null and floats only
        if (!(info == 20 || info == 21 || info == 22 || info == 25 || info == 26 || info == 27)) {
          return Unexpected{"a simple value imucal does not write at " + at(head)};
        }
        break;
    }
  }
  return pos - from;
}

Result<std::string, std::string> encodeCompactState(const ServiceState& state, std::uint64_t generation) {
  json sensors = json::array();
  for (std::size_t i = 0; i < state.sensors.size(); ++i) {
    auto one = detail::sensorDocument(state.sensors[i], i);
    if (!one) return Unexpected{one.error()};
    sensors.push_back(std::move(one).value());
  }
  auto head = headDocument(state.writer, state.settings);
  if (!head) return Unexpected{head.error()};
  json doc = std::move(head).value();
  doc["format"] = kStateFormat;
  doc["generation"] = generation != 0 ? generation : randomGeneration();
  doc["sensors"] = std::move(sensors);
  return sealed(std::move(doc));
}

Result<ServiceState, std::string> decodeCompactState(std::string_view bytes, const std::string& where,
                                                     std::uint64_t* generation) {
  if (bytes.size() > kMaxStateFileBytes) return Unexpected{where + ": larger than a state file may be"};
  auto doc = unseal(bytes, where, kStateFormat);
  if (!doc) return Unexpected{doc.error()};
  auto g = generationOf(doc.value(), where);
  if (!g) return Unexpected{g.error()};
  if (generation) *generation = g.value();
  return detail::readStateBody(doc.value(), where);
}

Result<ServiceState, std::string> loadCompactStateFile(const std::string& path, std::string_view bytes,
                                                      std::vector<std::string>* notes) {
  std::uint64_t generation = 0;
  auto base = decodeCompactState(bytes, path, &generation);
  if (!base) return Unexpected{base.error()};
  const std::string jpath = compactJournalPath(path);
  std::error_code ec;
  if (!std::filesystem::exists(jpath, ec)) return std::move(base).value();
  auto text = readBoundedFile(jpath, kMaxStateFileBytes);
  if (!text) return Unexpected{text.error()};
  return applyCompactJournal(std::move(base).value(), generation, text.value(), jpath, notes);
}

Result<ServiceState, std::string> applyCompactJournal(ServiceState st, std::uint64_t generation, std::string_view j,
                                                      const std::string& jpath, std::vector<std::string>* notes) {
  const auto note = [&](const std::string& what) {
    if (notes) notes->push_back(jpath + ": " + what);
  };
  std::size_t pos = 0;
  std::uint64_t seq = 0;
  while (pos < j.size()) {
    const std::string where = jpath + " (entry " + std::to_string(seq + 1) + " at byte " + std::to_string(pos) + ")";
    const std::string_view rest = j.substr(pos);
    std::size_t size = 0;
    bool cut = false;
    if (!isCompactState(rest)) {
      cut = rest.size() < kMagic.size() && kMagic.substr(0, rest.size()) == rest;
      if (!cut) return Unexpected{where + ": not a journal entry (no CBOR tag 55799): damaged"};
    } else {
      auto item = cborItemSize(j, kMaxJsonDepth, pos + kMagic.size());  // offsets: of the journal
      if (!item) {
        if (item.error().rfind("truncated", 0) != 0) return Unexpected{where + ": not valid CBOR: " + item.error()};
        cut = true;  // it runs past the end of the file: the last save was cut short
      } else {
        size = kMagic.size() + item.value();
      }
    }
    if (cut) {
      note("the last save (" + std::to_string(j.size() - pos) + " bytes at byte " + std::to_string(pos) +
           ") was cut short and is left out: the state is that of the save before it");
      break;
    }
    const bool last = pos + size == j.size();
    bool checksum_bad = false;
    auto doc = unseal(rest.substr(0, size), where, kStateJournalFormat, &checksum_bad);
    if (!doc) {
      if (checksum_bad && last) {
        note("the last save (" + std::to_string(size) + " bytes at byte " + std::to_string(pos) +
             ") does not match its checksum (written only in part) and is left out: the state is that of the save before it");
        break;
      }
      return Unexpected{doc.error()};
    }
    const json& e = doc.value();
    auto g = generationOf(e, where);
    if (!g) return Unexpected{g.error()};
    if (g.value() != generation) {
      if (pos == 0) {
        note("belongs to an earlier base (generation " + std::to_string(g.value()) + ", the base's is " +
             std::to_string(generation) + ": a full save stopped before removing it) and is left out");
        break;
      }
      return Unexpected{where + ": generation " + std::to_string(g.value()) + " is not the base's (" +
                        std::to_string(generation) + "): damaged"};
    }
    auto sq = e.find("seq");
    if (sq == e.end() || !sq->is_number_unsigned() || sq->get<std::uint64_t>() != seq + 1) {
      return Unexpected{where + ": seq: not " + std::to_string(seq + 1) + " (entries out of order): damaged"};
    }
    // Apply: the ids in order, each from this entry or from the state before.
    auto head = detail::readStateBody(json{{"writer", e.value("writer", json())}, {"settings", e.value("settings", json())},
                                           {"sensors", e.value("sensors", json())}},
                                      where);
    if (!head) return Unexpected{head.error()};
    auto ids = e.find("ids");
    if (ids == e.end() || !ids->is_array()) return Unexpected{where + ": ids: missing or not an array"};
    std::unordered_map<std::string, SensorState*> changed, before;
    for (SensorState& s : head.value().sensors) changed.emplace(s.id, &s);
    for (SensorState& s : st.sensors) before.emplace(s.id, &s);
    std::vector<SensorState> next;
    std::unordered_set<std::string> seen;
    for (std::size_t i = 0; i < ids->size(); ++i) {
      const std::string place = where + ": ids[" + std::to_string(i) + "]";
      if (!(*ids)[i].is_string()) return Unexpected{place + ": not a string"};
      const std::string id = (*ids)[i].get<std::string>();
      if (auto why = checkSensorId(id)) return Unexpected{place + ": " + *why};
      if (!seen.insert(id).second) return Unexpected{place + ": sensor id '" + printableBytes(id) + "' twice"};
      if (auto c = changed.find(id); c != changed.end()) {
        next.push_back(std::move(*c->second));
        changed.erase(c);
      } else if (auto b = before.find(id); b != before.end()) {
        next.push_back(std::move(*b->second));
      } else {
        return Unexpected{place + ": sensor '" + printableBytes(id) + "' is neither in this entry nor saved before: damaged"};
      }
    }
    if (!changed.empty()) {
      return Unexpected{where + ": sensors: '" + printableBytes(changed.begin()->first) + "' is not in ids: damaged"};
    }
    st.writer = std::move(head.value().writer);
    st.settings = head.value().settings;
    st.sensors = std::move(next);
    ++seq;
    pos += size;
  }
  return st;
}

std::optional<std::string> saveCompactStateFile(const std::string& path, const ServiceState& state) {
  CompactStateWriter w(path);
  return w.saveFull(state);
}

std::optional<std::string> CompactStateWriter::saveFull(ServiceState state) {
  compact_next_ = true;
  const std::uint64_t generation = randomGeneration();
  auto bytes = encodeCompactState(state, generation);
  state_ = std::move(state);
  have_state_ = true;
  if (!bytes) return path_ + ": not saved (the file is left as it was): " + bytes.error();
  if (auto why = detail::writeFileAtomically(path_, bytes.value())) return why;
  // The base is in place; the journal of the base before is stale from now (its generation), and
  // removed so that the entries of this base start a new one.
  const std::string jpath = compactJournalPath(path_);
  if (::unlink(jpath.c_str()) != 0 && errno != ENOENT) {
    return path_ + ": saved, but the journal " + jpath + " of the base before cannot be removed: " + std::strerror(errno);
  }
  (void)detail::fsyncFolderOf(path_);
  generation_ = generation;
  seq_ = 0;
  base_bytes_ = bytes.value().size();
  journal_bytes_ = 0;
  compact_next_ = false;
  ++full_saves_;
  return std::nullopt;
}

std::optional<std::string> CompactStateWriter::saveDelta(StateDelta delta) {
  // The state this save gives: the ids in order, each changed or as saved before.
  std::unordered_map<std::string, SensorState*> changed, before;
  for (SensorState& s : delta.changed) changed.emplace(s.id, &s);
  for (SensorState& s : state_.sensors) before.emplace(s.id, &s);
  // The entry first (from the changed sensors, before they move into the state).
  std::optional<std::string> entry;
  if (have_state_ && !compact_next_) {
    json sensors = json::array();
    for (std::size_t i = 0; i < delta.changed.size(); ++i) {
      auto one = detail::sensorDocument(delta.changed[i], i);
      if (!one) return path_ + ": not saved (the file is left as it was): " + one.error();
      sensors.push_back(std::move(one).value());
    }
    auto head = headDocument(delta.writer, delta.settings);
    if (!head) return path_ + ": not saved (the file is left as it was): " + head.error();
    json doc = std::move(head).value();
    doc["format"] = kStateJournalFormat;
    doc["generation"] = generation_;
    doc["seq"] = seq_ + 1;
    doc["ids"] = delta.ids;
    doc["sensors"] = std::move(sensors);
    entry = sealed(std::move(doc));
  }
  ServiceState next;
  next.writer = delta.writer;
  next.settings = delta.settings;
  for (const std::string& id : delta.ids) {
    if (auto c = changed.find(id); c != changed.end()) {
      next.sensors.push_back(std::move(*c->second));
    } else if (auto b = before.find(id); have_state_ && b != before.end()) {
      next.sensors.push_back(std::move(*b->second));
    } else {
      have_state_ = false;  // the service must give every sensor
      state_ = {};
      return path_ + ": not saved: sensor '" + printableBytes(id) + "' is not in the snapshot (a full one is needed)";
    }
  }
  state_ = std::move(next);
  if (!entry || static_cast<double>(journal_bytes_ + entry->size()) > compact_fraction_ * static_cast<double>(base_bytes_)) {
    return saveFull(std::move(state_));
  }
  // Appended and made durable; the entry is the save (a kill before the fsync leaves it cut short,
  // which the reader leaves out).
  const std::string jpath = compactJournalPath(path_);
  const int fd = ::open(jpath.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC | (journal_bytes_ == 0 ? O_TRUNC : 0), 0644);
  if (fd < 0) {
    compact_next_ = true;
    return jpath + ": not saved (the state is that of the save before): cannot open: " + std::strerror(errno);
  }
  std::optional<std::string> why = appendAll(fd, *entry);
  if (!why && ::fsync(fd) != 0) why = std::string("fsync failed: ") + std::strerror(errno);
  if (why) {
    (void)::ftruncate(fd, static_cast<off_t>(journal_bytes_));  // best effort: the reader leaves a cut entry out
    ::close(fd);
    compact_next_ = true;
    return jpath + ": not saved (the state is that of the save before): " + *why;
  }
  ::close(fd);
  if (journal_bytes_ == 0) (void)detail::fsyncFolderOf(jpath);
  journal_bytes_ += entry->size();
  ++seq_;
  return std::nullopt;
}

}  // namespace imucal::service
