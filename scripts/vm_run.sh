#!/usr/bin/env bash
# Run a command where a SocketCAN vcan interface (vcan0, or $HIL_IFACE) is up.
#
#   scripts/vm_run.sh CMD [ARGS...]
#
# Native path: the host kernel has vcan (vcan0 already exists, or `ip link add ... type vcan`
#   works, possibly after `modprobe vcan`): vcan0 is brought up and CMD runs right here.
# MicroVM path: the host kernel has no CAN support (CONFIG_CAN off, as on these build machines
#   and in CI): Debian's stock kernel is fetched into build/vm (scripts/vm_kernel.sh, never into
#   /boot), booted with virtme-ng on qemu-system-x86 (TCG, --disable-kvm), can/can-raw/can-dev/vcan
#   are insmod-ed in the guest, vcan0 is brought up and CMD runs inside. The guest sees the host's
#   files; only build/ is writable. Exit status of CMD is propagated.
#
# Interrupted (SIGINT, SIGTERM, SIGHUP) or past VM_TIMEOUT, the command inside is asked to stop
#   (scripts/vm_guest.sh sends it SIGINT: the rig ends its drive, keeps the partial trace in the
#   run directory and marks it incomplete), up to VM_STOP_GRACE s; then the whole VM (vng, qemu
#   and this script's pipeline, one process group) is killed. Nothing of the VM outlives this
#   script; the exit status is then 128 + the signal (124 for the timeout).
#
# Environment: HIL_IFACE (vcan0), HIL_FORCE_VM=1 (use the VM even if the host has vcan),
#   HIL_NO_VM=1 (fail instead of booting a VM), VM_CPUS (1), VM_MEM (1024M), VM_TIMEOUT (s, 3600),
#   VM_STOP_GRACE (s, 60), VM_PASS_ENV (extra variable names to pass into the guest; HIL_*,
#   PYTEST_*, PATH always pass).
set -uo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
IFACE=${HIL_IFACE:-vcan0}
[ $# -gt 0 ] || { echo "usage: $0 CMD [ARGS...]" >&2; exit 2; }
say() { echo "vm_run: $*" >&2; }

SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo -n"

# -> 0 and sets REASON when the host can give us a vcan interface
native_vcan() {
  if [ -n "${HIL_FORCE_VM:-}" ]; then REASON="HIL_FORCE_VM is set"; return 1; fi
  if [ "$(cat /sys/class/net/"$IFACE"/type 2>/dev/null)" = 280 ]; then
    REASON="$IFACE already exists on the host"; return 0
  fi
  local err
  if err=$($SUDO ip link add dev hilprobe0 type vcan 2>&1); then
    $SUDO ip link del dev hilprobe0 2>/dev/null
    REASON="host kernel $(uname -r) can create vcan interfaces"; return 0
  fi
  if $SUDO modprobe vcan 2>/dev/null && $SUDO ip link add dev hilprobe0 type vcan 2>/dev/null; then
    $SUDO ip link del dev hilprobe0 2>/dev/null
    REASON="host kernel $(uname -r) has vcan (module loaded)"; return 0
  fi
  if [ -d /sys/module/vcan ] || grep -qw vcan /proc/modules 2>/dev/null; then
    REASON="host kernel $(uname -r) has vcan but $IFACE cannot be created here ('${err:-failed}'; as root: ip link add dev $IFACE type vcan && ip link set up $IFACE)"
  else
    REASON="host kernel $(uname -r) has no vcan ('ip link add type vcan': ${err:-failed}; modprobe vcan failed; /proc/modules has no vcan)"
  fi
  return 1
}

if native_vcan; then
  say "NATIVE path: $REASON; running on the host"
  if [ "$(cat /sys/class/net/"$IFACE"/type 2>/dev/null)" != 280 ]; then
    $SUDO ip link add dev "$IFACE" type vcan || { say "cannot create $IFACE"; exit 1; }
  fi
  $SUDO ip link set up "$IFACE" || { say "cannot bring $IFACE up"; exit 1; }
  exec "$@"
fi

if [ -n "${HIL_NO_VM:-}" ]; then
  say "no vcan on this host ($REASON) and HIL_NO_VM is set"; exit 1
fi
say "MICROVM path: $REASON; booting Debian's kernel under virtme-ng/qemu (TCG, no KVM) to get a vcan bus"

for tool in qemu-system-x86_64 busybox; do
  command -v "$tool" >/dev/null || { say "missing $tool: run 'make setup' (scripts/setup.sh)"; exit 1; }
done
VNG=${VM_VNG:-$ROOT/.venv/bin/vng}     # VM_VNG, VM_KERNEL: stand-ins (tests/python/test_vm_run.py)
[ -x "$VNG" ] || { say "missing $VNG: run 'make setup'"; exit 1; }

vmlinuz=${VM_KERNEL:-$("$ROOT/scripts/vm_kernel.sh" | tail -n1)} || { say "kernel fetch failed"; exit 1; }
kver=${vmlinuz##*/vmlinuz-}
moddir="$(dirname "$(dirname "$vmlinuz")")/lib/modules/$kver"

mkdir -p "$ROOT/build/vm"
rundir=$(mktemp -d "$ROOT/build/vm/run.XXXXXX")
trap 'rm -rf "$rundir"' EXIT
{
  for v in PATH HOME LANG TERM VM_CWD $(compgen -v | grep -E '^(HIL_|PYTEST_|FUZZ_)' || true) ${VM_PASS_ENV:-}; do
    [ -n "${!v+x}" ] && printf 'export %s=%q\n' "$v" "${!v}"
  done
  printf 'export VM_CWD=%q\n' "$PWD"
  echo 'export PYTHONDONTWRITEBYTECODE=1 HIL_IN_VM=1'
  printf 'export MPLCONFIGDIR=%q\n' "$ROOT/build/vm/mpl"
} > "$rundir/env"
# The command goes into a file (the kernel command line that carries --exec is short); exec, so
# the signal vm_guest.sh sends reaches the command itself.
{
  printf '#!/bin/bash\nexec '
  printf '%q ' "$@"; echo
} > "$rundir/cmd"
cmd="bash $ROOT/scripts/vm_guest.sh $rundir $moddir bash $rundir/cmd"
console="$ROOT/build/vm/console.log"
t0=$(date +%s.%N)
say "booting $(basename "$vmlinuz") (cpus ${VM_CPUS:-1}, mem ${VM_MEM:-1024M}); boot takes ~15-30 s"
# insmod and ip link need root inside the guest (virtme-ng keeps the host user by default)
VNG_USER=(); [ "$(id -u)" -eq 0 ] || VNG_USER=(--user root)
# The VM runs as a background job in its own process group (set -m): a Ctrl-C on the terminal
# reaches this script only, which stops the guest's command first (it keeps its partial run),
# and one kill of the group ends vng, qemu and the filters.
stop_sig=""
trap 'stop_sig=INT' INT; trap 'stop_sig=TERM' TERM; trap 'stop_sig=HUP' HUP
set -m
( PATH="$ROOT/.venv/bin:$PATH" \
  "$VNG" "${VNG_USER[@]}" --run "$vmlinuz" --disable-kvm --cpus "${VM_CPUS:-1}" --memory "${VM_MEM:-1024M}" \
  --rwdir "$ROOT/build" --force-9p --verbose --append "loglevel=1 ${VM_APPEND:-mitigations=off}" --exec "$cmd" </dev/null 2>&1 \
  | sed -u 's/\r$//' | tee "$console" | grep --line-buffered -v -E \
    '^\[ *[0-9]+\.[0-9]+\] |^virtme|KASLR using|^Probing EDD|^$' ; : ) &
vm=$!
set +m
deadline=$(( $(date +%s) + ${VM_TIMEOUT:-3600} ))
timed_out=""
while kill -0 "$vm" 2>/dev/null; do
  if [ -z "$stop_sig" ] && [ "$(date +%s)" -ge "$deadline" ]; then timed_out=1; stop_sig=TIMEOUT; fi
  if [ -n "$stop_sig" ]; then
    say "$stop_sig: asking the command in the microVM to stop (up to ${VM_STOP_GRACE:-60} s)"
    : > "$rundir/stop"
    grace_end=$(( $(date +%s) + ${VM_STOP_GRACE:-60} ))
    while kill -0 "$vm" 2>/dev/null && [ ! -f "$rundir/rc" ] && [ "$(date +%s)" -lt "$grace_end" ]; do
      sleep 0.5
    done
    kill -TERM -- "-$vm" 2>/dev/null
    for _ in 1 2 3 4 5 6 7 8 9 10; do kill -0 -- "-$vm" 2>/dev/null || break; sleep 0.5; done
    kill -KILL -- "-$vm" 2>/dev/null
    break
  fi
  sleep 0.5
done
wait "$vm" 2>/dev/null
grep -E '^\[ *[0-9]+\.[0-9]+\] .*(Kernel panic|Oops|BUG:|Out of memory)' "$console" >&2 || true
t1=$(date +%s.%N)
if [ -n "$stop_sig" ]; then
  say "microVM stopped ($stop_sig) after $(awk "BEGIN{printf \"%.1f\", $t1 - $t0}") s; the command's exit: $(cat "$rundir/rc" 2>/dev/null || echo none)"
  case $stop_sig in INT) exit 130 ;; TERM) exit 143 ;; HUP) exit 129 ;; *) exit 124 ;; esac
fi
if [ -f "$rundir/rc" ]; then
  rc=$(cat "$rundir/rc")
  say "microVM finished: exit $rc, wall $(awk "BEGIN{printf \"%.1f\", $t1 - $t0}") s"
  exit "$rc"
fi
if [ -f "$rundir/rc.boot" ]; then
  say "command did not finish inside the microVM (killed or VM_TIMEOUT=${VM_TIMEOUT:-3600}s reached)"
else
  say "microVM did not boot far enough to run the command (see output above)"
fi
exit 125
