#!/usr/bin/env bash
# Runs test binaries where SocketCAN works: directly on this host if vcan0 exists (or can be created), otherwise
# inside a small QEMU guest (Debian's kernel, busybox initramfs) that has vcan0. Every binary runs with
# LIWO_REQUIRE_VCAN=1, so a missing vcan0 fails instead of skipping. Exit status 0 only if every binary passed;
# non-zero if any failed or the VM could not be built or run -- never a silent skip.
#
# Usage: tests/vm/run-in-vm.sh [options] TEST_BINARY...
#   --bin PATH       extra executable for the guest (copied with its libraries, same path); repeatable
#   --file PATH      extra file or folder for the guest (same absolute path); repeatable
# Guest copies sit at the absolute path as named (symlinks in it kept, not resolved): a test looks files up by the
# paths CMake and ctest gave it (LIWO_BINARY_DIR, LIWO_SOURCE_DIR), which keep a symlinked checkout's link.
#   --vm             use the VM even if this host has vcan
#   --host           never use the VM (fail if vcan is unavailable here)
#   --cache DIR      kernel cache (default $LIWO_VM_CACHE, else ${XDG_CACHE_HOME:-~/.cache}/liwo-vm)
#   --timeout SEC    wall-clock limit of the QEMU run (default $LIWO_VM_TIMEOUT, else 150)
#   --smp N          guest CPUs (default $LIWO_VM_SMP, else 1); multi-threaded TCG gives each its own host thread
#   --keep           keep the guest work folder (initramfs, console.log, results.log) and print its path
# Environment passed to the guest: CI, LIWO_*, GTEST_*, ASAN/UBSAN/LSAN_OPTIONS, plus LIWO_VM_GUEST=1.
# LIWO_VM_MEM: guest RAM (default 512M).
set -euo pipefail

die() { echo "run-in-vm: error: $*" >&2; exit 2; }
log() { echo "run-in-vm: $*" >&2; }

bins=() extra_bins=() extra_files=()
mode=auto keep=0
cache=${LIWO_VM_CACHE:-${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/liwo-vm}
vm_timeout=${LIWO_VM_TIMEOUT:-150}
smp=${LIWO_VM_SMP:-1}
while (($#)); do
  case "$1" in
    --bin) extra_bins+=("$(realpath -s "$2")"); shift 2 ;;
    --file) extra_files+=("$(realpath -s "$2")"); shift 2 ;;
    --vm) mode=vm; shift ;;
    --host) mode=host; shift ;;
    --cache) cache=$2; shift 2 ;;
    --timeout) vm_timeout=$2; shift 2 ;;
    --smp) smp=$2; shift 2 ;;
    --keep) keep=1; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) die "unknown option $1" ;;
    *) bins+=("$(realpath -s "$1")"); shift ;;
  esac
done
((${#bins[@]})) || die "no test binaries given (see --help)"
[[ "$smp" =~ ^[1-9][0-9]*$ ]] || die "--smp wants a positive number, got '$smp'"
[[ "$vm_timeout" =~ ^[1-9][0-9]*$ ]] || die "--timeout wants whole seconds, got '$vm_timeout'"
for b in "${bins[@]}" "${extra_bins[@]}"; do [ -x "$b" ] || die "not an executable: $b"; done
for f in "${extra_files[@]}"; do [ -e "$f" ] || die "no such file: $f"; done

# ---------------------------------------------------------------------------------------------------- host
host_has_vcan() {
  command -v ip >/dev/null || return 1
  ip link show vcan0 >/dev/null 2>&1 && return 0
  if command -v modprobe >/dev/null; then modprobe vcan >/dev/null 2>&1 || true; fi
  ip link add dev vcan0 type vcan >/dev/null 2>&1 || return 1
  ip link set vcan0 up >/dev/null 2>&1 || return 1
}

if [ "$mode" != vm ] && host_has_vcan; then
  ip link set vcan0 up >/dev/null 2>&1 || true
  log "vcan0 available on this host: running ${#bins[@]} binaries directly"
  fails=0
  for b in "${bins[@]}"; do
    rc=0
    LIWO_REQUIRE_VCAN=1 "$b" || rc=$?
    if ((rc == 0)); then log "PASS $(basename "$b")"; else log "FAIL $(basename "$b") (exit $rc)"; fails=$((fails + 1)); fi
  done
  ((fails == 0)) || { log "$fails of ${#bins[@]} binaries failed (host)"; exit 1; }
  log "all ${#bins[@]} binaries passed (host)"
  exit 0
fi
[ "$mode" != host ] || die "--host given but vcan0 is not available here (try: modprobe vcan)"

# ------------------------------------------------------------------------------------------------- kernel
for t in qemu-system-x86_64 xz dpkg-deb apt-get apt-cache timeout flock ldd; do
  command -v "$t" >/dev/null || die "$t not found: run scripts/setup (needs qemu-system-x86, busybox-static, xz-utils)"
done
busybox=$(command -v busybox) || die "busybox not found: install busybox-static"
ldd "$busybox" >/dev/null 2>&1 && die "$busybox is not static: install busybox-static"

mkdir -p "$cache"
cache=$(realpath "$cache")
# The kernel package that linux-image-amd64 points at now, e.g. linux-image-6.1.0-58-amd64.
# Asked again at most once a day (apt-cache takes a second or two); the answer is kept in $cache/current.
kpkg=${LIWO_VM_KERNEL_PKG:-}
if [ -z "$kpkg" ] && [ -n "$(find "$cache/current" -mmin -1440 2>/dev/null)" ]; then kpkg=$(cat "$cache/current"); fi
kernel_pkg() { apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}'; }
if [ -z "$kpkg" ]; then
  kpkg=$(kernel_pkg)
  if [ -z "$kpkg" ] && [ "$(id -u)" -eq 0 ]; then  # fresh container without apt lists
    log "apt knows no linux-image-amd64: running apt-get update"
    apt-get -o DPkg::Lock::Timeout=300 -qq update >&2 || true
    kpkg=$(kernel_pkg)
  fi
  [ -z "$kpkg" ] || echo "$kpkg" >"$cache/current"
fi
if [ -z "$kpkg" ]; then  # offline: the newest kernel already cached
  for d in "$cache"/linux-image-*-amd64; do [ -d "$d" ] && kpkg=$(basename "$d"); done
fi
[ -n "$kpkg" ] || die "cannot find the Debian kernel package (apt-cache depends linux-image-amd64 gave nothing)"
kdir=$cache/$kpkg

fetch_kernel() {  # fills $kdir with vmlinux (or vmlinuz) and modules/*.ko; runs under the cache lock
  local tmp deb vmlinuz off mod
  tmp=$(mktemp -d "$cache/.fetch.XXXXXX")
  log "fetching $kpkg with apt-get download (once; cached in $kdir)"
  (cd "$tmp" && apt-get -o DPkg::Lock::Timeout=300 -o Acquire::Retries=3 -q download "$kpkg" >&2) ||
    { rm -rf "$tmp"; die "apt-get download $kpkg failed (network or apt lists? try apt-get update)"; }
  deb=$(ls "$tmp"/*.deb)
  dpkg-deb --fsys-tarfile "$deb" | tar -x -C "$tmp" --wildcards './boot/vmlinuz-*' \
    './lib/modules/*/kernel/drivers/net/can/*' './lib/modules/*/kernel/net/can/*'
  mkdir -p "$tmp/out/modules"
  for mod in drivers/net/can/dev/can-dev drivers/net/can/vcan net/can/can net/can/can-raw; do
    local src
    src=$(ls "$tmp"/lib/modules/*/kernel/$mod.ko* 2>/dev/null | head -n1) || true
    [ -n "$src" ] || { rm -rf "$tmp"; die "module $mod missing from $kpkg"; }
    case "$src" in
      *.xz) xz -dc "$src" >"$tmp/out/modules/$(basename "$mod").ko" ;;
      *) cp "$src" "$tmp/out/modules/$(basename "$mod").ko" ;;
    esac
  done
  vmlinuz=$(ls "$tmp"/boot/vmlinuz-*)
  # Booting the uncompressed kernel (PVH entry) halves boot time under TCG. It is the XZ stream inside vmlinuz;
  # xz complains about the trailing data after it, so judge by the ELF header, not by xz's exit status.
  off=$(LC_ALL=C grep -obUaP '\xfd7zXZ\x00' "$vmlinuz" | head -n1 | cut -d: -f1 || true)
  if [ -n "$off" ]; then tail -c +$((off + 1)) "$vmlinuz" | xz -dcq >"$tmp/out/vmlinux" 2>/dev/null || true; fi
  if [ -s "$tmp/out/vmlinux" ] && [ "$(head -c 4 "$tmp/out/vmlinux" | od -An -tx1 | tr -d ' ')" = 7f454c46 ]; then
    rm -f "$tmp/out/vmlinuz"
  else
    log "could not cut the uncompressed kernel out of vmlinuz; booting the compressed one (slower)"
    rm -f "$tmp/out/vmlinux"
    cp "$vmlinuz" "$tmp/out/vmlinuz"
  fi
  rm -rf "$kdir"
  mv "$tmp/out" "$kdir"
  rm -rf "$tmp"
}

exec 9>"$cache/.lock"
flock 9  # parallel ctest jobs: one fetches, the others wait and reuse
kernel_cached() { [ -e "$kdir/modules/can-raw.ko" ] && { [ -e "$kdir/vmlinux" ] || [ -e "$kdir/vmlinuz" ]; }; }
kernel_cached || fetch_kernel
flock -u 9
kernel=$kdir/vmlinux
[ -e "$kernel" ] || kernel=$kdir/vmlinuz

# ---------------------------------------------------------------------------------------------- initramfs
work=$(mktemp -d "${TMPDIR:-/tmp}/liwo-vm.XXXXXX")
cleanup() { if ((keep)); then log "kept $work"; else rm -rf "$work"; fi; }
trap cleanup EXIT
root=$work/root
mkdir -p "$root"/{bin,proc,sys,dev,tmp,etc,lib/liwo-modules}
cp "$busybox" "$root/bin/busybox"
ln -s busybox "$root/bin/sh"  # the other applet links are made by the guest's init (busybox --install)
cp "$kdir"/modules/*.ko "$root/lib/liwo-modules/"

copy_with_libs() {  # an executable at its own path plus every library ldd lists (static binaries: none)
  local f lib
  f=$1
  mkdir -p "$root$(dirname "$f")"
  cp -L "$f" "$root$f"
  while read -r lib; do
    [ -e "$root$lib" ] && continue
    mkdir -p "$root$(dirname "$lib")"
    cp -L "$lib" "$root$lib"
  done < <({ ldd "$f" 2>/dev/null || true; } | awk '{for (i = 1; i <= NF; ++i) if ($i ~ /^\//) print $i}')
}
for b in "${bins[@]}" "${extra_bins[@]}"; do copy_with_libs "$b"; done
for f in "${extra_files[@]}"; do mkdir -p "$root$(dirname "$f")"; cp -aL "$f" "$root$f"; done  # -L: a linked name too

{  # the guest's environment: what CI and the sanitizers need, plus the harness contract
  echo "export LIWO_REQUIRE_VCAN=1 GTEST_COLOR=no HOME=/tmp TMPDIR=/tmp PATH=/bin"
  while IFS='=' read -r -d '' k v; do
    case "$k" in
      CI|LIWO_*|GTEST_*|ASAN_OPTIONS|UBSAN_OPTIONS|LSAN_OPTIONS) printf 'export %s=%q\n' "$k" "$v" ;;
    esac
  done < <(env -0)
  echo "export LIWO_REQUIRE_VCAN=1 LIWO_VM_GUEST=1"  # LIWO_VM_GUEST: tests may size work for emulated CPUs
} >"$root/etc/liwo-env"
printf '%s\n' "${bins[@]}" >"$root/etc/liwo-tests"

cat >"$root/init" <<'INIT'
#!/bin/sh
# Guest side of run-in-vm.sh: set up vcan0 and lo, run each test, report on ttyS1 and through isa-debug-exit.
/bin/busybox --install -s /bin  # never links busybox over itself
mount -t proc proc /proc; mount -t sysfs sysfs /sys; mount -t devtmpfs devtmpfs /dev  # / is the writable initramfs
report() { echo "$*" >/dev/ttyS1; }
finish() {  # writes the failure count to port 0xf4: QEMU exits with (count << 1) | 1
  n=$1; [ "$n" -gt 127 ] && n=127
  sync
  printf "$(printf '\\%03o' "$n")" | dd of=/dev/port bs=1 seek=244 count=1 2>/dev/null
  poweroff -f
}
setup_ok=1
for m in can-dev vcan can can-raw; do
  insmod /lib/liwo-modules/$m.ko || { report "LIWO-VM SETUP-FAIL insmod $m"; setup_ok=0; }
done
ip link set lo up || { report "LIWO-VM SETUP-FAIL lo"; setup_ok=0; }
ip link add dev vcan0 type vcan && ip link set vcan0 up || { report "LIWO-VM SETUP-FAIL vcan0"; setup_ok=0; }
. /etc/liwo-env
cd /tmp
fails=0; total=0
[ "$setup_ok" = 1 ] || fails=1
while read -r t; do
  total=$((total + 1))
  echo "==== run-in-vm guest: $t"
  "$t" </dev/null 2>&1
  rc=$?
  report "LIWO-VM RESULT rc=$rc $t"
  [ "$rc" = 0 ] || fails=$((fails + 1))
done </etc/liwo-tests
if [ "$fails" = 0 ]; then report "LIWO-VM PASS $total"; else report "LIWO-VM FAIL $fails of $total"; fi
finish "$fails"
INIT
chmod +x "$root/init"
(cd "$root" && find . | "$busybox" cpio -o -H newc 2>/dev/null) >"$work/initramfs.cpio"
log "initramfs $(du -h "$work/initramfs.cpio" | cut -f1), kernel $(basename "$kdir"), $smp CPU(s), ${LIWO_VM_MEM:-512M}"

# -------------------------------------------------------------------------------------------------- boot
: >"$work/console.log"
: >"$work/results.log"
start_ns=$(date +%s%N)
set +e
timeout --kill-after=5 "$vm_timeout" qemu-system-x86_64 \
  -accel tcg,thread=multi -cpu max -m "${LIWO_VM_MEM:-512M}" -smp "$smp" \
  -nodefaults -no-reboot -display none -monitor none -nic none \
  -serial "file:$work/console.log" -serial "file:$work/results.log" \
  -device isa-debug-exit,iobase=0xf4,iosize=0x04 \
  -kernel "$kernel" -initrd "$work/initramfs.cpio" \
  -append "console=ttyS0 quiet loglevel=3 panic=-1 rdinit=/init"
qrc=$?
set -e
elapsed_ms=$((($(date +%s%N) - start_ns) / 1000000))
elapsed=$((elapsed_ms / 1000)).$(printf '%03d' $((elapsed_ms % 1000)))

# Test output first (console.log holds the guest console: the tests' stdout/stderr), then the verdict.
sed 's/\r$//' "$work/console.log"
echo "---- run-in-vm: guest results (qemu exit $qrc, ${elapsed} s) ----"
sed 's/\r$//' "$work/results.log"
results=$(tr -d '\r' <"$work/results.log")
ok=1
case "$qrc" in
  1) ;;
  124|137) log "QEMU timed out after ${vm_timeout} s (guest hung?)"; ok=0 ;;
  0) log "guest powered off without a verdict (kernel panic or init died)"; ok=0 ;;
  *) if ((qrc & 1)); then log "guest reports $((qrc >> 1)) failures"; else log "QEMU failed (exit $qrc)"; fi; ok=0 ;;
esac
grep -q '^LIWO-VM PASS ' <<<"$results" || ok=0
for b in "${bins[@]}"; do
  grep -qxF "LIWO-VM RESULT rc=0 $b" <<<"$results" || { log "no passing result for $b"; ok=0; }
done
if ((ok)); then
  log "all ${#bins[@]} binaries passed in the VM (${elapsed} s for boot + tests)"
  exit 0
fi
log "VM run FAILED"
exit 1
