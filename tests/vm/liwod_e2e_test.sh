#!/usr/bin/env bash
# ctest's runner of vm.liwod_e2e_test: simulates the drive here (liwo-sim costs ~17x more under QEMU TCG than
# natively), then runs tests/vm/run-in-vm.sh with the recording as an extra guest folder. The test finds it
# through LIWO_E2E_RECORDING (LIWO_* reaches the guest). Arguments: those of run-in-vm.sh.
set -euo pipefail
here=$(dirname "$(realpath "$0")")
bin=${LIWO_BINARY_DIR:?LIWO_BINARY_DIR not set (ctest sets it)}
rec=$(mktemp -d "${TMPDIR:-/tmp}/liwo-e2e-rec.XXXXXX")
trap 'rm -rf "$rec"' EXIT
# Keep in step with kDurationS in liwod_e2e_test.cpp.
"$bin/tools/liwo-sim" --scene urban_loop --seed 1 --duration 12 --out "$rec/sim" >"$rec/sim.log" 2>&1 ||
  { cat "$rec/sim.log"; echo "liwod_e2e_test.sh: liwo-sim failed" >&2; exit 1; }
export LIWO_E2E_RECORDING=$rec/sim
"$here/run-in-vm.sh" --file "$rec/sim" "$@"
