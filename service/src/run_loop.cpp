#include <imucal/service/run_loop.hpp>
#include <imucal/service/span_clock.hpp>
#include <imucal/service/state_compact.hpp>
#include <imucal/service/state_file.hpp>

#include <imucal/hardware/source.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <thread>

namespace imucal::service {

void RunStop::stop() noexcept {
  stopped_.store(true, std::memory_order_release);
  if (hw::SampleSource* s = source_.load(std::memory_order_acquire)) s->stop();
}

namespace {
std::chrono::steady_clock::duration seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
}
}  // namespace

LoopKeeper::LoopKeeper(Service& service, const RunLoopOptions& options, RunLoopResult& result)
    : service_(service), o_(options), res_(result) {
  if (isCompactStatePath(o_.state_path)) compact_ = std::make_unique<CompactStateWriter>(o_.state_path);
  const auto now = Clock::now();
  last_save_ = now - std::chrono::hours(1);
  last_checkpoint_ = now;
  last_tick_ = now;
}

LoopKeeper::~LoopKeeper() { (void)finishSave(true); }

bool LoopKeeper::finishSave(bool wait) {
  if (!in_flight_.valid()) return true;
  if (!wait && in_flight_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return true;
  if (auto why = in_flight_.get()) return failed(*why);
  succeeded();
  return true;
}

bool LoopKeeper::failed(const std::string& why) {
  ++res_.failed_saves;
  ++failed_in_a_row_;
  if (failed_in_a_row_ >= o_.max_failed_saves) {
    res_.ok = false;
    res_.error = why + " (" + std::to_string(failed_in_a_row_) +
                 " state saves in a row failed; the file keeps the last state saved)";
    return false;
  }
  const double wait_s = std::min(o_.save_retry_max_s, o_.save_retry_s * std::ldexp(1.0, failed_in_a_row_ - 1));
  retry_at_ = Clock::now() + seconds(wait_s);
  if (o_.on_notice) {
    char when[32];
    std::snprintf(when, sizeof when, "%.3g s", wait_s);
    o_.on_notice("state save failed (" + std::to_string(failed_in_a_row_) + " in a row; at most " +
                 std::to_string(o_.max_failed_saves) + "): " + why + "; still serving, next try in " + when);
  }
  return true;
}

void LoopKeeper::succeeded() {
  ++res_.saves;
  if (failed_in_a_row_ > 0 && o_.on_notice) {
    o_.on_notice("state saved again to " + o_.state_path + " after " + std::to_string(failed_in_a_row_) +
                 " failed saves");
  }
  failed_in_a_row_ = 0;
}

bool LoopKeeper::save() {
  if (o_.state_path.empty()) return true;
  if (in_flight_.valid()) {
    if (auto why = in_flight_.get()) {
      ++res_.failed_saves;
      ++failed_in_a_row_;
      if (o_.on_notice) o_.on_notice("state save failed (" + std::to_string(failed_in_a_row_) + " in a row): " + *why + "; trying once more now");
    } else {
      succeeded();
    }
  }
  if (auto why = compact_ ? compact_->saveDelta(service_.saveChanged(compact_->needsFull()))
                          : saveStateFile(o_.state_path, service_.saveState())) {
    ++res_.failed_saves;
    res_.ok = false;
    res_.error = *why;
    return false;
  }
  service_.clearChanged();
  last_save_ = last_checkpoint_ = Clock::now();
  succeeded();
  return true;
}

bool LoopKeeper::poll() {
  const auto now = Clock::now();
  if (o_.on_poll) o_.on_poll(service_);
  if (!o_.state_path.empty()) {
    if (!finishSave(false)) return false;
    const bool failing = failed_in_a_row_ > 0;  // then saves wait for retry_at_, and one is due then
    const bool due_change = service_.changes() > 0 && now - last_save_ >= seconds(o_.save_interval_s);
    const bool due_checkpoint = o_.checkpoint_s > 0.0 && now - last_checkpoint_ >= seconds(o_.checkpoint_s);
    const bool rested = now - last_save_ >= 10 * Clock::duration(last_took_.load());
    const bool due = failing ? now >= retry_at_ : (due_change || due_checkpoint) && rested;
    if (due && !in_flight_.valid() && compact_) {
      // Only the sensors that changed are copied here (all of them at the first save).
      in_flight_ = std::async(std::launch::async, [this, delta = service_.saveChanged(compact_->needsFull())]() mutable {
        const auto t0 = Clock::now();
        auto why = compact_->saveDelta(std::move(delta));
        last_took_.store((Clock::now() - t0).count());
        return why;
      });
      service_.clearChanged();
      last_save_ = last_checkpoint_ = now;
    } else if (due && !in_flight_.valid()) {
      in_flight_ = std::async(std::launch::async, [this, path = o_.state_path, state = service_.saveState()] {
        const auto t0 = Clock::now();
        auto why = saveStateFile(path, state);
        last_took_.store((Clock::now() - t0).count());
        return why;
      });
      service_.clearChanged();
      last_save_ = last_checkpoint_ = now;
    }
  }
  if (o_.on_tick && now - last_tick_ >= seconds(o_.tick_s)) {
    last_tick_ = now;
    o_.on_tick(service_, false);
  }
  return true;
}

RunLoopResult runSourceLoop(Service& service, hw::SampleSource& source, const RunLoopOptions& o,
                            RunStop& stop) {
  using Clock = std::chrono::steady_clock;
  RunLoopResult res;
  LoopKeeper keeper(service, o, res);
  std::optional<std::int64_t> t0;
  std::optional<std::int64_t> prev_t;
  Clock::time_point pace0;
  SpanClock span(Clock::now());  // --duration: sample time, and host time while the source is quiet
  const auto duration_ns = static_cast<std::int64_t>(o.duration_s * 1e9);
  const std::uint8_t channels = source.channels();
  while (!stop.stopped()) {
    auto r = source.next(std::chrono::milliseconds(100));
    if (!r) {
      res.ok = false;
      res.error = r.error().describe();
      break;
    }
    if (!r.value()) {
      const hw::SourceStatus st = source.status();
      if (st.state == hw::SourceState::ended ||
          (o.duration_s > 0.0 && span.spanNs(Clock::now()) >= duration_ns)) {
        service.finish();
        break;
      }
      if (st.state == hw::SourceState::stopped) break;
      if (!keeper.poll()) break;
      continue;
    }
    const Sample& s = *r.value();
    const std::optional<std::int64_t> last_t = prev_t;  // the stamp before this sample's
    if (s.has(Channel::time)) {
      if (prev_t && saturatingSub(s.t_ns, *prev_t) > res.largest_gap_ns) {
        res.largest_gap_ns = saturatingSub(s.t_ns, *prev_t);
        res.gap_after_ns = *prev_t;
      }
      prev_t = s.t_ns;
    }
    span.sample(Clock::now(), s.has(Channel::time) ? std::optional<std::int64_t>(s.t_ns) : std::nullopt);
    if (o.duration_s > 0.0 && span.spanNs(Clock::now()) >= duration_ns) {
      service.finish();
      break;
    }
    if (s.has(Channel::time)) {
      const auto now = Clock::now();
      if (!t0) {
        t0 = s.t_ns;
        pace0 = now;
      }
      const std::int64_t dt = saturatingSub(s.t_ns, *t0);
      if (o.speed > 0.0) {
        const auto due = pace0 + seconds(static_cast<double>(dt) * 1e-9 / o.speed);
        if (const auto wait = due - Clock::now(); wait > std::chrono::seconds(10) && o.on_notice) {
          // Paced, a pause in the stamps is a pause of the run: said, so it is not taken for a hang.
          o.on_notice(source.describe() + ": waiting " + std::to_string(std::chrono::duration<double>(wait).count()) +
                      " s for the sample stamped t = " + std::to_string(static_cast<double>(s.t_ns) * 1e-9) + " s (" +
                      std::to_string(static_cast<double>(saturatingSub(s.t_ns, last_t.value_or(*t0))) * 1e-9) +
                      " s after the one before): a pause in the recording or a corrupt stamp; --speed max does not wait");
        }
        for (auto t = Clock::now(); t < due && !stop.stopped() && res.ok; t = Clock::now()) {
          std::this_thread::sleep_for(std::min<Clock::duration>(due - t, std::chrono::milliseconds(20)));
          if (!keeper.poll()) break;
        }
        if (stop.stopped() || !res.ok) break;
      }
    }
    const std::string_view named = source.sensorId();  // a ROS message's frame_id
    service.update(named.empty() ? std::string_view(o.sensor_id) : named, s, channels);
    ++res.samples;
    if ((res.samples & 63U) == 0 || o.speed > 0.0) {
      service.flush();
      if (!keeper.poll()) break;
    }
  }
  service.flush();
  res.stopped = stop.stopped();
  if (res.ok) (void)keeper.save();
  if (o.on_tick) o.on_tick(service, true);
  return res;
}

}  // namespace imucal::service
