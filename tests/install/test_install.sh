#!/usr/bin/env bash
# test_install.sh [--no-dds-build] SOURCE_DIR BUILD_DIR LIBDIR VERSION TARGETS [COMPILER_LAUNCHER]
# ctest install_consume: installs the build BUILD_DIR as it is (never rebuilt) into a temporary
# prefix, then
#   1. bin/imucal --version, pkg-config --exists imucal, and a fresh CMake project in which
#      find_package(imucal VERSION CONFIG REQUIRED) defines imucal::<t> for each of TARGETS (a
#      comma list) and refuses the next minor version;
#   2. builds examples/consumer against the prefix; runs consumer_online on a simulated lab
#      tumble and compares its biases with the simulator's truth; with DDS, runs consumer_params
#      against a short `imucal run` (60 s of the simulator at 15x: the first params come after
#      about 20 s) on the loopback configuration, DDS domain 150;
#   3. configures a fresh -DIMUCAL_WITH_DDS=OFF build with Cyclone DDS and CLI11 hidden: no
#      transport or imucal target, every other library there.
# ctest install_no_dds (--no-dds-build; only with IMUCAL_TEST_NO_DDS_BUILD=1, else it skips with
# exit 77: the build takes minutes): configures, builds and installs that OFF tree, checks its
# package (no transport) and builds and runs consumer_online against it.
# Every process it starts is killed by PID on exit, and the temporary folder is removed.
set -euo pipefail
mode=install
if [ "${1:-}" = --no-dds-build ]; then
  mode=no-dds-build
  shift
  if [ "${IMUCAL_TEST_NO_DDS_BUILD:-0}" != 1 ]; then
    echo "install_no_dds skipped: set IMUCAL_TEST_NO_DDS_BUILD=1 to build and install -DIMUCAL_WITH_DDS=OFF (minutes)"
    exit 77
  fi
fi
src=$1 build=$2 libdir=$3 version=$4 targets=$5 launcher=${6:-}
minor_version=${version%.*}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/imucal-install-test.XXXXXX")
pids=()
cleanup() {
  local p
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  rm -rf "$tmp"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
t0=$SECONDS
step() { echo "== [$((SECONDS - t0)) s] $*"; }
cmake_args=(-DCMAKE_BUILD_TYPE=Release)
[ -z "$launcher" ] || cmake_args+=(-DCMAKE_CXX_COMPILER_LAUNCHER="$launcher" -DCMAKE_C_COMPILER_LAUNCHER="$launcher")
jobs=${IMUCAL_TEST_JOBS:-2}

# check_package PREFIX TARGETS ABSENT: find_package in a fresh project, every target of TARGETS
# defined, none of ABSENT; a request for the next minor version refused (SameMinorVersion).
check_package() {
  local prefix=$1 present=$2 absent=$3 dir
  dir=$(mktemp -d "$tmp/find.XXXXXX")
  local next_minor
  next_minor=$(echo "$minor_version" | awk -F. '{print $1 "." $2 + 1}')
  cat > "$dir/CMakeLists.txt" <<CMAKE
cmake_minimum_required(VERSION 3.25)
project(find_imucal LANGUAGES CXX)
find_package(imucal $next_minor CONFIG QUIET)
if(imucal_FOUND)
  message(FATAL_ERROR "find_package(imucal $next_minor) accepted imucal \${imucal_VERSION}")
endif()
find_package(imucal $minor_version CONFIG REQUIRED)
foreach(t IN ITEMS ${present//,/ })
  if(NOT TARGET imucal::\${t})
    message(FATAL_ERROR "imucal::\${t} is not defined by \${imucal_DIR}")
  endif()
endforeach()
foreach(t IN ITEMS ${absent//,/ })
  if(TARGET imucal::\${t})
    message(FATAL_ERROR "imucal::\${t} is defined, but should not be")
  endif()
endforeach()
message(STATUS "imucal \${imucal_VERSION} at \${imucal_DIR}, DDS \${imucal_WITH_DDS}")
CMAKE
  cmake -S "$dir" -B "$dir/build" -DCMAKE_PREFIX_PATH="$prefix" > "$dir/log" 2>&1 ||
    { cat "$dir/log" >&2; fail "find_package(imucal) in a fresh project"; }
  grep "^-- imucal " "$dir/log"
}

# run_consumer_online BINARY CSV TRUTH: its biases within 6 standard deviations (and a floor) of
# the truth, the accelerometer's state calibrated.
run_consumer_online() {
  local bin=$1 csv=$2 truth=$3 out
  # The truth's biases and field magnitude as plain numbers (CMake reads JSON; awk does arithmetic).
  cat > "$tmp/truth.cmake" <<'CMAKE'
file(READ ${TRUTH} j)
foreach(kind accel mag)
  set(line "${kind}")
  foreach(i 0 1 2)
    string(JSON v GET "${j}" ${kind} b ${i})
    string(APPEND line " ${v}")
  endforeach()
  foreach(i 0 1 2)
    string(JSON v GET "${j}" ${kind} v_world ${i})
    string(APPEND line " ${v}")
  endforeach()
  message("${line}")
endforeach()
CMAKE
  cmake -DTRUTH="$truth" -P "$tmp/truth.cmake" > "$tmp/truth.txt" 2>&1 || { cat "$tmp/truth.txt"; fail "reading $truth"; }
  local field
  field=$(awk '$1 == "mag" { print sqrt($5 * $5 + $6 * $6 + $7 * $7) }' "$tmp/truth.txt")
  out=$("$bin" "$csv" --mag-radius "$field") || fail "$bin $csv"
  echo "$out"
  echo "$out" | grep -q "^accel state calibrated$" || fail "consumer_online: the accelerometer is not calibrated"
  { cat "$tmp/truth.txt"; echo "$out"; } | awk '
    NF == 7 && ($1 == "accel" || $1 == "mag") && !($1 in truth) { truth[$1] = 1; tb[$1,1] = $2; tb[$1,2] = $3; tb[$1,3] = $4; next }
    $2 == "b" { for (i = 1; i <= 3; ++i) eb[$1,i] = $(i + 2); next }
    $2 == "b_std" { for (i = 1; i <= 3; ++i) es[$1,i] = $(i + 2); next }
    END {
      bad = 0
      for (k in truth) for (i = 1; i <= 3; ++i) {
        d = eb[k,i] - tb[k,i]; if (d < 0) d = -d
        floor = (k == "accel") ? 0.002 : 0.1
        tol = 6 * es[k,i] + floor
        printf "%s b[%d]: estimate %.5g, truth %.5g, |error| %.3g, tolerance %.3g\n", k, i - 1, eb[k,i], tb[k,i], d, tol
        if (!(d <= tol) || es[k,i] == "") bad = 1
      }
      exit bad
    }' || fail "consumer_online: a bias is further from the truth than its tolerance"
}

# configure_off: a fresh -DIMUCAL_WITH_DDS=OFF build folder $tmp/off, Cyclone DDS and CLI11
# hidden; no DDS target, every library of TARGETS but transport.
configure_off() {
  step "-DIMUCAL_WITH_DDS=OFF: configure from scratch without Cyclone DDS and CLI11"
  off=$tmp/off
  cmake -S "$src" -B "$off" -DIMUCAL_WITH_DDS=OFF -DCMAKE_DISABLE_FIND_PACKAGE_CycloneDDS=ON \
    -DCMAKE_DISABLE_FIND_PACKAGE_CLI11=ON -DIMUCAL_BUILD_TESTS=OFF -DIMUCAL_BUILD_BENCH=OFF \
    "${cmake_args[@]}" > "$tmp/off.log" 2>&1 || { cat "$tmp/off.log"; fail "configuring with -DIMUCAL_WITH_DDS=OFF"; }
  cmake --build "$off" --target help > "$tmp/off-targets.txt"
  if grep -Eq '^\.\.\. (imucal|imucal_transport|imucal_idl)( |$)' "$tmp/off-targets.txt"; then
    fail "-DIMUCAL_WITH_DDS=OFF configures a DDS target: $(grep -E '^\.\.\. (imucal|imucal_transport|imucal_idl)( |$)' "$tmp/off-targets.txt")"
  fi
  off_targets=${targets/,transport/}
  for t in ${off_targets//,/ }; do
    grep -q "^\.\.\. imucal_$t$" "$tmp/off-targets.txt" || fail "-DIMUCAL_WITH_DDS=OFF has no imucal_$t"
  done
}

install_and_consume() {
  prefix=$tmp/prefix
  step "cmake --install $build --prefix <tmp>/prefix"
  cmake --install "$build" --prefix "$prefix" > "$tmp/install.log" || { cat "$tmp/install.log"; fail "cmake --install"; }
  for f in bin/imucal "$libdir/cmake/imucal/imucalConfig.cmake" "$libdir/cmake/imucal/imucalTargets.cmake" \
           "$libdir/cmake/imucal/imucalConfigVersion.cmake" "$libdir/pkgconfig/imucal.pc" \
           include/imucal/version.hpp include/imucal/estimator/online_ellipsoid.hpp \
           share/imucal/idl/imucal.idl share/imucal/idl/imucal.h share/imucal/idl/imucal.c \
           share/imucal/examples/cyclonedds-loopback.xml share/imucal/examples/imucal.env.example \
           lib/systemd/system/imucal@.service share/man/man1/imucal.1 share/man/man1/imucal-run.1 \
           share/imucal/wmm/WMM2025.COF share/imucal/wmm/README.md; do
    [ -e "$prefix/$f" ] || fail "not installed: $f"
  done
  # The installed imucal reads the installed World Magnetic Model, not the source tree's copy.
  "$prefix/bin/imucal" field --location 0,0 --date 2025 --json | grep -q "\"coefficients\": \"$prefix/share/imucal/wmm/WMM2025.COF\"" ||
    fail "imucal field does not read $prefix/share/imucal/wmm/WMM2025.COF"
  for t in ${targets//,/ }; do
    [ -e "$prefix/$libdir/libimucal_$t.a" ] || fail "not installed: $libdir/libimucal_$t.a"
  done
  grep -q "^ExecStart=$prefix/bin/imucal run " "$prefix/lib/systemd/system/imucal@.service" ||
    fail "the unit's ExecStart does not name $prefix/bin/imucal"

  step "imucal --version"
  v=$("$prefix/bin/imucal" --version) || fail "imucal --version"
  echo "$v"
  [[ "$v" =~ ^imucal\ ${version//./\\.}(\ \(git\ [^\)]+\))?$ ]] || fail "imucal --version printed '$v'"

  step "pkg-config"
  export PKG_CONFIG_PATH=$prefix/$libdir/pkgconfig
  pkg-config --exists imucal || fail "pkg-config --exists imucal"
  [ "$(pkg-config --modversion imucal)" = "$version" ] || fail "pkg-config --modversion imucal"
  pkg-config --cflags --libs imucal
  pkg-config --cflags imucal | grep -q -- "-I$prefix/include" || fail "imucal.pc's Cflags do not name $prefix/include"

  step "find_package(imucal $minor_version CONFIG REQUIRED): ${targets//,/ }"
  found=$(check_package "$prefix" "$targets" "") || exit 1
  echo "$found"

  step "examples/consumer against the prefix"
  cmake -S "$src/examples/consumer" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$prefix" "${cmake_args[@]}" \
    > "$tmp/consumer.log" 2>&1 || { cat "$tmp/consumer.log"; fail "configuring examples/consumer"; }
  cmake --build "$tmp/consumer" -j "$jobs" >> "$tmp/consumer.log" 2>&1 || { cat "$tmp/consumer.log"; fail "building examples/consumer"; }
  [ -x "$tmp/consumer/consumer_online_pc" ] || fail "consumer_online_pc (linked through pkg-config) was not built"

  step "consumer_online on a simulated lab tumble"
  "$prefix/bin/imucal" simulate --case lab --samples 1000 --seed 1 --out "$tmp/lab.csv" --truth "$tmp/truth.json" \
    2> "$tmp/simulate.err" || { cat "$tmp/simulate.err"; fail "imucal simulate"; }
  run_consumer_online "$tmp/consumer/consumer_online" "$tmp/lab.csv" "$tmp/truth.json"
  "$tmp/consumer/consumer_online_pc" "$tmp/lab.csv" > "$tmp/pc.out" || fail "consumer_online_pc"

  if [ -x "$tmp/consumer/consumer_params" ]; then
    step "consumer_params against imucal run (DDS domain 150, loopback)"
    export CYCLONEDDS_URI=file://$prefix/share/imucal/examples/cyclonedds-loopback.xml
    "$tmp/consumer/consumer_params" --domain 150 --count 3 --timeout 60 > "$tmp/params.out" 2> "$tmp/params.err" &
    pids+=($!)
    consumer=$!
    sleep 1  # the reader exists before the first accepted calibration
    "$prefix/bin/imucal" run --domain 150 --duration 60 --speed 15 > "$tmp/run.out" 2> "$tmp/run.err" &
    pids+=($!)
    service=$!
    wait "$service" || { cat "$tmp/run.err"; fail "imucal run exited $?"; }
    cat "$tmp/run.err"
    rc=0
    wait "$consumer" || rc=$?
    cat "$tmp/params.out"
    [ "$rc" -eq 0 ] || { cat "$tmp/params.err"; fail "consumer_params exited $rc"; }
    [ "$(grep -c '^params imu0 ' "$tmp/params.out")" -ge 3 ] || fail "consumer_params printed fewer than 3 params of imu0"
  else
    [[ "$found" != *"DDS ON"* ]] || fail "the package has DDS but consumer_params was not built"
  fi
}

build_off() {
  step "-DIMUCAL_WITH_DDS=OFF: build and install"
  cmake --build "$off" -j "$jobs" > "$tmp/off-build.log" 2>&1 || { tail -50 "$tmp/off-build.log"; fail "building with -DIMUCAL_WITH_DDS=OFF"; }
  cmake --install "$off" --prefix "$tmp/off-prefix" > "$tmp/off-install.log" || fail "installing the OFF build"
  [ ! -e "$tmp/off-prefix/bin/imucal" ] || fail "the OFF build installed bin/imucal"
  [ ! -e "$tmp/off-prefix/share/imucal/idl" ] || fail "the OFF build installed the IDL"
  check_package "$tmp/off-prefix" "$off_targets" transport
  PKG_CONFIG_PATH=$tmp/off-prefix/$libdir/pkgconfig pkg-config --exists imucal || fail "pkg-config (OFF)"
  cmake -S "$src/examples/consumer" -B "$tmp/off-consumer" -DCMAKE_PREFIX_PATH="$tmp/off-prefix" "${cmake_args[@]}" \
    > "$tmp/off-consumer.log" 2>&1 || { cat "$tmp/off-consumer.log"; fail "configuring examples/consumer (OFF)"; }
  cmake --build "$tmp/off-consumer" -j "$jobs" --target consumer_online >> "$tmp/off-consumer.log" 2>&1 ||
    { cat "$tmp/off-consumer.log"; fail "building consumer_online (OFF)"; }
  run_consumer_online "$tmp/off-consumer/consumer_online" "$tmp/lab.csv" "$tmp/truth.json"
}

if [ "$mode" = install ]; then
  install_and_consume
  configure_off
else
  step "a simulated lab tumble (the build's imucal)"
  "$build/bin/imucal" simulate --case lab --samples 1000 --seed 1 --out "$tmp/lab.csv" --truth "$tmp/truth.json" \
    2> "$tmp/simulate.err" || { cat "$tmp/simulate.err"; fail "imucal simulate"; }
  configure_off
  build_off
fi
step "done"
