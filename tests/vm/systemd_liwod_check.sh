#!/bin/sh
# Runs inside the systemd guest of tests/vm/systemd-vm.sh (PID 1 = systemd), as root.
# Usage: systemd_liwod_check.sh (no arguments): liwod, liwo-replay, liwo-echo and the recording rec/ are staged
# in $LIWO_VM_STAGE by tests/vm/systemd_liwod.sh; the host's build folder is not used (the guest may not see it).
# Checks liwod's real unit (systemd/liwod.service.in as installed by the build) under systemd:
#   1. Type=notify: `systemctl start` returns once liwod sent READY=1, i.e. after the sensors were seen;
#   2. odometry is published on DDS;
#   3. SIGKILL: systemd restarts it (Restart=on-failure) and odometry flows again; the time from the kill to
#      the first new odometry message is measured and must be below RESUME_LIMIT_S;
#   4. watchdog: a frozen liwod (SIGSTOP) misses WATCHDOG=1, systemd aborts and restarts it;
#   5. `systemctl stop` (SIGTERM) ends it cleanly (exit 0) within 1 s.
# LiDAR-only mode: it needs no standstill to initialise, so a restart while driving resumes at once.
set -u
stage=${LIWO_VM_STAGE:?not in the guest of tests/vm/systemd-vm.sh}
rec=$stage/rec work=${TMPDIR:-/tmp}
RESUME_LIMIT_S=${RESUME_LIMIT_S:-2.0}
STOP_LIMIT_S=${STOP_LIMIT_S:-1.0}
RATE=${RATE:-1}
fails=0
ok() { echo "PASS: $*"; }
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }
now() { date +%s.%N; }
wait_running() {  # until the unit's main process runs (not a restart or ExecStartPre in progress)
  i=0
  while [ "$(systemctl show -p SubState --value liwod)" != running ] && [ $i -lt 600 ]; do sleep 0.1; i=$((i + 1)); done
}
elapsed() { echo "$2 - $1" | bc -l 2>/dev/null || awk "BEGIN{print $2 - $1}"; }

export CYCLONEDDS_URI='<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>'
domain=7
echo_odom() {  # echo_odom COUNT TIMEOUT_S: exit 0 once COUNT odometry messages arrived
  "$stage/liwo-echo" --domain "$domain" --topic rt/liwo/odometry --count "$1" --timeout "$2" >/dev/null 2>&1
}

# The installed layout the unit expects: /usr/local/bin/liwod and /usr/local/etc/liwo/ (the guest's / is an
# overlay, so this does not touch the host). A copy, as `cmake --install` makes: the unit runs it sandboxed.
mkdir -p /usr/local/bin /usr/local/etc/liwo
cp "$stage/liwod" /usr/local/bin/liwod || { echo "FAIL: no staged liwod"; exit 1; }
"$stage/liwo-replay" --recording "$rec" --print-config >/usr/local/etc/liwo/liwod.yaml || { echo "FAIL: --print-config"; exit 1; }
# LiDAR-only, the test's DDS domain; the rest as the recording says.
sed -i -e 's/^mode: .*/mode: lidar/' /usr/local/etc/liwo/liwod.yaml
printf 'dds:\n  domain: %s\n' "$domain" >>/usr/local/etc/liwo/liwod.yaml
printf 'CYCLONEDDS_URI=%s\n' "$CYCLONEDDS_URI" >/usr/local/etc/liwo/liwod.env
/usr/local/bin/liwod --config /usr/local/etc/liwo/liwod.yaml --check-config || bad "liwod --check-config rejects the replay's config"
# The unit is the one the build configured (RestartSec=500ms, WatchdogSec=2s), installed by the harness.
systemctl daemon-reload

"$stage/liwo-replay" --recording "$rec" --only lidar --loop --rate "$RATE" >"$work/replay.log" 2>&1 &
replay=$!

t0=$(now)
if systemctl start liwod; then ok "liwod started (READY=1 after $(elapsed "$t0" "$(now)") s)"; else bad "systemctl start liwod"; fi
[ "$(systemctl show -p Type --value liwod)" = notify ] || bad "unit is not Type=notify"
if echo_odom 3 30; then ok "odometry published"; else bad "no odometry within 30 s"; fi

# 3. SIGKILL -> restart -> odometry again.
wait_running
restarts0=$(systemctl show -p NRestarts --value liwod)
t0=$(now)
systemctl kill -s SIGKILL liwod
sleep 0.2
if echo_odom 1 20; then
  dt=$(elapsed "$t0" "$(now)")
  echo "resume after SIGKILL: $dt s (limit $RESUME_LIMIT_S s)"
  if awk "BEGIN{exit !($dt < $RESUME_LIMIT_S)}"; then ok "resumed publishing in $dt s"; else bad "resumed only after $dt s"; fi
else
  bad "no odometry within 20 s after SIGKILL"
fi
restarts1=$(systemctl show -p NRestarts --value liwod)
[ "$restarts1" -gt "$restarts0" ] && ok "systemd restarted liwod (NRestarts $restarts0 -> $restarts1)" || bad "no restart counted"

# 4. Watchdog: freeze it; WatchdogSec passes without WATCHDOG=1; systemd aborts and restarts it.
wait_running
echo_odom 1 30 >/dev/null
t0=$(now)
systemctl kill -s SIGSTOP liwod
i=0
while [ "$(systemctl show -p NRestarts --value liwod)" = "$restarts1" ] && [ $i -lt 200 ]; do sleep 0.1; i=$((i + 1)); done
if [ "$(systemctl show -p NRestarts --value liwod)" != "$restarts1" ]; then
  ok "watchdog restarted a frozen liwod after $(elapsed "$t0" "$(now)") s"
  journalctl -u liwod --no-pager 2>/dev/null | grep -qi watchdog && ok "journal names the watchdog" || bad "journal does not mention the watchdog"
else
  bad "frozen liwod was not restarted within 20 s"
fi
echo_odom 1 20 && ok "odometry after the watchdog restart" || bad "no odometry after the watchdog restart"

# 5. Clean stop.
wait_running
echo_odom 1 30 >/dev/null
t0=$(now)
systemctl stop liwod
dt=$(elapsed "$t0" "$(now)")
result=$(systemctl show -p Result --value liwod)
[ "$result" = success ] && ok "stopped cleanly in $dt s" || bad "stop result '$result' after $dt s"
awk "BEGIN{exit !($dt < $STOP_LIMIT_S)}" || bad "stop took $dt s (> $STOP_LIMIT_S s)"

kill "$replay" 2>/dev/null
echo "---- liwod journal (last 30 lines)"
journalctl -u liwod --no-pager -n 30 2>/dev/null
echo "systemd_liwod_check: $fails failures"
[ "$fails" = 0 ]
