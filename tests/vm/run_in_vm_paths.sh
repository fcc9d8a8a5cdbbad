#!/usr/bin/env bash
# ctest vm.run_in_vm_paths: the guest of run-in-vm.sh holds each file at the path its caller named, wherever the
# checkout lives (issue #16): under /tmp (whatever TMPDIR says) and through a symlink, which CMake keeps in
# LIWO_BINARY_DIR and LIWO_SOURCE_DIR for a checkout reached by a link. The "test binary" is a shell script that
# reads a file by that linked name in the guest. Only the guest's copy is in question, so this needs QEMU: where
# it is absent (vm tests then run on this host's vcan0), the test is skipped (exit 77), saying so.
set -euo pipefail
here=$(dirname "$(realpath "$0")")
command -v qemu-system-x86_64 >/dev/null || { echo "SKIP: no qemu-system-x86_64, so no guest to check"; exit 77; }
src=$(mktemp -d /tmp/liwo-run-in-vm-paths.XXXXXX)
trap 'rm -rf "$src"' EXIT
mkdir "$src/real"
ln -s real "$src/link"
export LIWO_PATHS_TOKEN LIWO_PATHS_FILE=$src/link/data/token  # LIWO_* reaches the guest
LIWO_PATHS_TOKEN=$(od -An -N8 -tx8 /dev/urandom | tr -d ' ')
mkdir "$src/real/data"
echo "$LIWO_PATHS_TOKEN" >"$src/real/data/token"
cat >"$src/real/probe" <<'PROBE'
#!/bin/sh
# In the guest: the staged folder is readable by the name the caller used.
echo "probe: $0 reads $LIWO_PATHS_FILE"
[ "$(cat "$LIWO_PATHS_FILE")" = "$LIWO_PATHS_TOKEN" ]
PROBE
chmod +x "$src/real/probe"
"$here/run-in-vm.sh" --vm --timeout "${LIWO_VM_TIMEOUT:-150}" --file "$src/link/data" "$src/link/probe"
