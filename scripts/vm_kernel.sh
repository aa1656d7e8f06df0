#!/usr/bin/env bash
# Fetch Debian's stock kernel (vcan, can-raw as modules) into the build tree for the HIL microVM.
# Never touches /boot: the package is downloaded with `apt-get download` and unpacked with
# `dpkg-deb -x` into build/vm/root. Prints the path of the vmlinuz on stdout (last line).
# Idempotent: a second run only prints the path.
set -euo pipefail
cd "$(dirname "$0")/.."
VMDIR=${VMDIR:-$PWD/build/vm}
mkdir -p "$VMDIR"
stamp="$VMDIR/kernel.path"
if [ -f "$stamp" ] && [ -f "$(cat "$stamp")" ]; then
  cat "$stamp"
  exit 0
fi

pkg_name() {
  apt-cache depends linux-image-amd64 2>/dev/null \
    | sed -n 's/^ *Depends: \(linux-image-[0-9][^ ]*-amd64\)$/\1/p' | head -n1
}
pkg=$(pkg_name || true)
if [ -z "$pkg" ]; then
  echo "vm_kernel: apt has no linux-image-amd64 metadata; running apt-get update" >&2
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq >&2
  pkg=$(pkg_name)
fi
[ -n "$pkg" ] || { echo "vm_kernel: cannot resolve linux-image-amd64 to a kernel package" >&2; exit 1; }
echo "vm_kernel: fetching $pkg into $VMDIR (not installed; /boot untouched)" >&2
rm -f "$VMDIR"/linux-image-*.deb
# apt-get download writes into the current directory; _apt may lack access to it (harmless warning).
if ! (cd "$VMDIR" && apt-get download "$pkg" >&2 2>"$VMDIR/apt.err"); then
  cat "$VMDIR/apt.err" >&2
  echo "vm_kernel: download failed; refreshing apt metadata and retrying" >&2
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq >&2
  pkg=$(pkg_name)
  (cd "$VMDIR" && apt-get download "$pkg" >&2)
fi
rm -rf "$VMDIR/root"
dpkg-deb -x "$VMDIR"/linux-image-*.deb "$VMDIR/root"
rm -f "$VMDIR"/linux-image-*.deb
vmlinuz=$(ls "$VMDIR"/root/boot/vmlinuz-* | head -n1)
kver=${vmlinuz##*/vmlinuz-}
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
  ls "$VMDIR/root/lib/modules/$kver/kernel/$m"* >/dev/null 2>&1 \
    || { echo "vm_kernel: $pkg lacks module $m" >&2; exit 1; }
done
realpath "$vmlinuz" > "$stamp"
cat "$stamp"
