"""The rig's process control without a CAN bus (tests/hil/test_interrupt.py runs the same cases
on vcan with the real candump, ECU and node): SIGINT, SIGTERM, a killed rig, a participant that
dies. The rig runs in a subprocess of this test with stand-ins for candump (a process with a
socket writing candump -L lines, stopped on SIGINT/SIGTERM), the virtual ECU and the plant node
(a loop of steps calling the rig's on_step, stoppable like PlantNode). Checked: the exit status,
run.json (incomplete, why), no child left alive, the trace in the run directory (through the
microVM's trace writer, dd, too), latest / last-drive untouched, the analysis refusing it."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from plant_sim.hil import rig
from plant_sim.paths import ROOT

DRIVER = textwrap.dedent('''
    import os, sys, time
    from pathlib import Path
    from plant_sim.hil import rig

    OUT_ROOT, NAME = Path(sys.argv[4]), sys.argv[1]
    DONE = OUT_ROOT / f"{NAME}.node-done"      # the node has stopped: the bus goes quiet
    # candump: a socket (the rig waits for it), a RIG_Tick line every 2 ms while the node runs,
    # idle after (the rig lets candump drain until it idles), stops on SIGINT/SIGTERM
    FAKE_CANDUMP = [sys.executable, "-c", f"""
    import os, signal, socket, sys, time
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    run = [True]
    signal.signal(signal.SIGINT, lambda *a: run.__setitem__(0, False))
    signal.signal(signal.SIGTERM, lambda *a: run.__setitem__(0, False))
    k = 0
    while run[0]:
        if not os.path.exists({str(DONE)!r}):
            sys.stdout.write(f"({{time.time():.6f}}) vcan0 7F0#{{k & 0xFF:02X}}{{(k >> 8) & 0xFF:02X}}\\\\n")
            sys.stdout.flush()
            k += 1
            time.sleep(0.002)
        else:
            time.sleep(1.0)
    print(f"wrote {{k}}", file=sys.stderr)
    """]

    class FakeNode:
        """PlantNode's interface to the rig: run(duration, on_step) and stop(reason)."""
        def __init__(self, *a, **k):
            self.reason = None
        def stop(self, reason):
            self.reason = reason
        def run(self, duration, on_step=None):
            import numpy as np
            n = int(round(duration * 1000))
            k = 0
            while k < n and self.reason is None:
                on_step(k, k * 1e-3)
                if k == 1000:
                    print("node: t=  1.0 s", file=sys.stderr, flush=True)
                time.sleep(0.002)
                k += 1
            DONE.touch()
            c = dict(samples=k, sent_tick=k)
            if self.reason:
                c["stopped"] = self.reason
            return dict(rec=dict(r=np.zeros(k)), counters=c, events=[], faults=[])

    rig.CANDUMP = tuple(FAKE_CANDUMP)
    rig.ensure_iface = lambda iface: None
    rig.PlantNode = FakeNode
    rig.Proc.wait_log = lambda self, text, timeout=20.0, count=1: True
    run = rig.run
    rig.run = lambda **kw: run(out_root=OUT_ROOT, **kw)
    sys.exit(rig.main(["--road", "zero:20", "--duration", sys.argv[3], "--vecu", sys.argv[2],
                       "--name", NAME, "--no-analysis"]))
''')


@pytest.fixture
def fake_vecu(tmp_path: Path) -> Path:
    v = tmp_path / "vecu"
    v.write_text("#!/bin/sh\necho 'vecu: running' >&2\ntrap 'exit 0' INT TERM\n"
                 "while :; do sleep 0.05; done\n")
    v.chmod(0o755)
    return v


def _start(tmp_path: Path, fake_vecu: Path, name: str, duration: float = 20.0, in_vm: bool = False):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("HIL_IN_VM", None)
    if in_vm:
        env["HIL_IN_VM"] = "1"
    err = tmp_path / f"{name}.err"
    with open(err, "wb") as fh:
        p = subprocess.Popen([sys.executable, "-c", DRIVER, name, str(fake_vecu), str(duration),
                              str(tmp_path)], stdout=fh, stderr=fh, env=env, start_new_session=True)
    t_end = time.time() + 60
    while time.time() < t_end and p.poll() is None:
        if "node: t=  1.0 s" in err.read_text(errors="replace"):
            return p, tmp_path / name, err
        time.sleep(0.05)
    p.kill()
    pytest.fail(err.read_text(errors="replace")[-3000:])


def _no_orphans(out: Path) -> dict:
    t_end = time.time() + 15
    while time.time() < t_end and rig.RunStatus.survivors(out):
        time.sleep(0.05)
    assert not rig.RunStatus.survivors(out)
    return json.loads((out / "run.json").read_text())


def _all_of_candump_in_the_trace(out: Path) -> None:
    """Every line the (stand-in) candump wrote, > 0, is in the run's trace.log."""
    from plant_sim.bus import trace
    wrote = int((out / "candump.err").read_text().split("wrote ")[-1])
    assert wrote > 0 and trace.read(out / "trace.log").count()[trace.ID_TICK] == wrote


def _refused_and_unlinked(out: Path) -> None:
    with pytest.raises(rig.RigError, match="incomplete"):
        rig.analyse_dir(out, plots=False, offline=False)
    for link in ("latest", rig.LAST_DRIVE):
        assert not (out.parent / link).exists(), link


@pytest.mark.parametrize("in_vm", [False, True])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_drive_keeps_it_and_leaves_no_process(tmp_path, fake_vecu, sig, in_vm):
    p, out, err = _start(tmp_path, fake_vecu, f"run-{sig.name}", in_vm=in_vm)
    p.send_signal(sig)
    assert p.wait(30) == 128 + sig, err.read_text()
    state = _no_orphans(out)
    assert state["state"] == "incomplete" and state["reason"] == sig.name
    assert {c["cmd"] for c in state["children"]} >= {Path(sys.executable).name, "vecu"}
    assert ("dd" in {c["cmd"] for c in state["children"]}) == in_vm
    node = json.loads((out / "node.json").read_text())
    assert node["counters"]["stopped"] == sig.name and node["scenario"]["n"] > 1000
    _all_of_candump_in_the_trace(out)
    assert "INCOMPLETE" in err.read_text()
    _refused_and_unlinked(out)


@pytest.mark.parametrize("in_vm", [False, True])
def test_a_killed_rig_takes_its_children_with_it_and_keeps_the_trace(tmp_path, fake_vecu, in_vm):
    p, out, err = _start(tmp_path, fake_vecu, "run-killed", in_vm=in_vm)
    p.kill()
    p.wait(30)
    state = _no_orphans(out)
    assert state["state"] == "running"
    _all_of_candump_in_the_trace(out)      # the trace writer wrote it all on candump's EOF
    _refused_and_unlinked(out)


def test_a_participant_that_dies_ends_the_drive_incomplete(tmp_path, fake_vecu):
    p, out, err = _start(tmp_path, fake_vecu, "run-ecu-dies")
    state = json.loads((out / "run.json").read_text())
    os.kill(next(c["pid"] for c in state["children"] if c["cmd"] == "vecu"), signal.SIGKILL)
    assert p.wait(30) == 1, err.read_text()
    state = _no_orphans(out)
    assert state["state"] == "incomplete" and "virtual ECU exited" in state["reason"]
    _refused_and_unlinked(out)


def test_a_complete_drive_is_marked_complete_and_linked(tmp_path, fake_vecu):
    p, out, err = _start(tmp_path, fake_vecu, "run-done", duration=1.5)
    assert p.wait(60) == 0, err.read_text()
    state = _no_orphans(out)
    assert state["state"] == "complete"
    assert (tmp_path / rig.LAST_DRIVE).resolve() == out.resolve()
    assert not (tmp_path / "latest").exists()        # the analysis points latest at it
