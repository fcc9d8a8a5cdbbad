#!/bin/sh
# Runs inside the systemd guest of tests/vm/systemd-vm.sh for tests/vm/systemd_vm_stage.sh, which staged data/
# (holding $TOKEN) and probe from host folder /$HOST_SRC under /tmp, and this script from there too.
set -u
stage=${LIWO_VM_STAGE:?not in the guest of tests/vm/systemd-vm.sh}
fails=0
ok() { echo "PASS: $*"; }
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

# What this test is about: the host's folder is not visible in the guest by its own path.
[ ! -e "/$HOST_SRC/data/token" ] && ok "host path /$HOST_SRC is hidden in the guest" ||
  bad "host path /$HOST_SRC is visible in the guest: the test no longer covers a hidden checkout"
[ "$0" = "$stage/systemd_vm_stage_check.sh" ] && ok "check script runs from the stage" || bad "check script runs as $0"
[ "$(cat "$stage/data/token" 2>&1)" = "$TOKEN" ] && ok "staged folder arrived" || bad "staged data/token is not the token"
if touch "$stage/data/written" 2>/dev/null; then bad "the stage is writable"; else ok "the stage is read-only"; fi
# A unit sandboxed like liwod's (throw-away user, strict /, no /home, private /tmp) can run a staged program.
# (A unit file, not systemd-run: the guest has no D-Bus broker.)
cat >/run/systemd/system/liwo-stage-probe.service <<UNIT
[Service]
Type=oneshot
ExecStart=$stage/probe $stage/data/token
StandardOutput=file:/run/liwo-stage-probe.out
StandardError=inherit
DynamicUser=yes
ProtectSystem=strict
ProtectHome=yes
PrivateTmp=yes
UNIT
systemctl daemon-reload
systemctl start liwo-stage-probe.service || bad "the sandboxed probe unit failed"
out=$(cat /run/liwo-stage-probe.out 2>&1)
uid=$(echo "$out" | sed -n 1p) got=$(echo "$out" | sed -n 2p)
if [ "$got" = "$TOKEN" ] && [ -n "$uid" ] && [ "$uid" != 0 ]; then
  ok "a DynamicUser unit (uid $uid) ran the staged probe on the staged data"
else
  bad "sandboxed probe unit printed: $out"
  journalctl -u liwo-stage-probe --no-pager 2>/dev/null | tail -5
fi
echo "systemd_vm_stage_check: $fails failures"
[ "$fails" = 0 ]
