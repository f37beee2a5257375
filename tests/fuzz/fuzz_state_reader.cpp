// Fuzzes the state-file reader (decodeState: service/src/state_file.cpp and the JSON guard). Each
// input is read twice: as it is (the bytes through the size, nesting and number scan and the
// parser, where almost every mutation ends at the checksum) and, when it parses as a JSON object,
// with its checksum made right for its content (so the field checks behind the checksum are
// reached). Whatever the bytes, no crash; and a state that loads must encode (the writer takes
// every state the reader gives) to a text that loads again and encodes to the same text.
#include <imucal/service/json_guard.hpp>
#include <imucal/service/state_file.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

using imucal::service::decodeState;
using imucal::service::encodeState;

/// The state file's checksum (state_file.hpp): FNV-1a 64 of the compact dump without it. Written
/// again here so the harness does not depend on the code under test to build its inputs.
std::string checksum(const std::string& text) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char ch : text) {
    h ^= ch;
    h *= 0x100000001b3ULL;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return std::string("fnv1a64:") + buf;
}

void fail(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz_state_reader: %s: %s\n", what, detail.c_str());
  std::abort();
}

void check(const std::string& text) {
  auto st = decodeState(text, "fuzz");
  if (!st) return;
  auto enc = encodeState(st.value());
  if (!enc) fail("a state that loaded does not encode", enc.error());
  auto again = decodeState(enc.value(), "fuzz");
  if (!again) fail("an encoded state does not load", again.error());
  auto enc2 = encodeState(again.value());
  if (!enc2 || enc2.value() != enc.value()) fail("encode(decode(encode(s))) differs from encode(s)", "");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  check(text);
  // The same document with a checksum that matches its content.
  auto doc = imucal::service::parseJson<nlohmann::json>(text, "fuzz", imucal::service::kMaxStateFileBytes);
  if (!doc || !doc.value().is_object()) return 0;
  nlohmann::json body = std::move(doc).value();
  body.erase("checksum");
  try {
    const std::string sum = checksum(body.dump());
    body["checksum"] = sum;
    check(body.dump());
  } catch (const nlohmann::json::exception&) {
    // dump() of a parsed document does not throw (the parser checked the UTF-8); nothing to test.
  }
  return 0;
}
