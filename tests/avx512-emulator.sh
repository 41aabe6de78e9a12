#!/usr/bin/env bash
# Runs a test binary on an emulated AVX-512 CPU, so that the kernel's AVX-512 paths are tested on a
# CPU without them: Bochs (Debian's build, Intel Skylake-X model: AVX-512 F, CD, BW, DQ, VL) boots
# Debian's cloud kernel with an initramfs holding busybox, the binary and its shared libraries, and
# the binary runs there as init's child; its output comes back over the emulated serial port.
#
#   tests/avx512-emulator.sh WORK_DIR [NAME=VALUE...] BINARY [ARG...]
#
# WORK_DIR keeps the kernel between runs, and a failed run's files; NAME=VALUE pairs are set in the
# guest's environment. Several runs at once share WORK_DIR (each boots its own Bochs).
# Exits 0 when the guest saw avx512f and BINARY exited 0; otherwise prints the guest's console and
# exits 1 (also when the guest has not powered off after AVX512_EMULATOR_TIMEOUT seconds, 1200 by
# default). The Debian packages come from tests/apt-install.sh. Takes one core for minutes.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
work="${1:?usage: avx512-emulator.sh WORK_DIR [NAME=VALUE...] BINARY [ARG...]}"
shift
guest_env=()
while [ $# -gt 0 ] && [[ "$1" == *=* ]]; do
    guest_env+=("$1")
    shift
done
binary="${1:?no test binary given}"
shift
[ -x "$binary" ] || { echo "avx512-emulator.sh: $binary is not an executable" >&2; exit 2; }

# (what apt says goes to standard error: standard output is the guest's console)
"$here/apt-install.sh" bochs bochs-term bochsbios vgabios busybox-static isolinux syslinux-common \
    xorriso cpio >&2
mkdir -p "$work"
work="$(cd "$work" && pwd)"

# Debian's cloud kernel (serial console and initramfs built in), fetched once (runs at once wait)
kernel="$work/vmlinuz"
exec 8>"$work/kernel.lock"
flock -w 900 8
if [ ! -s "$kernel" ]; then
    package="$(apt-cache depends linux-image-cloud-amd64 2>/dev/null \
        | awk '/Depends: linux-image-/ {print $2; exit}')"
    if [ -z "$package" ]; then
        echo "avx512-emulator.sh: apt knows no linux-image-cloud-amd64 (run apt-get update)" >&2
        exit 1
    fi
    rm -rf "$work/kernel-deb" && mkdir "$work/kernel-deb"
    (cd "$work/kernel-deb" && apt-get download -q "$package" >&2)
    dpkg-deb -x "$work/kernel-deb"/*.deb "$work/kernel-deb/x"
    cp "$work/kernel-deb"/x/boot/vmlinuz-* "$kernel.part" && mv "$kernel.part" "$kernel"
    rm -rf "$work/kernel-deb"
fi
flock -u 8
# this run's files, kept when it fails
run="$(mktemp -d "$work/run.XXXXXX")"

# the initramfs: busybox, the binary and the libraries it links, an init that runs it
root="$run/root"
mkdir -p "$root"/{bin,proc,sys,dev,tmp}
cp /bin/busybox "$root/bin/"
cp "$binary" "$root/bin/under-test"
for library in $(ldd "$binary" | grep -o '/[^ ]*'); do
    mkdir -p "$root$(dirname "$library")"
    cp -L "$library" "$root$library"
done
{
    echo '#!/bin/busybox sh'
    echo '/bin/busybox --install -s /bin'
    echo 'mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev'
    echo 'if grep -qw avx512f /proc/cpuinfo; then echo "guest avx512f: yes"; else echo "guest avx512f: no"; fi'
    for pair in "${guest_env[@]}"; do printf 'export %q\n' "$pair"; done
    printf 'cd /tmp && /bin/under-test'
    printf ' %q' "$@"
    echo ' 2>&1'
    echo 'echo "guest exit status: $?"'
    echo 'sync; sleep 2; poweroff -f'
} > "$root/init"
chmod +x "$root/init"
iso="$run/iso"
mkdir -p "$iso/isolinux"
(cd "$root" && find . | cpio -o -H newc 2>/dev/null | gzip -1 > "$iso/initrd.gz")
cp "$kernel" "$iso/vmlinuz"
cp /usr/lib/ISOLINUX/isolinux.bin /usr/lib/syslinux/modules/bios/ldlinux.c32 "$iso/isolinux/"
# clearcpuid: Bochs 2.7 reports the standard XSAVE size for the compacted format, so the kernel
# would turn XSAVE (and with it AVX) off; in the standard format the sizes agree
cat > "$iso/isolinux/isolinux.cfg" <<'CFG'
default linux
prompt 0
timeout 0
label linux
  kernel /vmlinuz
  append initrd=/initrd.gz console=ttyS0,115200 loglevel=4 mitigations=off clearcpuid=xsaves,xsavec
CFG
xorriso -as mkisofs -quiet -o "$run/boot.iso" -b isolinux/isolinux.bin -c isolinux/boot.cat \
    -no-emul-boot -boot-load-size 4 -boot-info-table "$iso" 2>/dev/null

# Bochs: one CPU, the VGA screen to a VNC server nobody joins, COM1 to a file (the Skylake-X
# model: with Bochs 2.7's Tiger Lake model this kernel hangs early in its boot)
cat > "$run/bochsrc" <<CFG
cpu: model=corei7_skylake_x, count=1, ips=200000000, reset_on_triple_fault=1
memory: guest=1024, host=1024
romimage: file=/usr/share/bochs/BIOS-bochs-latest
vgaromimage: file=/usr/share/vgabios/vgabios.bin
display_library: rfb, options="timeout=0"
ata0: enabled=1, ioaddr1=0x1f0, ioaddr2=0x3f0, irq=14
ata0-master: type=cdrom, path=$run/boot.iso, status=inserted
boot: cdrom
com1: enabled=1, mode=file, dev=$run/console.log
speaker: enabled=0
log: $run/bochs.log
panic: action=fatal
error: action=ignore
info: action=ignore
debug: action=ignore
clock: sync=none, time0=local
CFG
# (Debian's Bochs starts in its debugger: "c" continues)
echo c | timeout "${AVX512_EMULATOR_TIMEOUT:-1200}" bochs -q -f "$run/bochsrc" > "$run/bochs.out" 2>&1 || true
# (the serial console ends its lines with CR LF; the kernel's own lines start with a timestamp)
console="$({ tr -d '\r' < "$run/console.log"; } 2>/dev/null | grep -av '^\[ *[0-9]*\.[0-9]*\]' || true)"
if grep -q '^guest avx512f: yes' <<<"$console" && grep -q '^guest exit status: 0$' <<<"$console"; then
    printf '%s\n' "$console"
    rm -rf "$run"
    exit 0
fi
echo "avx512-emulator.sh: the run on the emulated AVX-512 CPU failed (its files: $run); its console:" >&2
cat "$run/console.log" >&2 2>/dev/null || echo "(no console output; Bochs said:)" >&2
grep -v '^ALSA lib' "$run/bochs.out" | tail -20 >&2
exit 1
