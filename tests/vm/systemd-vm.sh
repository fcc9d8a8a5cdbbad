#!/usr/bin/env bash
# Boots a QEMU guest whose init is the real systemd of this host (its / over 9p, read-only, under a tmpfs
# overlay), installs the given unit files, and runs CHECK_SCRIPT as a oneshot service. The check script's exit
# status is the verdict. This is how liwod's unit (Type=notify, watchdog, Restart=, sandboxing, DynamicUser) is
# tested under a real service manager on machines whose PID 1 is not systemd. The guest also has vcan0.
#
# Usage: tests/vm/systemd-vm.sh [--unit FILE]... [--file PATH]... [--timeout SEC] [--keep] CHECK_SCRIPT [ARGS...]
#   --unit FILE    copied into the guest's /etc/systemd/system/ (repeatable; drop-in dirs: NAME.service.d/x.conf
#                  via --unit-dropin NAME.service FILE)
#   --unit-dropin UNIT FILE   installed as /etc/systemd/system/UNIT.d/FILE's basename
#   --file PATH    file or folder (symlinks followed) staged for the guest as /opt/liwo-vm/BASENAME (repeatable;
#                  names must differ); the check finds the folder in $LIWO_VM_STAGE
#   --env K=V      environment variable for the check script (repeatable)
#   --timeout SEC  wall-clock limit of the QEMU run (default $LIWO_VM_TIMEOUT, else 300)
#   --keep         keep the work folder and print its path
# The guest sees the host's / read-only, except /tmp, /var/{tmp,log,cache,lib} and /run, which are empty tmpfs
# there (a checkout or build under /tmp is invisible), and a sandboxed unit sees less still (ProtectHome=,
# PrivateTmp=). So whatever the check needs from a checkout or build comes in with --file, through a read-only
# 9p share of a copy, never by its host path; CHECK_SCRIPT itself is staged the same way and runs from
# /opt/liwo-vm. An ARG or --env value naming a host path under those tmpfs folders is refused (exit 2). The check
# script writes to /tmp or /var/lib (tmpfs). Exit status: the check script's (0 = pass); 2 = harness problem;
# 124 = timeout.
set -euo pipefail

die() { echo "systemd-vm: error: $*" >&2; exit 2; }
log() { echo "systemd-vm: $*" >&2; }

units=() dropins=() files=() envs=() keep=0
vm_timeout=${LIWO_VM_TIMEOUT:-300}
cache=${LIWO_VM_CACHE:-${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/liwo-vm}
while (($#)); do
  case "$1" in
    --unit) units+=("$(realpath "$2")"); shift 2 ;;
    --unit-dropin) dropins+=("$2=$(realpath "$3")"); shift 3 ;;
    --file) files+=("$(realpath "$2")"); shift 2 ;;
    --env) envs+=("$2"); shift 2 ;;
    --timeout) vm_timeout=$2; shift 2 ;;
    --keep) keep=1; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) die "unknown option $1" ;;
    *) break ;;
  esac
done
(($#)) || die "no check script given (see --help)"
check=$(realpath "$1"); shift
[ -x "$check" ] || die "check script is not executable: $check"
for f in "${files[@]}"; do [ -e "$f" ] || die "no such file: $f"; done
# Folders the guest's stage 1 covers with an empty tmpfs: host scratch and state stay out of the guest
# (tmpfiles and services would crawl them over 9p), and so does anything stored below them.
tmpfs_dirs="tmp var/tmp var/log var/cache var/lib run"
guest_stage=/opt/liwo-vm
hidden_in_guest() {  # hidden_in_guest PATH: PATH exists here but the guest cannot see it
  local p d
  [[ "$1" == /* ]] && [ -e "$1" ] || return 1
  p=$(realpath "$1")  # the guest resolves symlinks too: judge where they lead
  for d in $tmpfs_dirs; do [[ "$p" == "/$d/"* ]] && return 0; done
  return 1
}
for a in "$@" "${envs[@]#*=}"; do  # fail here, on every machine, not only where the checkout is under /tmp
  ! hidden_in_guest "$a" || die "'$a' is under a folder the guest replaces with an empty tmpfs" \
    "($tmpfs_dirs): stage it with --file and use its path under \$LIWO_VM_STAGE ($guest_stage)"
done
[ -x /lib/systemd/systemd ] || die "/lib/systemd/systemd not found: this harness boots the host's systemd"
for t in qemu-system-x86_64 xz dpkg-deb apt-get apt-cache timeout flock; do
  command -v "$t" >/dev/null || die "$t not found: run scripts/setup"
done
busybox=$(command -v busybox) || die "busybox not found: install busybox-static"

# --------------------------------------------------------------------------------------- kernel + modules
mkdir -p "$cache"
cache=$(realpath "$cache")
kpkg=${LIWO_VM_KERNEL_PKG:-}
[ -n "$kpkg" ] || kpkg=$(cat "$cache/current" 2>/dev/null || true)
[ -n "$kpkg" ] || kpkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
[ -n "$kpkg" ] || die "cannot find the Debian kernel package (apt-cache depends linux-image-amd64 gave nothing)"
kdir=$cache/$kpkg-systemd
mods="drivers/virtio/virtio_ring drivers/virtio/virtio drivers/virtio/virtio_pci_legacy_dev
  drivers/virtio/virtio_pci_modern_dev drivers/virtio/virtio_pci net/9p/9pnet net/9p/9pnet_virtio fs/netfs/netfs
  fs/fscache/fscache fs/9p/9p fs/overlayfs/overlay drivers/net/can/dev/can-dev drivers/net/can/vcan net/can/can
  net/can/can-raw"
fetch() {
  local tmp deb vmlinuz off m src
  tmp=$(mktemp -d "$cache/.fetch-systemd.XXXXXX")
  log "fetching $kpkg (once; cached in $kdir)"
  (cd "$tmp" && apt-get -o DPkg::Lock::Timeout=300 -o Acquire::Retries=3 -q download "$kpkg" >&2) ||
    { rm -rf "$tmp"; die "apt-get download $kpkg failed"; }
  deb=$(ls "$tmp"/*.deb)
  dpkg-deb --fsys-tarfile "$deb" | tar -x -C "$tmp" --wildcards './boot/vmlinuz-*' \
    './lib/modules/*/kernel/drivers/virtio/*' './lib/modules/*/kernel/net/9p/*' './lib/modules/*/kernel/fs/9p/*' \
    './lib/modules/*/kernel/fs/netfs/*' './lib/modules/*/kernel/fs/fscache/*' './lib/modules/*/kernel/fs/overlayfs/*' \
    './lib/modules/*/kernel/drivers/net/can/*' './lib/modules/*/kernel/net/can/*'
  mkdir -p "$tmp/out/modules"
  for m in $mods; do
    src=$(ls "$tmp"/lib/modules/*/kernel/$m.ko* 2>/dev/null | head -n1) || true
    [ -n "$src" ] || { rm -rf "$tmp"; die "module $m missing from $kpkg"; }
    case "$src" in *.xz) xz -dc "$src" >"$tmp/out/modules/$(basename "$m").ko" ;; *) cp "$src" "$tmp/out/modules/$(basename "$m").ko" ;; esac
  done
  vmlinuz=$(ls "$tmp"/boot/vmlinuz-*)
  off=$(LC_ALL=C grep -obUaP '\xfd7zXZ\x00' "$vmlinuz" | head -n1 | cut -d: -f1 || true)
  if [ -n "$off" ]; then tail -c +$((off + 1)) "$vmlinuz" | xz -dcq >"$tmp/out/vmlinux" 2>/dev/null || true; fi
  if [ ! -s "$tmp/out/vmlinux" ] || [ "$(head -c 4 "$tmp/out/vmlinux" | od -An -tx1 | tr -d ' ')" != 7f454c46 ]; then
    rm -f "$tmp/out/vmlinux"
    cp "$vmlinuz" "$tmp/out/vmlinuz"
  fi
  rm -rf "$kdir"
  mv "$tmp/out" "$kdir"
  rm -rf "$tmp"
}
exec 9>"$cache/.lock-systemd"
flock 9
[ -e "$kdir/modules/overlay.ko" ] || fetch
flock -u 9
kernel=$kdir/vmlinux
[ -e "$kernel" ] || kernel=$kdir/vmlinuz

# ------------------------------------------------------------------------------------------- initramfs
work=$(mktemp -d "${TMPDIR:-/tmp}/liwo-systemd-vm.XXXXXX")
cleanup() { if ((keep)); then log "kept $work"; else rm -rf "$work"; fi; }
trap cleanup EXIT
root=$work/root
mkdir -p "$root"/{bin,proc,sys,dev,lower,upper,newroot,lib/mods,stage/units,stage/dropins}
# The guest's /opt/liwo-vm: copies (not links: the guest would resolve a link to the host path) of the check
# script and the --file paths, exported read-only over 9p, so nothing the check uses depends on where the
# checkout or build lives on this host.
stage=$work/stage
mkdir -m 755 "$stage"
stage_copy() {
  local name
  name=$(basename "$1")
  [ ! -e "$stage/$name" ] || die "two staged files are named $name (the check script's name counts too)"
  cp -RL --preserve=mode,timestamps "$1" "$stage/$name"
}
stage_copy "$check"
for f in "${files[@]}"; do stage_copy "$f"; done
chmod -R a+rX "$stage"  # like an installed tree: a unit's DynamicUser must read it, whatever umask made the files
echo "$tmpfs_dirs" >"$root/stage/tmpfs-dirs"
echo "$guest_stage" >"$root/stage/guest-stage"
cp "$busybox" "$root/bin/busybox"
ln -s busybox "$root/bin/sh"
cp "$kdir"/modules/*.ko "$root/lib/mods/"
for u in "${units[@]}"; do cp "$u" "$root/stage/units/"; done
for d in "${dropins[@]}"; do
  mkdir -p "$root/stage/dropins/${d%%=*}.d"
  cp "${d#*=}" "$root/stage/dropins/${d%%=*}.d/"
done
# The check runs as a oneshot service; its verdict leaves through isa-debug-exit ((rc << 1) | 1).
{
  echo '#!/bin/sh'
  printf 'export LIWO_VM_STAGE=%q\n' "$guest_stage"
  for e in "${envs[@]}"; do printf 'export %q\n' "$e"; done
  printf '%q ' "$guest_stage/$(basename "$check")" "$@"
  echo '>/dev/ttyS1 2>&1'
  cat <<'RUN'
rc=$?
echo "LIWO-SYSTEMD-VM rc=$rc" >/dev/ttyS1
sync
[ "$rc" -gt 127 ] && rc=127
printf "$(printf '\\%03o' "$rc")" | dd of=/dev/port bs=1 seek=244 count=1 2>/dev/null
systemctl poweroff -ff
RUN
} >"$root/stage/liwo-check-run"
chmod +x "$root/stage/liwo-check-run"
cat >"$root/stage/units/liwo-check.service" <<EOF
[Unit]
Description=liwo check under systemd
After=sysinit.target
[Service]
Type=oneshot
Environment=LIWO_IN_SYSTEMD_VM=1 HOME=/tmp TMPDIR=/tmp
ExecStart=/etc/liwo-check-run
StandardOutput=journal+console
TimeoutStartSec=infinity
EOF
cat >"$root/stage/units/liwo-check.target" <<EOF
[Unit]
Description=liwo check target
Requires=liwo-check.service
After=liwo-check.service
EOF
cat >"$root/init" <<'INIT'
#!/bin/sh
# Stage 1: the host's root over 9p (read-only) under a tmpfs overlay, then the host's systemd as PID 1.
/bin/busybox --install -s /bin
mount -t proc proc /proc; mount -t sysfs sysfs /sys; mount -t devtmpfs devtmpfs /dev
fail() { echo "LIWO-SYSTEMD-VM SETUP-FAIL $*" >/dev/ttyS1; printf '\177' | dd of=/dev/port bs=1 seek=244 count=1 2>/dev/null; poweroff -f; }
for m in virtio_ring virtio virtio_pci_legacy_dev virtio_pci_modern_dev virtio_pci 9pnet 9pnet_virtio netfs fscache 9p overlay can-dev vcan can can-raw; do
  insmod /lib/mods/$m.ko || fail "insmod $m"
done
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144 hostroot /lower || fail "9p mount"
mount -t tmpfs -o size=512m tmpfs /upper
mkdir -p /upper/u /upper/w
mount -t overlay overlay -o lowerdir=/lower,upperdir=/upper/u,workdir=/upper/w /newroot || fail "overlay"
# Host scratch and state folders stay out of the guest: tmpfiles and services would crawl them over 9p.
for d in $(cat /stage/tmpfs-dirs); do mount -t tmpfs tmpfs /newroot/$d || fail "tmpfs $d"; done
# What the check needs (staged by the host script): read-only, outside every folder a tmpfs or a sandbox hides.
stage=/newroot$(cat /stage/guest-stage)
mkdir -p "$stage" || fail "mkdir $stage"
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144 liwostage "$stage" || fail "9p mount of the stage"
mkdir -p /newroot/etc/systemd/system
cp -r /stage/units/. /newroot/etc/systemd/system/
cp -r /stage/dropins/. /newroot/etc/systemd/system/ 2>/dev/null
cp /stage/liwo-check-run /newroot/etc/liwo-check-run
: >/newroot/etc/machine-id
umount /proc /sys
mount --move /dev /newroot/dev
exec switch_root /newroot /lib/systemd/systemd systemd.unit=liwo-check.target
INIT
chmod +x "$root/init"
(cd "$root" && find . | "$busybox" cpio -o -H newc 2>/dev/null) >"$work/initramfs.cpio"

# ----------------------------------------------------------------------------------------------- boot
: >"$work/console.log"
: >"$work/results.log"
start_ns=$(date +%s%N)
set +e
timeout --kill-after=5 "$vm_timeout" qemu-system-x86_64 \
  -accel tcg,thread=multi -cpu max -m "${LIWO_VM_MEM:-1024M}" -smp 1 \
  -nodefaults -no-reboot -display none -monitor none -nic none \
  -serial "file:$work/console.log" -serial "file:$work/results.log" \
  -device isa-debug-exit,iobase=0xf4,iosize=0x04 \
  -virtfs local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap \
  -virtfs "local,path=${stage//,/,,},mount_tag=liwostage,security_model=none,readonly=on" \
  -kernel "$kernel" -initrd "$work/initramfs.cpio" \
  -append "console=ttyS0 quiet loglevel=3 panic=-1 rdinit=/init systemd.show_status=0 systemd.mask=systemd-tmpfiles-clean.timer systemd.mask=systemd-journal-flush.service"
qrc=$?
set -e
elapsed_ms=$((($(date +%s%N) - start_ns) / 1000000))
if [ -n "${LIWO_VM_CONSOLE:-}" ]; then sed 's/\r$//' "$work/console.log"; fi
echo "---- systemd-vm: check output (qemu exit $qrc, $((elapsed_ms / 1000)).$(printf '%03d' $((elapsed_ms % 1000))) s) ----"
sed 's/\r$//' "$work/results.log"
rc_line=$(tr -d '\r' <"$work/results.log" | grep -o 'LIWO-SYSTEMD-VM rc=[0-9]*' | tail -n1 || true)
case "$qrc" in
  124|137) log "QEMU timed out after ${vm_timeout} s"; sed 's/\r$//' "$work/console.log" | tail -40; exit 124 ;;
esac
if [ -z "$rc_line" ]; then
  log "no verdict from the guest (qemu exit $qrc); console tail:"
  sed 's/\r$//' "$work/console.log" | tail -40
  exit 2
fi
rc=${rc_line##*=}
if ((rc == 0)) && ((qrc == 1)); then log "check passed"; exit 0; fi
log "check FAILED (rc $rc, qemu exit $qrc)"
((rc != 0)) || rc=2
exit "$rc"
