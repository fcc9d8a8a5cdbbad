#!/usr/bin/env bash
# ctest's runner of vm.liwod_can_faults_test (and of scripts/fault-table-can): simulates the drive here
# (liwo-sim costs ~17x more under QEMU TCG than natively), then runs tests/vm/run-in-vm.sh with the recording as
# an extra guest folder, found by the test through LIWO_E2E_RECORDING (LIWO_* reaches the guest).
# LIWO_CAN_FAULT_DRIVE_S: drive length (default 12 s; the tests' fault times assume 12). Arguments: run-in-vm.sh's.
set -euo pipefail
here=$(dirname "$(realpath "$0")")
bin=${LIWO_BINARY_DIR:?LIWO_BINARY_DIR not set (ctest sets it)}
export LIWO_CAN_FAULT_DRIVE_S=${LIWO_CAN_FAULT_DRIVE_S:-12}
rec=$(mktemp -d "${TMPDIR:-/tmp}/liwo-can-faults-rec.XXXXXX")
trap 'rm -rf "$rec"' EXIT
"$bin/tools/liwo-sim" --scene urban_loop --seed 1 --duration "$LIWO_CAN_FAULT_DRIVE_S" --out "$rec/sim" \
  >"$rec/sim.log" 2>&1 || { cat "$rec/sim.log"; echo "liwod_can_faults_test.sh: liwo-sim failed" >&2; exit 1; }
export LIWO_E2E_RECORDING=$rec/sim
"$here/run-in-vm.sh" --file "$rec/sim" "$@"
