"""scripts/vm_run.sh's process control, with a stand-in for virtme-ng (VM_VNG: a "qemu" child
process and the guest side, scripts/vm_guest.sh, run here with stand-in insmod/ip): a SIGTERM or
SIGINT to vm_run.sh (what `make hil` gets) asks the command in the guest to stop (it gets SIGINT
and keeps its partial run), then ends the whole VM: nothing outlives the script (issue 14: qemu
and vng orphaned, finishing the drive on their own)."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from plant_sim.paths import ROOT

pytestmark = pytest.mark.skipif(not (shutil.which("qemu-system-x86_64") and shutil.which("busybox")),
                                reason="vm_run.sh checks for qemu-system-x86_64 and busybox")

VNG = """#!/bin/bash
# stand-in for vng: the VM is a "qemu" process; the guest's --exec command runs here
while [ $# -gt 0 ]; do case $1 in --exec) cmd=$2; shift 2 ;; *) shift ;; esac; done
sleep 1000 &
echo $! > "{d}/qemu.pid"
bash -c "$cmd"
kill $!      # the guest powered off: qemu ends
"""

COMMAND = """
import pathlib, signal, sys, time
d = pathlib.Path(sys.argv[1])
def stop(signum, frame):
    (d / "command.signal").write_text(signal.Signals(signum).name)
    sys.exit(128 + signum)
signal.signal(signal.SIGINT, stop)
(d / "command.started").write_text("")
time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


@pytest.fixture
def stub(tmp_path: Path) -> Path:
    (tmp_path / "bin").mkdir()
    for tool in ("insmod", "ip"):
        (tmp_path / "bin" / tool).write_text("#!/bin/sh\nexit 0\n")
        (tmp_path / "bin" / tool).chmod(0o755)
    (tmp_path / "vng").write_text(VNG.format(d=tmp_path))
    (tmp_path / "vng").chmod(0o755)
    kernel = tmp_path / "kernel" / "boot" / "vmlinuz-0.0-stub"
    kernel.parent.mkdir(parents=True)
    kernel.write_text("")
    mods = tmp_path / "kernel" / "lib" / "modules" / "0.0-stub" / "kernel"
    for m in ("net/can/can", "net/can/can-raw", "drivers/net/can/dev/can-dev", "drivers/net/can/vcan"):
        (mods / f"{m}.ko").parent.mkdir(parents=True, exist_ok=True)
        (mods / f"{m}.ko").write_text("")
    return tmp_path


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_guest_command_first_and_leaves_no_process(stub: Path, sig) -> None:
    # the guest takes the host's PATH (vm_run.sh's env file): stand-in insmod and ip first
    env = dict(os.environ, PATH=f"{stub / 'bin'}:{os.environ['PATH']}", HIL_FORCE_VM="1", VM_VNG=str(stub / "vng"),
               VM_KERNEL=str(stub / "kernel" / "boot" / "vmlinuz-0.0-stub"), VM_STOP_GRACE="20")
    p = subprocess.Popen(["bash", str(ROOT / "scripts" / "vm_run.sh"), sys.executable, "-c", COMMAND,
                          str(stub)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, start_new_session=True)
    t_end = time.time() + 30
    while time.time() < t_end and not (stub / "command.started").exists():
        time.sleep(0.1)
    assert (stub / "command.started").exists(), p.stdout.read().decode() if p.poll() is not None else ""
    qemu = int((stub / "qemu.pid").read_text())
    t0 = time.perf_counter()
    os.kill(p.pid, sig)                       # the script only, as make forwards SIGTERM
    out = p.communicate(timeout=60)[0].decode()
    assert p.returncode == 128 + sig, out
    assert (stub / "command.signal").read_text() == "SIGINT", out   # asked to stop, kept its run
    assert not _alive(qemu), out
    assert time.perf_counter() - t0 < 20
    assert f"microVM stopped ({sig.name[3:]})" in out
