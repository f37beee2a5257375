#!/usr/bin/env bash
# check_deb.sh BUILD_DIR VERSION (ctest: install_deb): only with IMUCAL_TEST_DEB=1, as root, on a
# machine without an imucal package; otherwise it skips (exit 77). Packs the build as it is
# (`cpack -G DEB`; nothing is rebuilt when the tree is up to date) into a temporary folder,
# `dpkg -i`, runs /usr/bin/imucal --version and a short `imucal demo`, checks the unit with
# `systemd-analyze verify` (where systemd-analyze exists), then `dpkg -r imucal` and checks that
# no file or folder the package brought remains. The package is removed on any exit.
set -euo pipefail
build=$1 version=$2
skip() { echo "install_deb skipped: $*"; exit 77; }
[ "${IMUCAL_TEST_DEB:-0}" = 1 ] || skip "set IMUCAL_TEST_DEB=1 to pack, install and remove the .deb (as root; it installs into /usr)"
[ "$(id -u)" -eq 0 ] || skip "needs root (dpkg -i)"
if dpkg-query -W -f='${Status}' imucal 2>/dev/null | grep -q "ok installed"; then
  skip "an imucal package is installed already; this check would remove it"
fi
[ ! -e /usr/bin/imucal ] || skip "/usr/bin/imucal exists (not from a package)"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/imucal-deb-test.XXXXXX")
installed=0
cleanup() {
  if [ "$installed" = 1 ]; then dpkg -r imucal > /dev/null 2>&1 || true; fi
  rm -rf "$tmp"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
t0=$SECONDS
step() { echo "== [$((SECONDS - t0)) s] $*"; }

step "cpack -G DEB"
(cd "$build" && cpack -G DEB -B "$tmp/cpack") > "$tmp/cpack.log" 2>&1 || { cat "$tmp/cpack.log"; fail "cpack -G DEB"; }
deb=$tmp/cpack/imucal_${version}_amd64.deb
[ -f "$deb" ] || { ls "$tmp/cpack"; fail "no $(basename "$deb")"; }
dpkg-deb --field "$deb" Package Version Architecture Depends Recommends Section Maintainer
dpkg-deb --field "$deb" Depends | grep -q "libc6" || fail "Depends were not computed from the binaries"
dpkg-deb --contents "$deb" | awk '{ print $6 }' | sed 's|^\./|/|; s|/$||' | grep -v '^$' > "$tmp/contents"
for f in /usr/bin/imucal /usr/include/imucal/version.hpp /usr/share/imucal/idl/imucal.h \
         /usr/share/man/man1/imucal.1 /usr/share/man/man1/imucal-run.1 /usr/lib/pkgconfig/imucal.pc \
         /usr/lib/cmake/imucal/imucalConfig.cmake /usr/lib/systemd/system/imucal@.service; do
  grep -qx "$f" "$tmp/contents" || fail "the package has no $f"
done
# What was there before (/usr, /usr/bin, ...) may stay after dpkg -r; nothing else may.
while read -r p; do [ -e "$p" ] || [ -L "$p" ] && echo "$p"; done < "$tmp/contents" > "$tmp/before" || true

step "dpkg -i $(basename "$deb")"
dpkg -i "$deb" > "$tmp/dpkg.log" 2>&1 || { cat "$tmp/dpkg.log"; fail "dpkg -i"; }
installed=1
dpkg -L imucal > "$tmp/listed"

step "/usr/bin/imucal --version, imucal demo"
/usr/bin/imucal --version | grep -q "^imucal $version" || fail "/usr/bin/imucal --version"
/usr/bin/imucal --version
(cd "$tmp" && PATH=/usr/bin:/bin /usr/bin/imucal demo --samples 500) > "$tmp/demo.out" 2>&1 ||
  { cat "$tmp/demo.out"; fail "imucal demo"; }
head -20 "$tmp/demo.out"
grep -q "^ExecStart=/usr/bin/imucal run " /lib/systemd/system/imucal@.service || fail "the unit's ExecStart"

if command -v systemd-analyze > /dev/null; then
  step "systemd-analyze verify imucal@test.service"
  # An instance of the template, as systemd would load it for `systemctl start imucal@test`.
  mkdir "$tmp/units"
  cp /lib/systemd/system/imucal@.service "$tmp/units/imucal@.service"
  (cd "$tmp/units" && SYSTEMD_LOG_LEVEL=notice systemd-analyze verify --man=no ./imucal@test.service) > "$tmp/verify.log" 2>&1 ||
    { cat "$tmp/verify.log"; fail "systemd-analyze verify"; }
  cat "$tmp/verify.log"
else
  echo "systemd-analyze not found: the unit is not verified"
fi

step "dpkg -r imucal"
dpkg -r imucal > "$tmp/dpkg-r.log" 2>&1 || { cat "$tmp/dpkg-r.log"; fail "dpkg -r"; }
installed=0
left=$(while read -r p; do
  if { [ -e "$p" ] || [ -L "$p" ]; } && ! grep -qx "$p" "$tmp/before"; then echo "$p"; fi
done < "$tmp/listed")
[ -z "$left" ] || fail "dpkg -r left: $left"
echo "dpkg -r removed all $(wc -l < "$tmp/listed") paths the package listed (except the $(wc -l < "$tmp/before") that were there before)"
step "done"
