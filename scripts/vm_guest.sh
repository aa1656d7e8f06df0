#!/usr/bin/env bash
# Runs INSIDE the HIL microVM (started by scripts/vm_run.sh): loads the CAN modules from the
# fetched kernel tree, brings up vcan0, runs the command, and records its exit status in
# $VM_RUNDIR/rc (the console-fallback mode of virtme-ng does not propagate exit codes).
# Usage: vm_guest.sh RUNDIR KVER_MODDIR CMD...
set -u
rundir=$1; moddir=$2; shift 2
echo 1 > "$rundir/rc.boot"
[ -f "$rundir/env" ] && . "$rundir/env"
t_guest=$(cut -d' ' -f1 /proc/uptime)
load() {
  local m=$1 f
  for f in "$moddir/kernel/$m.ko" "$moddir/kernel/$m.ko.xz" "$moddir/kernel/$m.ko.zst"; do
    if [ -f "$f" ]; then
      insmod "$f" 2>/dev/null || grep -q "^$(basename "$m" | tr - _) " /proc/modules \
        || { echo "vm_guest: insmod $f failed" >&2; return 1; }
      return 0
    fi
  done
  echo "vm_guest: module $m not found under $moddir" >&2; return 1
}
ok=1
for m in net/can/can net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan; do
  load "$m" || ok=0
done
if [ "$ok" = 1 ]; then
  ip link add dev "${HIL_IFACE:-vcan0}" type vcan 2>/dev/null || true
  ip link set up "${HIL_IFACE:-vcan0}" || ok=0
fi
if [ "$ok" != 1 ]; then
  echo "vm_guest: could not bring up ${HIL_IFACE:-vcan0} in the guest" >&2
  echo 97 > "$rundir/rc"
  exit 97
fi
echo "vm_guest: ${HIL_IFACE:-vcan0} up inside the microVM (kernel $(uname -r), guest uptime ${t_guest}s)"
cd "${VM_CWD:-/}" || true
# The command in its own process group; when the host asks ($rundir/stop, scripts/vm_run.sh), it
# gets SIGINT (the rig ends its drive and keeps it, marked incomplete; pytest ends its session),
# then SIGTERM after 30 s, and its whole group SIGKILL after 60 s.
set -m
"$@" &
cmd=$!
set +m
# The half-second wait below is bash's own read timeout on a FIFO nobody writes: a `sleep` process
# twice a second (fork + exec under TCG) took measurable CPU from the drive in the microVM.
if fifo=$(mktemp -u /tmp/vm_guest.XXXXXX) && mkfifo "$fifo" 2>/dev/null; then
  exec 9<>"$fifo"; rm -f "$fifo"
  pause() { read -r -t 0.5 -u 9 _ || true; }
else
  pause() { sleep 0.5; }
fi
asked=0
while kill -0 "$cmd" 2>/dev/null; do
  if [ -f "$rundir/stop" ]; then
    case $asked in
      0) echo "vm_guest: stop asked by the host: SIGINT to the command" >&2; kill -INT "$cmd" ;;
      60) kill -TERM "$cmd" ;;
      120) kill -KILL -- "-$cmd" ;;
    esac
    asked=$((asked + 1))
  fi
  pause
done
wait "$cmd"
rc=$?
echo "$rc" > "$rundir/rc"
exit "$rc"
