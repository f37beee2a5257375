#include <imucal/transport/standby.hpp>

#include <dds/dds.h>

#include <cstring>

#include "check.hpp"

namespace imucal::transport {

/// Per matched params writer (instance handle): alive or not, from the liveliness listener
/// (Cyclone's thread). A writer matched but not in it is taken as alive (matched before the
/// listener was set).
struct ParamsWatch::Alive {
  std::mutex m;
  std::map<std::int64_t, bool> alive;
};

namespace {
constexpr int kAgainMs[4] = {100, 250, 500, 1000};  ///< re-announcements after a take-over [ms]

void onLiveliness(dds_entity_t /*reader*/, const dds_liveliness_changed_status_t st, void* arg) {
  auto* a = static_cast<ParamsWatch::Alive*>(arg);
  std::lock_guard lock(a->m);
  const auto h = static_cast<std::int64_t>(st.last_publication_handle);
  if (st.alive_count_change > 0) a->alive[h] = true;
  if (st.alive_count_change < 0) a->alive[h] = false;
}
}  // namespace

ParamsWatch::ParamsWatch(Participant& participant, DdsSink& sink, std::int32_t strength, std::size_t max_keys)
    : reader_(participant, EndpointOptions{.reliable = std::nullopt, .depth = std::nullopt, .topic = {}, .max_instances = max_keys}),
      sink_(sink), strength_(strength), alive_(std::make_unique<Alive>()) {
  batch_.reserve(256);
  dds_guid_t g{};
  detail::check(dds_get_guid(participant.handle(), &g), "the participant's GUID");
  std::memcpy(own_participant_.data(), g.v, own_participant_.size());
  dds_listener_t* l = dds_create_listener(alive_.get());
  if (l == nullptr) throw Error("dds_create_listener: out of memory", 0);
  dds_lset_liveliness_changed(l, onLiveliness);
  const dds_return_t rc = dds_set_listener(reader_.handle(), l);
  dds_delete_listener(l);
  detail::check(rc, "setting the liveliness listener of imucal/params");
}

ParamsWatch::~ParamsWatch() { (void)dds_set_listener(reader_.handle(), nullptr); }

bool ParamsWatch::strongerAlive(std::int32_t& stronger) {
  // The status polled too (the listener did not fire in every run here): the writer it names last.
  dds_liveliness_changed_status_t st{};
  if (dds_get_liveliness_changed_status(reader_.handle(), &st) == DDS_RETCODE_OK &&
      (st.alive_count_change != 0 || st.not_alive_count_change != 0)) {
    std::lock_guard lock(alive_->m);
    alive_->alive[static_cast<std::int64_t>(st.last_publication_handle)] = st.alive_count_change > 0;
  }
  dds_instance_handle_t handles[64];
  const dds_return_t n = detail::check(dds_get_matched_publications(reader_.handle(), handles, 64),
                                       "the matched writers of imucal/params");
  for (dds_return_t i = 0; i < n && i < 64; ++i) {
    const auto h = static_cast<std::int64_t>(handles[i]);
    {
      std::lock_guard lock(alive_->m);
      if (auto it = alive_->alive.find(h); it != alive_->alive.end() && !it->second) continue;
    }
    auto s = strengths_.find(h);
    if (s == strengths_.end()) {
      dds_builtintopic_endpoint_t* e = dds_get_matched_publication_data(reader_.handle(), handles[i]);
      if (e == nullptr) continue;  // gone meanwhile
      std::int32_t strength = 0;
      const bool own = std::memcmp(e->participant_key.v, own_participant_.data(), own_participant_.size()) == 0;
      if (!dds_qget_ownership_strength(e->qos, &strength)) strength = 0;
      dds_builtintopic_free_endpoint(e);
      s = strengths_.emplace(h, own ? INT32_MIN : strength).first;  // own writer: never stronger
    }
    if (s->second > strength_) {
      stronger = s->second;
      return true;
    }
  }
  return false;
}

void ParamsWatch::poll(service::Service& svc, std::chrono::nanoseconds every) {
  const auto now = std::chrono::steady_clock::now();
  if (now < next_) return;
  next_ = now + every;
  try {
    std::int32_t stronger = 0;
    const bool quiet = strongerAlive(stronger);
    if (quiet && !quiet_ && on_notice) {
      on_notice("standby: a live service of strength " + std::to_string(stronger) + " (this one " +
                std::to_string(strength_) + ") publishes params and status; this one adopts its calibrations");
    }
    quiet_ = quiet;  // before the take: a quiet service adopts what it takes
    if (quiet) svc.setFollowing(true);
    for (std::size_t n = 1; n > 0;) {
      batch_.clear();
      n = reader_.take(batch_, 256);
      for (const ParamsMessage& m : batch_) {
        if (quiet_) {  // the owner's: adopted (its calibration goes on at a switch)
          svc.adopt(m.sensor_id, m.kind, CalibrationEstimate{m.cal, m.quality, m.stamp_ns}, m.version);
        } else {  // this service's own (it owns the topics), or a weaker one's before it knew
          svc.seenVersion(m.sensor_id, m.kind, m.version);
        }
      }
    }
    if (sink_.quiet() && !quiet) {
      ++take_overs_;
      sink_.setQuiet(false);
      const std::size_t n = svc.takeOver();
      svc.flush();
      if (on_notice) on_notice("taking over: no stronger service is alive; " + std::to_string(n) + " calibrations published again");
      // A subscriber that noticed the old owner's end later than this service refused those
      // (still owned by the dead writer): again at the same versions, 0.1, 0.25, 0.5 and 1 s on.
      again_ = 0;
      taken_at_ = now;
    } else if (!quiet && again_ < 4 && taken_at_ != std::chrono::steady_clock::time_point{} &&
               now - taken_at_ >= std::chrono::milliseconds(kAgainMs[again_])) {
      ++again_;
      svc.publishAccepted();
      svc.flush();
    }
    sink_.setQuiet(quiet);
  } catch (const std::exception&) {  // counted; the service goes on (its own versions still increase)
    ++errors_;
  }
}

bool VersionGuard::accept(std::string_view sensor_id, Sensor kind, std::uint64_t version) {
  auto it = last_.find(std::string(sensor_id));
  if (it == last_.end()) it = last_.emplace(std::string(sensor_id), std::array<std::uint64_t, 3>{}).first;
  std::uint64_t& last = it->second[index(kind)];
  if (version < last) {
    ++dropped_;
    return false;
  }
  last = version;
  return true;
}

}  // namespace imucal::transport
