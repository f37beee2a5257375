#pragma once
// The compact state (`imucal run --state FILE.cbor`): the state file's document (state_file.hpp)
// in CBOR (RFC 8949, through nlohmann-json), and an incremental save of only the sensors that
// changed, as a journal beside it. docs/formats.md describes both files.
//
//   FILE.cbor          0xd9d9f7 (the self-described CBOR tag) + the CBOR of
//                      {"format": "imucal.state/1", "generation": G, "writer", "settings",
//                       "sensors": [...], "checksum": "fnv1a64:..."}: the JSON file's fields, and
//                      G, a random 64-bit number that names this base
//   FILE.cbor.journal  entries, each 0xd9d9f7 + the CBOR of
//                      {"format": "imucal.state-journal/1", "generation": G, "seq": 1, 2, ...,
//                       "writer", "settings", "ids": [every sensor saved, in order],
//                       "sensors": [the states of those that changed since the entry before],
//                       "checksum": "fnv1a64:..."}
//
// Every checksum is FNV-1a 64 of the CBOR of its document without "checksum" (nlohmann's CBOR is
// deterministic: sorted keys, a double as a 4-byte float when that is exact, else 8 bytes), so
// every double is bit-exact on reload. CBOR is read only after a scan (cborItemSize) has found
// one well-formed item no deeper than kMaxJsonDepth, without tags or indefinite lengths, with
// valid UTF-8 texts, and every field is then checked as in the JSON file.
//
// The state of a compact FILE is its base, then the entries of its journal in order. A full save
// writes a new base atomically (temporary file, fsync, rename, fsync of the folder) with a new G,
// then removes the journal; an incremental save appends one entry to the journal and fsyncs it.
// So after a kill at any point the files give exactly the last completed save:
//  - an entry cut short (a save killed while appending: its length runs past the end, or the
//    last entry's checksum does not match) is left out, with a note;
//  - a journal whose first entry names another generation (a full save killed between the rename
//    of its base and the removal of the journal) belongs to an older base and is left out, with a
//    note;
//  - a damaged base, or a complete entry that is damaged before the last one, an entry of another
//    generation or out of sequence, is an error that names the file, the entry and what is
//    wrong; the run then stops before it writes anything (the files are left as they are);
//  - a journal without its base is an error (the base was removed).
// A compact state always loads whatever its name; the name decides only how a state is saved.
#include <imucal/service/state_file.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace imucal::service {

inline constexpr const char* kStateJournalFormat = "imucal.state-journal/1";

/// Whether a state saved to path is compact: its name ends in ".cbor".
[[nodiscard]] bool isCompactStatePath(std::string_view path);
/// Whether bytes are a compact state or journal entry (they begin with the self-described CBOR tag).
[[nodiscard]] bool isCompactState(std::string_view bytes);
/// FILE.journal.
[[nodiscard]] std::string compactJournalPath(const std::string& path);

/// The size of the one CBOR data item at byte `from` of bytes, or what is wrong with it (its byte
/// offset in bytes): truncated, nested deeper than max_depth, a tag, an indefinite length, a
/// reserved value, a text that is not UTF-8, an integer beyond 64 bits.
[[nodiscard]] Result<std::size_t, std::string> cborItemSize(std::string_view bytes, int max_depth,
                                                            std::size_t from = 0);

/// The compact base of a state (generation G: 0 picks a random one).
[[nodiscard]] Result<std::string, std::string> encodeCompactState(const ServiceState& state,
                                                                  std::uint64_t generation = 0);
/// Parses and checks a compact base; the error names `where` (the file) and the field.
/// generation: set to the base's G.
[[nodiscard]] Result<ServiceState, std::string> decodeCompactState(std::string_view bytes, const std::string& where,
                                                                  std::uint64_t* generation = nullptr);
/// The state of a compact FILE whose base is bytes: the base and its journal (notes: an entry cut
/// short, a stale journal).
[[nodiscard]] Result<ServiceState, std::string> loadCompactStateFile(const std::string& path, std::string_view bytes,
                                                                    std::vector<std::string>* notes);
/// The state st (a base of that generation) with the entries of the journal bytes applied
/// (jpath: the journal's name in messages and notes).
[[nodiscard]] Result<ServiceState, std::string> applyCompactJournal(ServiceState st, std::uint64_t generation,
                                                                    std::string_view journal, const std::string& jpath,
                                                                    std::vector<std::string>* notes);
/// A full compact save: a new base written atomically, then its journal removed.
[[nodiscard]] std::optional<std::string> saveCompactStateFile(const std::string& path, const ServiceState& state);

/// The saves of one run to a compact FILE: the first one full, then incremental (one journal
/// entry of the changed sensors); a full save again (compaction) when the journal would pass half
/// the base, and after a failed save. It keeps the state saved last (the base with its entries)
/// to compact from. One save at a time (the run loop's background thread).
class CompactStateWriter {
 public:
  /// compact_fraction: a full save instead of an entry that would make the journal larger than
  /// this fraction of the base (so the files take at most 1 + compact_fraction bases, and a reload
  /// reads at most that much).
  explicit CompactStateWriter(std::string path, double compact_fraction = 0.5)
      : path_(std::move(path)), compact_fraction_(compact_fraction) {}
  /// A full save of state.
  [[nodiscard]] std::optional<std::string> saveFull(ServiceState state);
  /// An incremental save; the first one, or one after a failed save, is full (from the state
  /// kept and delta), which needs every id of delta in the state kept or in delta.changed.
  [[nodiscard]] std::optional<std::string> saveDelta(StateDelta delta);
  /// Whether the next saveDelta needs a full snapshot (no state kept yet).
  [[nodiscard]] bool needsFull() const { return !have_state_; }
  [[nodiscard]] std::size_t baseBytes() const { return base_bytes_; }
  [[nodiscard]] std::size_t journalBytes() const { return journal_bytes_; }
  [[nodiscard]] std::size_t fullSaves() const { return full_saves_; }

 private:
  std::string path_;
  double compact_fraction_;
  ServiceState state_;           ///< as saved last (what the files give)
  bool have_state_ = false;
  bool compact_next_ = true;     ///< the next save writes a new base
  std::uint64_t generation_ = 0;
  std::uint64_t seq_ = 0;        ///< entries in the journal
  std::size_t base_bytes_ = 0, journal_bytes_ = 0, full_saves_ = 0;
};

}  // namespace imucal::service
