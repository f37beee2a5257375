// `--source` specifications, and the simulator as a source (an adapter: simulation/ knows nothing
// of sources).
#include <imucal/service/sources.hpp>

#include <imucal/hardware/mpu9250.hpp>
#include <imucal/hardware/replay_source.hpp>
#include <imucal/hardware/serial_source.hpp>
#include <imucal/hardware/waker.hpp>
#include <imucal/simulation/scenario.hpp>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <mutex>
#include <set>

namespace imucal::service {

namespace {

using Params = std::map<std::string, std::string>;

/// The simulator's default service scenario (simulation/scenario.hpp) as a SampleSource, paced
/// by its time stamps on the host's monotonic clock with realtime, else as fast as next() is
/// called. Its time stamps are the scenario's (t = k/rate).
class SimSource final : public hw::SampleSource {
 public:
  SimSource(sim::ScenarioGenerator gen, bool realtime, hw::Waker waker)
      : gen_(std::move(gen)), realtime_(realtime), waker_(std::move(waker)) {
    status_.state = hw::SourceState::streaming;
    status_.connects = 1;
  }
  Result<std::optional<Sample>, hw::SourceError> next(std::chrono::milliseconds timeout) override {
    if (waker_.stopped()) return finish(hw::SourceState::stopped, "stopped");
    if (gen_.done()) return finish(hw::SourceState::ended, "end of the simulated stream");
    if (!pending_) pending_ = gen_.next().sample;
    if (realtime_) {
      if (!started_) {
        started_ = true;
        t0_ = std::chrono::steady_clock::now();
        t0_ns_ = pending_->t_ns;
      }
      const auto due = t0_ + std::chrono::nanoseconds(pending_->t_ns - t0_ns_);
      const auto now = std::chrono::steady_clock::now();
      if (due > now) {
        if (waker_.wait(-1, std::min<std::chrono::nanoseconds>(due - now, timeout)) ==
            hw::Waker::Wake::stopped) {
          return finish(hw::SourceState::stopped, "stopped");
        }
        if (std::chrono::steady_clock::now() < due) return std::optional<Sample>{};
      }
    }
    std::optional<Sample> s = pending_;
    pending_.reset();
    std::lock_guard lock(mutex_);
    ++status_.samples;
    return s;
  }
  void stop() noexcept override { waker_.stop(); }
  [[nodiscard]] hw::SourceStatus status() const override {
    std::lock_guard lock(mutex_);
    return status_;
  }
  [[nodiscard]] std::uint8_t channels() const override {
    return static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel) |
           static_cast<std::uint8_t>(Channel::gyro) | static_cast<std::uint8_t>(Channel::mag) |
           static_cast<std::uint8_t>(Channel::temp);
  }
  [[nodiscard]] std::string describe() const override { return "sim"; }

 private:
  Result<std::optional<Sample>, hw::SourceError> finish(hw::SourceState st, const char* why) {
    std::lock_guard lock(mutex_);
    status_.state = st;
    status_.detail = why;
    return std::optional<Sample>{};
  }
  sim::ScenarioGenerator gen_;
  bool realtime_ = true;
  hw::Waker waker_;
  std::optional<Sample> pending_;
  bool started_ = false;
  std::chrono::steady_clock::time_point t0_;
  std::int64_t t0_ns_ = 0;
  mutable std::mutex mutex_;
  hw::SourceStatus status_;
};

std::string join(const std::set<std::string>& keys) {
  std::string s;
  for (const auto& k : keys) s += (s.empty() ? "" : ", ") + k;
  return s;
}

/// Reads typed options out of a spec and checks that none is unknown.
class Options {
 public:
  Options(const SourceSpec& spec, std::set<std::string> known) : spec_(spec), known_(std::move(known)) {}

  [[nodiscard]] std::optional<std::string> unknown() const {
    for (const auto& [k, v] : spec_.params) {
      if (known_.count(k) == 0) {
        return "unknown option '" + k + "' for " + spec_.kind + " (known: " + join(known_) + ")";
      }
    }
    return std::nullopt;
  }
  [[nodiscard]] const std::string* get(const std::string& key) const {
    auto it = spec_.params.find(key);
    return it == spec_.params.end() ? nullptr : &it->second;
  }
  /// An integer (decimal or 0x hex); the error names the key.
  bool integer(const std::string& key, long long& out, std::string& error) const {
    const std::string* v = get(key);
    if (v == nullptr) return true;
    const bool hex = v->size() > 2 && (*v)[0] == '0' && ((*v)[1] == 'x' || (*v)[1] == 'X');
    const char* b = v->data() + (hex ? 2 : 0);
    const char* e = v->data() + v->size();
    long long x = 0;
    auto [p, ec] = std::from_chars(b, e, x, hex ? 16 : 10);
    if (ec != std::errc{} || p != e || b == e) {
      error = "option " + key + "='" + *v + "' is not an integer";
      return false;
    }
    out = x;
    return true;
  }
  bool number(const std::string& key, double& out, std::string& error) const {
    const std::string* v = get(key);
    if (v == nullptr) return true;
    double x = 0;
    auto [p, ec] = std::from_chars(v->data(), v->data() + v->size(), x);
    if (ec != std::errc{} || p != v->data() + v->size() || !std::isfinite(x)) {
      error = "option " + key + "='" + *v + "' is not a finite number";
      return false;
    }
    out = x;
    return true;
  }
  bool flag(const std::string& key, bool& out, std::string& error) const {
    const std::string* v = get(key);
    if (v == nullptr) return true;
    if (*v == "1" || *v == "true" || *v == "yes" || v->empty()) {
      out = true;
    } else if (*v == "0" || *v == "false" || *v == "no") {
      out = false;
    } else {
      error = "option " + key + "='" + *v + "' is not a flag (1, 0, true, false, yes, no or empty)";
      return false;
    }
    return true;
  }

 private:
  const SourceSpec& spec_;
  std::set<std::string> known_;
};

/// units=raw|eng, device=mpu9250|icm20948|bno055, accel_range, gyro_range, mag_bits.
bool scaleFrom(const Options& o, hw::ScaleOptions& scale, std::string& error) {
  if (const std::string* d = o.get("device")) {
    auto preset = hw::devicePreset(*d);
    if (!preset) {
      error = "unknown device '" + *d + "' (known: mpu9250, icm20948, bno055)";
      return false;
    }
    scale = *preset;
  }
  if (const std::string* u = o.get("units")) {
    if (*u == "raw") {
      scale.units = hw::Units::raw;
    } else if (*u == "eng") {
      scale.units = hw::Units::engineering;
    } else {
      error = "units='" + *u + "' must be raw or eng";
      return false;
    }
  }
  long long v = 0;
  v = scale.accel_range_g;
  if (!o.integer("accel_range", v, error)) return false;
  scale.accel_range_g = static_cast<int>(v);
  v = scale.gyro_range_dps;
  if (!o.integer("gyro_range", v, error)) return false;
  scale.gyro_range_dps = static_cast<int>(v);
  v = scale.mag_bits;
  if (!o.integer("mag_bits", v, error)) return false;
  scale.mag_bits = static_cast<int>(v);
  if (auto why = scale.validate()) {
    error = *why;
    return false;
  }
  return true;
}

using Opened = Result<std::unique_ptr<hw::SampleSource>, OpenSourceError>;

Opened usage(std::string m) { return Unexpected{OpenSourceError{true, std::move(m)}}; }
Opened failed(const hw::SourceError& e) {
  return Unexpected{OpenSourceError{e.code == hw::SourceError::Code::bad_spec, e.describe()}};
}

Opened openSerial(const SourceSpec& spec) {
  Options o(spec, {"baud", "columns", "units", "device", "accel_range", "gyro_range", "mag_bits",
                   "sync", "wait", "reconnect_ms", "reconnect_max_ms", "stall_ms", "max_line",
                   "batch_ms"});
  if (auto why = o.unknown()) return usage(*why);
  hw::SerialOptions so;
  so.path = spec.target;
  std::string err;
  long long baud = so.baud, rmin = so.reconnect_min.count(), rmax = so.reconnect_max.count(),
            stall = so.stall_after.count(), max_line = static_cast<long long>(so.max_line_bytes),
            batch_ms = so.batch.count() / 1000;
  if (!o.integer("baud", baud, err) || !o.integer("reconnect_ms", rmin, err) ||
      !o.integer("reconnect_max_ms", rmax, err) || !o.integer("stall_ms", stall, err) ||
      !o.integer("max_line", max_line, err) || !o.integer("batch_ms", batch_ms, err) ||
      !o.flag("sync", so.sync_on_connect, err) ||
      !o.flag("wait", so.wait_for_device, err) || !scaleFrom(o, so.scale, err)) {
    return usage("serial: " + err);
  }
  if (max_line < 16 || max_line > (1 << 20)) return usage("serial: max_line must be in 16..1048576");
  so.baud = static_cast<int>(baud);
  so.reconnect_min = std::chrono::milliseconds(rmin);
  so.reconnect_max = std::chrono::milliseconds(rmax);
  so.stall_after = std::chrono::milliseconds(stall);
  so.max_line_bytes = static_cast<std::size_t>(max_line);
  so.batch = std::chrono::milliseconds(batch_ms);
  if (const std::string* c = o.get("columns")) so.columns = hw::splitColumnList(*c);
  auto r = hw::SerialSource::open(so);
  if (!r) return failed(r.error());
  return std::unique_ptr<hw::SampleSource>(std::move(r).value());
}

Opened openReplay(const SourceSpec& spec) {
  Options o(spec, {"columns", "units", "device", "accel_range", "gyro_range", "mag_bits",
                   "skip_bad", "realtime"});
  if (auto why = o.unknown()) return usage(*why);
  if (spec.target.empty()) return usage("replay: no file (replay:FILE)");
  hw::ReplayOptions ro;
  ro.path = spec.target;
  std::string err;
  if (!o.flag("skip_bad", ro.csv.skip_bad, err) || !o.flag("realtime", ro.realtime, err) ||
      !scaleFrom(o, ro.csv.scale, err)) {
    return usage("replay: " + err);
  }
  if (const std::string* c = o.get("columns")) ro.csv.columns = hw::splitColumnList(*c);
  auto r = hw::ReplaySource::open(ro);
  if (!r) return failed(r.error());
  return std::unique_ptr<hw::SampleSource>(std::move(r).value());
}

Opened openSim(const SourceSpec& spec) {
  Options o(spec, {"rate", "seed", "realtime", "duration"});
  if (auto why = o.unknown()) return usage(*why);
  sim::ScenarioOptions so = sim::defaultServiceScenario();
  std::string err;
  long long seed = static_cast<long long>(so.base.seed);
  double duration = 0.0;
  bool realtime = true;
  if (!o.number("rate", so.base.rate_hz, err) || !o.integer("seed", seed, err) ||
      !o.flag("realtime", realtime, err) || !o.number("duration", duration, err)) {
    return usage("sim: " + err);
  }
  if (so.base.rate_hz <= 0.0 || so.base.rate_hz > 100000.0) return usage("sim: rate must be in (0, 100000] Hz");
  if (seed < 0) return usage("sim: seed must be >= 0");
  so.base.seed = static_cast<std::uint64_t>(seed);
  if (o.get("duration") != nullptr) {
    if (duration <= 0.0) return usage("sim: duration must be positive [s]");
    so.duration_s = duration;
  }
  auto gen = sim::ScenarioGenerator::create(so);
  if (!gen) return usage("sim: " + gen.error());
  hw::Waker w;
  if (auto why = hw::Waker::create(w)) {
    return Unexpected{OpenSourceError{false, "sim: " + *why}};
  }
  return std::unique_ptr<hw::SampleSource>(
      std::make_unique<SimSource>(std::move(gen).value(), realtime, std::move(w)));
}

bool parseAxisOption(const Options& o, const std::string& key, std::optional<Mat3>& out,
                     std::string& err) {
  const std::string* v = o.get(key);
  if (v == nullptr) return true;
  auto m = hw::parseAxisMap(*v);
  if (!m) {
    err = key + ": " + m.error();
    return false;
  }
  out = m.value();
  return true;
}

Opened openMpu9250(const SourceSpec& spec) {
  Options o(spec, {"addr", "rate", "accel_range", "gyro_range", "dlpf", "mag_axes", "body_axes"});
  if (auto why = o.unknown()) return usage(*why);
  hw::Mpu9250Options mo;
  std::string err;
  long long addr = mo.address, accel = mo.accel_range_g, gyro = mo.gyro_range_dps, dlpf = mo.dlpf_cfg;
  std::optional<Mat3> mag_axes, body_axes;
  if (!o.integer("addr", addr, err) || !o.number("rate", mo.rate_hz, err) ||
      !o.integer("accel_range", accel, err) || !o.integer("gyro_range", gyro, err) ||
      !o.integer("dlpf", dlpf, err) || !parseAxisOption(o, "mag_axes", mag_axes, err) ||
      !parseAxisOption(o, "body_axes", body_axes, err)) {
    return usage("mpu9250: " + err);
  }
  if (addr != 0x68 && addr != 0x69) return usage("mpu9250: addr must be 0x68 or 0x69");
  mo.address = static_cast<std::uint8_t>(addr);
  mo.accel_range_g = static_cast<int>(accel);
  mo.gyro_range_dps = static_cast<int>(gyro);
  mo.dlpf_cfg = static_cast<int>(dlpf);
  if (mag_axes) mo.mag_to_chip = *mag_axes;
  if (body_axes) mo.chip_to_body = *body_axes;
  if (auto why = mo.validate()) return usage("mpu9250: " + *why);
  auto r = hw::Mpu9250Source::open(spec.target, mo);
  if (!r) return failed(r.error());
  return std::unique_ptr<hw::SampleSource>(std::move(r).value());
}

/// The table of sources: a new kind of source is one row here, its open function above and a
/// paragraph of sourceSpecHelp().
struct SourceKind {
  const char* name;
  Opened (*open)(const SourceSpec&);
  bool has_target;  ///< a device or file follows "name:"
};
constexpr SourceKind kSourceKinds[] = {
    {"serial", openSerial, true},
    {"mpu9250", openMpu9250, true},
    {"replay", openReplay, true},
    {"sim", openSim, false},
};

const SourceKind* kindNamed(const std::string& name) {
  for (const SourceKind& k : kSourceKinds) {
    if (name == k.name) return &k;
  }
  return nullptr;
}

}  // namespace

Result<std::map<std::string, std::string>, std::string> parseSourceOptions(std::string_view options) {
  std::map<std::string, std::string> params;
  while (!options.empty()) {
    const std::size_t amp = options.find('&');
    const std::string_view kv = options.substr(0, amp);
    options = amp == std::string_view::npos ? std::string_view{} : options.substr(amp + 1);
    if (kv.empty()) continue;
    const std::size_t eq = kv.find('=');
    std::string key(kv.substr(0, eq));
    if (key.empty()) return Unexpected{std::string("empty option name")};
    if (params.count(key) != 0) return Unexpected{"option '" + key + "' given twice"};
    params[std::move(key)] = eq == std::string_view::npos ? std::string() : std::string(kv.substr(eq + 1));
  }
  return params;
}

Result<SourceSpec, std::string> parseSourceSpec(std::string_view text) {
  SourceSpec spec;
  std::string_view rest = text;
  const std::size_t colon = text.find(':');
  const std::size_t q0 = text.find('?');
  if (colon != std::string_view::npos && (q0 == std::string_view::npos || colon < q0)) {
    spec.kind = std::string(text.substr(0, colon));
    rest = text.substr(colon + 1);
  } else {
    const std::size_t q = text.find('?');
    spec.kind = std::string(text.substr(0, q));
    rest = q == std::string_view::npos ? std::string_view{} : text.substr(q);
  }
  const SourceKind* kind = kindNamed(spec.kind);
  if (kind == nullptr) {
    return Unexpected{"unknown source '" + spec.kind + "' in '" + std::string(text) +
                      "' (serial:DEVICE, mpu9250:I2C_DEVICE, replay:FILE or sim)"};
  }
  const std::size_t q = rest.rfind('?');
  spec.target = std::string(rest.substr(0, q));
  if (q != std::string_view::npos) {
    auto params = parseSourceOptions(rest.substr(q + 1));
    if (!params) return Unexpected{params.error() + " in '" + std::string(text) + "'"};
    spec.params = std::move(params).value();
  }
  if (!kind->has_target && !spec.target.empty()) {
    return Unexpected{spec.kind + " takes no target (" + spec.kind + " or " + spec.kind + "?key=value&...)"};
  }
  if (kind->has_target && spec.target.empty()) {
    return Unexpected{spec.kind + ": no device or file after '" + spec.kind + ":'"};
  }
  return spec;
}

Result<std::unique_ptr<hw::SampleSource>, OpenSourceError> openSource(const SourceSpec& spec) {
  const SourceKind* kind = kindNamed(spec.kind);
  if (kind == nullptr) return Unexpected{OpenSourceError{true, "unknown source '" + spec.kind + "'"}};
  return kind->open(spec);
}

Result<std::unique_ptr<hw::SampleSource>, OpenSourceError> openSource(std::string_view text) {
  auto spec = parseSourceSpec(text);
  if (!spec) return Unexpected{OpenSourceError{true, spec.error()}};
  return openSource(spec.value());
}

std::string sourceSpecHelp() {
  return "Sources (--source):\n"
         "  serial:DEVICE?baud=115200&columns=ax,ay,az,gx,gy,gz,mx,my,mz&units=raw|eng\n"
         "      [&device=mpu9250|icm20948|bno055&accel_range=2&gyro_range=250&mag_bits=16\n"
         "       &sync=1&wait=0&reconnect_ms=100&reconnect_max_ms=2000&stall_ms=1000&max_line=1024\n"
         "       &batch_ms=10]\n"
         "      a microcontroller printing one reading a line; time stamps from the host's\n"
         "      monotonic clock unless the columns include t (s) or t_ms (ms); batch_ms: wait\n"
         "      this long after the first bytes before reading (fewer wake-ups, more latency)\n"
         "  mpu9250:/dev/i2c-N?addr=0x68&rate=100[&accel_range=2&gyro_range=250&dlpf=3\n"
         "       &mag_axes=y,x,-z&body_axes=x,y,z]   MPU-9250/9255 + AK8963 over Linux I2C\n"
         "  replay:FILE[?realtime=0&skip_bad=0&columns=...&units=eng]   a sample CSV file\n"
         "  sim[?rate=50&seed=1&realtime=1&duration=S]   the simulator's service scenario\n";
}

std::string describeDrops(const hw::SourceStatus& st) {
  std::string s;
  const auto add = [&s](std::size_t n, const char* what) {
    if (n == 0) return;
    s += (s.empty() ? "" : ", ") + std::to_string(n) + " " + what;
  };
  add(st.malformed, "malformed");
  add(st.saturated, "saturated");
  add(st.zero, "zero");
  add(st.preamble, "preamble");
  add(st.fragments, "fragments");
  add(st.disconnects, "disconnects");
  add(st.errors, "bus errors");
  add(st.nonfinite, "with NaN/inf");
  add(st.no_stamp, "stamped 0");
  add(st.implausible, "beyond any sensor's range (units?)");
  add(st.bad_frame, "with an unusable or changed frame_id");
  add(st.out_of_order, "out of order");
  add(st.unpaired, "mag unpaired");
  return s.empty() ? "dropped nothing" : "dropped/seen " + s;
}

}  // namespace imucal::service
