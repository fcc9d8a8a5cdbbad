#!/usr/bin/env bash
# ctest vm.systemd_liwod: liwod's real unit under real systemd (in QEMU via systemd-vm.sh). Makes a short
# simulated recording on the host first (the guest sees the host tree read-only), then runs
# systemd_liwod_check.sh in the guest.  Usage: tests/vm/systemd_liwod.sh BUILD_DIR
set -euo pipefail
build=$(realpath "$1")
here=$(dirname "$(realpath "$0")")
work=$build/tests/vm-systemd-liwod
rm -rf "$work" && mkdir -p "$work"
"$build/tools/liwo-sim" --scene urban_loop --seed 3 --duration 20 --out "$work/rec" >"$work/sim.log" 2>&1 ||
  { cat "$work/sim.log"; exit 1; }
exec "$here/systemd-vm.sh" --timeout "${LIWO_VM_TIMEOUT:-400}" --unit "$build/systemd/liwod.service" \
  "$here/systemd_liwod_check.sh" "$build" "$work/rec" "$work"
