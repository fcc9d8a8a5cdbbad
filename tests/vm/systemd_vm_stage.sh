#!/usr/bin/env bash
# ctest vm.systemd_vm_stage: the systemd guest of systemd-vm.sh gets what a check needs wherever the checkout and
# build live (issue #16: a checkout under /tmp was invisible in the guest, whose /tmp is a fresh tmpfs). So
# everything handed to the harness here lives under /tmp on purpose, whatever TMPDIR says: the check script, a
# staged folder and a staged program that a unit sandboxed like liwod's runs. First, without booting: the harness
# refuses a check argument naming a host path under /tmp, which the guest could not open.
set -euo pipefail
here=$(dirname "$(realpath "$0")")
src=$(mktemp -d /tmp/liwo-systemd-vm-stage.XXXXXX)
trap 'rm -rf "$src"' EXIT
token=$(od -An -N8 -tx8 /dev/urandom | tr -d ' ')
mkdir "$src/data"
echo "$token" >"$src/data/token"
cat >"$src/probe" <<'PROBE'
#!/bin/sh
# Run by a sandboxed unit in the guest: its uid, then the token file named by $1.
id -u && cat "$1"
PROBE
chmod +x "$src/probe"
cp "$here/systemd_vm_stage_check.sh" "$src/"

set +e
out=$("$here/systemd-vm.sh" "$src/systemd_vm_stage_check.sh" "$src/data" 2>&1)
rc=$?
set -e
if ((rc != 2)) || ! grep -q 'stage it with --file' <<<"$out"; then
  echo "FAIL: systemd-vm.sh accepted a check argument under /tmp (exit $rc): $out"
  exit 1
fi
echo "PASS: a check argument under /tmp is refused before boot"

# HOST_SRC without its leading slash: the check tests that this host path is hidden, and the harness would
# (rightly) refuse it as a path.
rc=0
"$here/systemd-vm.sh" --timeout "${LIWO_VM_TIMEOUT:-300}" --file "$src/data" --file "$src/probe" \
  --env TOKEN="$token" --env HOST_SRC="${src#/}" "$src/systemd_vm_stage_check.sh" || rc=$?
exit "$rc"
