// The compact state file (state_compact.hpp): CBOR bit-exact against the JSON file, its refusals,
// and the incremental journal's reload after a save cut short, a stale or a missing file.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <imucal/service/run_loop.hpp>
#include <imucal/service/service.hpp>
#include <imucal/service/state_compact.hpp>
#include <imucal/service/state_file.hpp>

#include "scenario_steps.hpp"

#include <unistd.h>

namespace imucal::service {
namespace {

namespace fs = std::filesystem;

std::string readAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void writeAll(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << bytes;
}

/// A service that ran the default scenario on three sensors (seeds 3, 4, 5) for `seconds`.
struct Three {
  NullSink sink;
  Service svc{ServiceOptions{}, sink};
  std::vector<std::vector<sim::ScenarioStep>> steps;
  std::vector<std::size_t> next;
  const std::vector<std::string> ids{"imu0", "imu1", "imu2"};
  explicit Three(double seconds) {
    for (std::uint64_t seed : {3, 4, 5}) steps.push_back(scenario(seed, seconds + 20.0));
    const auto n = static_cast<std::size_t>(seconds * 50.0);  // the scenario's 50 Hz
    for (std::size_t k = 0; k < n; ++k) {
      for (std::size_t i = 0; i < 3; ++i) svc.update(ids[i], steps[i][k].sample);
    }
    next.assign(3, n);
  }
  /// count more samples to sensor i.
  void feed(std::size_t i, std::size_t count) {
    for (std::size_t k = 0; k < count; ++k) svc.update(ids[i], steps[i][next[i]++].sample);
  }
};

/// The JSON text of a state: equal texts mean equal states, every double to the bit (nlohmann
/// writes the shortest text that reads back as the same double).
std::string jsonOf(const ServiceState& st) { return encodeState(st).value(); }

/// a == b, or where they first differ (the texts are ~35 KB a sensor).
::testing::AssertionResult same(const std::string& a, const std::string& b) {
  if (a == b) return ::testing::AssertionSuccess();
  std::size_t i = std::min({a.find("\"format\""), a.size(), b.size()});  // after the checksum
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  const std::size_t from = i < 120 ? 0 : i - 120;
  return ::testing::AssertionFailure() << "differ at byte " << i << " of " << a.size() << " and " << b.size()
                                       << ":\n  " << a.substr(from, 200) << "\n  " << b.substr(from, 200);
}

class CompactFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("imucal_compact_tests." + std::to_string(::getpid()) + "." + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  [[nodiscard]] std::string file(const char* name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST(CompactState, ARoundTripIsBitExactAndEqualsTheJsonRoundTripInEveryField) {
  Three t(60.0);
  const ServiceState st = t.svc.saveState();
  ASSERT_EQ(st.sensors.size(), 3U);
  ASSERT_TRUE(st.sensors[0].gyro && st.sensors[0].accel && st.sensors[0].mag);
  const auto bytes = encodeCompactState(st);
  ASSERT_TRUE(bytes.ok()) << bytes.error();
  const auto back = decodeCompactState(bytes.value(), "s.cbor");
  ASSERT_TRUE(back.ok()) << back.error();
  const auto via_json = decodeState(jsonOf(st), "s.json");
  ASSERT_TRUE(via_json.ok()) << via_json.error();
  EXPECT_TRUE(same(jsonOf(back.value()), jsonOf(via_json.value())));
  EXPECT_TRUE(same(jsonOf(back.value()), jsonOf(st)));
  // To the bit, looked at directly: a covariance of the gyro filter and the stillness ring.
  const SensorState& a = st.sensors[1];
  const SensorState& b = back.value().sensors[1];
  EXPECT_EQ(std::memcmp(a.gyro->P.data(), b.gyro->P.data(), sizeof(double) * static_cast<std::size_t>(a.gyro->P.size())), 0);
  ASSERT_EQ(a.accel->ring.size(), b.accel->ring.size());
  for (std::size_t i = 0; i < a.accel->ring.size(); ++i) {
    EXPECT_EQ(std::memcmp(a.accel->ring[i].data(), b.accel->ring[i].data(), 3 * sizeof(double)), 0);
  }
  // A compact state is at most 55 % of the JSON (about 9 bytes a double against about 20).
  EXPECT_LT(static_cast<double>(bytes.value().size()), 0.55 * static_cast<double>(jsonOf(st).size()));
  // decodeState takes either encoding.
  const auto any = decodeState(bytes.value(), "s.cbor");
  ASSERT_TRUE(any.ok()) << any.error();
  EXPECT_TRUE(same(jsonOf(any.value()), jsonOf(st)));
}

TEST(CompactState, ACorruptTruncatedOrForeignFileIsRefusedNamingTheFileAndWhatIsWrong) {
  Three t(20.0);
  const std::string good = encodeCompactState(t.svc.saveState()).value();
  const auto refused = [](const std::string& bytes, const std::string& what) {
    const auto r = decodeCompactState(bytes, "dir/s.cbor");
    ASSERT_FALSE(r.ok()) << what;
    EXPECT_EQ(r.error().rfind("dir/s.cbor: ", 0), 0U) << r.error();
    EXPECT_NE(r.error().find(what), std::string::npos) << r.error();
  };
  refused(good.substr(0, good.size() / 2), "truncated");
  refused(good.substr(0, good.size() - 1), "truncated");
  std::string flipped = good;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x01);  // inside a double
  refused(flipped, "checksum mismatch");
  refused(good + "x", "1 bytes after the document");
  refused(std::string("\xd9\xd9\xf7") + std::string(100000, '\x81') + '\x00', "nested deeper than 64");
  refused(std::string("\xd9\xd9\xf7\xbf"), "indefinite length");
  refused(std::string("\xd9\xd9\xf7\x63\xff\xfe\xfd"), "not valid UTF-8");
  refused(std::string("\xd9\xd9\xf7\x3b\xff\xff\xff\xff\xff\xff\xff\xff"), "beyond 64 bits");
  refused(std::string("\xd9\xd9\xf7\x9b\x00\x00\x00\x00\x10\x00\x00\x00"), "truncated");
  refused("{\"format\": \"imucal.state/1\"}", "not a compact imucal state");
  // A journal entry is not a base (and the other way round).
  refused(std::string("\xd9\xd9\xf7\xa1\x66" "format" "\x76" "imucal.state-journal/1"), "is not imucal.state/1");
  // A number that is not finite, with its checksum made right: the field checks come after it.
  // (The flipped byte above was found by the checksum before any field was read.)
}

TEST_F(CompactFiles, AFailedSaveLeavesAGoodStateAsItWasAndACorruptOneIsNeverLoaded) {
  Three t(20.0);
  const std::string path = file("s.cbor");
  ASSERT_FALSE(saveStateFile(path, t.svc.saveState()));
  const std::string before = readAll(path);
  ServiceState bad = t.svc.saveState();
  bad.sensors[2].accel->moments[7] = std::numeric_limits<double>::infinity();
  const auto why = saveStateFile(path, bad);
  ASSERT_TRUE(why.has_value());
  EXPECT_NE(why->find("sensors[2] \"imu2\".estimator.accel.moments[7]: inf"), std::string::npos) << *why;
  EXPECT_EQ(readAll(path), before);
  for (const auto& e : fs::directory_iterator(dir_)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  }
  // A damaged base does not load, and loadStateFile says which file and why.
  std::string damaged = before;
  damaged[damaged.size() - 40] = static_cast<char>(damaged[damaged.size() - 40] ^ 0x10);
  writeAll(path, damaged);
  const auto r = loadStateFile(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find(path + ": "), std::string::npos) << r.error();
}

TEST(CompactState, ASnapshotOfChangesCopiesOnlyTheSensorsThatChangedSinceTheLastOne) {
  Three t(20.0);
  const StateDelta all = t.svc.saveChanged(false);  // the first: none was in a snapshot before
  EXPECT_EQ(all.ids, t.ids);
  EXPECT_EQ(all.changed.size(), 3U);
  EXPECT_TRUE(t.svc.saveChanged(false).changed.empty());
  t.feed(1, 5);
  const StateDelta one = t.svc.saveChanged(false);
  EXPECT_EQ(one.ids, t.ids);
  ASSERT_EQ(one.changed.size(), 1U);
  EXPECT_EQ(one.changed[0].id, "imu1");
  EXPECT_TRUE(same(jsonOf(ServiceState{"", one.settings, one.changed}),
                   jsonOf(ServiceState{"", one.settings, {t.svc.saveState().sensors[1]}})));
  EXPECT_EQ(t.svc.saveChanged(true).changed.size(), 3U);
}

/// Full save, then incremental saves of sensor i's changes; returns the JSON of the state after
/// each save (what a reload must give).
std::vector<std::string> saveSeries(Three& t, CompactStateWriter& w, const std::vector<std::size_t>& touched) {
  std::vector<std::string> states;
  EXPECT_FALSE(w.saveDelta(t.svc.saveChanged(w.needsFull())));
  states.push_back(jsonOf(t.svc.saveState()));
  for (std::size_t i : touched) {
    t.feed(i, 50);
    EXPECT_FALSE(w.saveDelta(t.svc.saveChanged(w.needsFull())));
    states.push_back(jsonOf(t.svc.saveState()));
  }
  return states;
}

std::string loaded(const std::string& path, std::vector<std::string>* notes = nullptr) {
  auto r = loadStateFile(path, notes);
  if (!r.ok()) return "error: " + r.error();
  if (!r.value()) return "none";
  return jsonOf(*r.value());
}

TEST_F(CompactFiles, IncrementalSavesAppendOnlyTheChangedSensorsAndReloadToTheLastSave) {
  Three t(30.0);
  const std::string path = file("s.cbor");
  CompactStateWriter w(path, 4.0);  // no compaction in these saves
  const auto states = saveSeries(t, w, {0, 2, 0});
  EXPECT_EQ(w.fullSaves(), 1U);
  const std::size_t base = fs::file_size(path);
  const std::size_t journal = fs::file_size(compactJournalPath(path));
  // Three entries of one sensor each: about a third of the base each.
  EXPECT_GT(journal, base / 3 * 3 * 8 / 10);  // (the base: three sensors)
  EXPECT_LT(journal, base * 12 / 10);
  std::vector<std::string> notes;
  EXPECT_TRUE(same(loaded(path, &notes), states.back()));
  EXPECT_TRUE(notes.empty());
}

TEST_F(CompactFiles, ASaveCutShortIsLeftOutAndTheStateIsThatOfTheSaveBefore) {
  Three t(30.0);
  const std::string path = file("s.cbor");
  const std::string jpath = compactJournalPath(path);
  CompactStateWriter w(path, 4.0);
  const auto states = saveSeries(t, w, {1, 2});
  const std::string journal = readAll(jpath);
  const std::size_t first = journal.size() - (journal.size() - journal.find("\xd9\xd9\xf7", 3));  // entry 2 starts there
  ASSERT_GT(first, 0U);
  // The last entry written in part, at several lengths (a kill during the append).
  for (std::size_t keep : {first + 1, first + 2, first + 3, first + 100, journal.size() - 1}) {
    writeAll(jpath, journal.substr(0, keep));
    std::vector<std::string> notes;
    EXPECT_TRUE(same(loaded(path, &notes), states[1])) << keep;
    ASSERT_EQ(notes.size(), 1U) << keep;
    EXPECT_NE(notes[0].find("cut short"), std::string::npos) << notes[0];
  }
  // Its bytes all there but one of them wrong (a sector not written): left out as well.
  std::string torn = journal;
  torn[torn.size() - 30] = static_cast<char>(torn[torn.size() - 30] ^ 0x04);
  writeAll(jpath, torn);
  std::vector<std::string> notes;
  EXPECT_TRUE(same(loaded(path, &notes), states[1]));
  ASSERT_EQ(notes.size(), 1U);
  EXPECT_NE(notes[0].find("does not match its checksum"), std::string::npos) << notes[0];
  // The first entry damaged with a complete one after it: an error, nothing left out in silence.
  std::string damaged = journal;
  damaged[first - 30] = static_cast<char>(damaged[first - 30] ^ 0x04);
  writeAll(jpath, damaged);
  const std::string r = loaded(path);
  EXPECT_EQ(r.rfind("error: " + jpath + " (entry 1 at byte 0): checksum mismatch", 0), 0U) << r;
  // Entries in another order: an error.
  writeAll(jpath, journal.substr(first) + journal.substr(0, first));
  EXPECT_NE(loaded(path).find("seq: not 1"), std::string::npos);
  // No journal: the base (the state of the full save).
  fs::remove(jpath);
  EXPECT_TRUE(same(loaded(path), states[0]));
  // A journal without its base: an error naming both.
  writeAll(jpath, journal);
  fs::remove(path);
  EXPECT_NE(loaded(path).find("missing, but its journal " + jpath), std::string::npos) << loaded(path);
}

TEST_F(CompactFiles, AJournalOfAnEarlierBaseIsLeftOutAfterAFullSaveKilledBeforeRemovingIt) {
  Three t(30.0);
  const std::string path = file("s.cbor");
  const std::string jpath = compactJournalPath(path);
  CompactStateWriter w(path, 4.0);
  (void)saveSeries(t, w, {0, 1});
  const std::string old_journal = readAll(jpath);
  t.feed(2, 50);
  ASSERT_FALSE(w.saveFull(t.svc.saveState()));  // a new base; the journal is removed
  const std::string now = jsonOf(t.svc.saveState());
  EXPECT_FALSE(fs::exists(jpath));
  writeAll(jpath, old_journal);  // as if the kill came between the rename and the removal
  std::vector<std::string> notes;
  EXPECT_TRUE(same(loaded(path, &notes), now));
  ASSERT_EQ(notes.size(), 1U);
  EXPECT_NE(notes[0].find("belongs to an earlier base"), std::string::npos) << notes[0];
  // Saves go on from the new base (the stale journal replaced by the new entries).
  t.feed(2, 50);
  fs::remove(jpath);
  ASSERT_FALSE(w.saveDelta(t.svc.saveChanged(false)));
  EXPECT_TRUE(same(loaded(path), jsonOf(t.svc.saveState())));
}

TEST_F(CompactFiles, TheJournalIsCompactedIntoANewBaseOnceItWouldPassHalfTheBase) {
  Three t(30.0);
  const std::string path = file("s.cbor");
  CompactStateWriter w(path);
  // Each entry holds the three sensors (about the base's size): every save is a full one.
  ASSERT_FALSE(w.saveDelta(t.svc.saveChanged(true)));
  for (int i = 0; i < 3; ++i) {
    for (std::size_t k = 0; k < 3; ++k) t.feed(k, 10);
    ASSERT_FALSE(w.saveDelta(t.svc.saveChanged(false)));
    EXPECT_FALSE(fs::exists(compactJournalPath(path)));
    EXPECT_TRUE(same(loaded(path), jsonOf(t.svc.saveState())));
  }
  EXPECT_EQ(w.fullSaves(), 4U);
}

TEST_F(CompactFiles, TheRunLoopSavesACompactStateIncrementallyAndAServiceResumesFromIt) {
  Three t(40.0);
  const std::string path = file("s.cbor");
  RunLoopOptions o;
  o.state_path = path;
  RunLoopResult res;
  {
    LoopKeeper keeper(t.svc, o, res);
    ASSERT_TRUE(keeper.save());  // full (the first)
    t.feed(0, 20);
    ASSERT_TRUE(keeper.save());  // one entry of imu0
  }
  EXPECT_TRUE(fs::exists(compactJournalPath(path)));
  const auto r = loadStateFile(path);
  ASSERT_TRUE(r.ok() && r.value()) << (r.ok() ? "none" : r.error());
  EXPECT_TRUE(same(jsonOf(*r.value()), jsonOf(t.svc.saveState())));
  NullSink none;
  Service again(ServiceOptions{}, none);
  ASSERT_FALSE(again.restore(*r.value()));
  EXPECT_TRUE(same(jsonOf(again.saveState()), jsonOf(t.svc.saveState())));
  // The accepted calibrations are those saved, version by version.
  for (const std::string& id : t.ids) {
    for (Sensor k : kSensors) {
      ASSERT_NE(again.accepted(id, k), nullptr);
      EXPECT_EQ(again.accepted(id, k)->version, t.svc.accepted(id, k)->version) << id;
    }
  }
}

}  // namespace
}  // namespace imucal::service
