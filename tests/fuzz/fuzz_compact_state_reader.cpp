// Fuzzes the compact state reader (service/src/state_compact.cpp): the CBOR scan, the base
// (decodeCompactState) and the journal (applyCompactJournal, on an empty base of the generation
// its first entry names). Each input is read as it is (almost every mutation ends at the scan or
// the checksum) and, when it is one CBOR object behind the tag, with its checksum made right (so
// the field checks behind it are reached). Whatever the bytes, no crash; and a state that loads
// must encode compact and as JSON, load again and encode to the same bytes.
#include <imucal/service/state_compact.hpp>
#include <imucal/service/state_file.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace {

using namespace imucal::service;

/// FNV-1a 64 as the compact file's checksum (state_compact.hpp), written again here.
std::string checksum(const std::vector<std::uint8_t>& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (std::uint8_t ch : bytes) {
    h ^= ch;
    h *= 0x100000001b3ULL;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return std::string("fnv1a64:") + buf;
}

void fail(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz_compact_state_reader: %s: %s\n", what, detail.c_str());
  std::abort();
}

void loaded(const ServiceState& st) {
  auto json = encodeState(st);
  if (!json) fail("a state that loaded does not encode as JSON", json.error());
  auto enc = encodeCompactState(st, 7);
  if (!enc) fail("a state that loaded does not encode compact", enc.error());
  auto again = decodeCompactState(enc.value(), "fuzz");
  if (!again) fail("an encoded state does not load", again.error());
  auto enc2 = encodeCompactState(again.value(), 7);
  if (!enc2 || enc2.value() != enc.value()) fail("encode(decode(encode(s))) differs from encode(s)", "");
  if (encodeState(again.value()).value() != json.value()) fail("the JSON of the reloaded state differs", "");
}

void check(const std::string& bytes) {
  if (auto st = decodeCompactState(bytes, "fuzz"); st) loaded(st.value());
  // As a journal of an empty base whose generation its first entry names.
  std::uint64_t generation = 1;
  if (bytes.size() > 3 && isCompactState(bytes)) {
    if (auto n = cborItemSize(std::string_view(bytes).substr(3), 64); n) {
      try {
        const auto doc = nlohmann::json::from_cbor(bytes.begin() + 3, bytes.begin() + 3 + static_cast<std::ptrdiff_t>(n.value()));
        if (doc.is_object() && doc.contains("generation") && doc["generation"].is_number_unsigned()) {
          generation = doc["generation"].get<std::uint64_t>();
        }
      } catch (const std::exception&) {
      }
    }
  }
  ServiceState empty;
  std::vector<std::string> notes;
  if (auto st = applyCompactJournal(empty, generation, bytes, "fuzz.journal", &notes); st) loaded(st.value());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  check(bytes);
  // The same document with a checksum that matches its content.
  if (!isCompactState(bytes)) return 0;
  auto n = cborItemSize(std::string_view(bytes).substr(3), 64);
  if (!n || n.value() != bytes.size() - 3) return 0;
  try {
    nlohmann::json doc = nlohmann::json::from_cbor(bytes.begin() + 3, bytes.end());
    if (!doc.is_object()) return 0;
    doc.erase("checksum");
    doc["checksum"] = checksum(nlohmann::json::to_cbor(doc));  // over the document without it
    const std::vector<std::uint8_t> all = nlohmann::json::to_cbor(doc);
    check(std::string("\xd9\xd9\xf7") + std::string(all.begin(), all.end()));
  } catch (const std::exception&) {
    // from_cbor of a scanned item does not throw but for a key that is not a text; nothing to test.
  }
  return 0;
}
