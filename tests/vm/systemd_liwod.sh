#!/usr/bin/env bash
# ctest vm.systemd_liwod: liwod's real unit under real systemd (in QEMU via systemd-vm.sh). Makes a short
# simulated recording on the host first (simulating under emulation would take minutes), stages it with the
# programs the check needs (the guest cannot see this build by its path when it lives under /tmp), then runs
# systemd_liwod_check.sh in the guest.  Usage: tests/vm/systemd_liwod.sh BUILD_DIR
set -euo pipefail
build=$(realpath "$1")
here=$(dirname "$(realpath "$0")")
work=$build/tests/vm-systemd-liwod
rm -rf "$work" && mkdir -p "$work"
"$build/tools/liwo-sim" --scene urban_loop --seed 3 --duration 20 --out "$work/rec" >"$work/sim.log" 2>&1 ||
  { cat "$work/sim.log"; exit 1; }
# Under QEMU's software emulation liwod runs 10-30x slower than natively (more when the host is busy), so in
# the guest: the recording plays at 1/4 speed, the watchdog allows 20 s, and the resume/stop limits are loose.
# The check still proves the mechanisms (READY, restart on SIGKILL, watchdog abort + restart, clean stop) and
# prints the measured times; the native restart-to-odometry time is measured by tests/integration instead.
cat >"$work/vm.conf" <<'CONF'
[Service]
WatchdogSec=20s
TimeoutStartSec=300s
TimeoutStopSec=30s
Environment=LIWO_VM_SLOW=1
CONF
exec "$here/systemd-vm.sh" --timeout "${LIWO_VM_TIMEOUT:-600}" --env RATE=0.25 --env RESUME_LIMIT_S=60 --env STOP_LIMIT_S=10 \
  --unit "$build/systemd/liwod.service" --unit-dropin liwod.service "$work/vm.conf" \
  --file "$build/daemon/liwod" --file "$build/tools/liwo-replay" --file "$build/tools/liwo-echo" --file "$work/rec" \
  "$here/systemd_liwod_check.sh"
