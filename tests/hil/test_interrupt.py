"""Runs that are never silently lost (issue 14): a drive stopped by SIGINT or SIGTERM, a rig
killed outright (the plant node dies with it), an ECU that dies mid-drive. In each case no process
of the rig outlives it (candump, the virtual ECU, the trace writer), the partial trace is in the
run directory (all of it after a signal: the trace's counts equal what the node sent), run.json
says the run is incomplete, the analysis refuses it and build/hil/latest and last-drive never
point at it. Also: candump records error frames, and the node counts the frames its socket
dropped (SO_RXQ_OVFL)."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

import scenarios
from conftest import IFACE, PARAMS, ROOT, needs_vcan, vecu_path

pytestmark = needs_vcan

HIL = ROOT / "build" / "hil"
DRIVE_S = 6.0
STARTED_AT = "node: t=  1.0 s"     # the node's first progress line: the drive is under way


def _start(name: str) -> tuple[subprocess.Popen, Path]:
    out = HIL / name
    err = HIL / f"{name}.stderr"
    err.parent.mkdir(parents=True, exist_ok=True)
    fh = open(err, "wb")
    p = subprocess.Popen([sys.executable, "-m", "plant_sim.hil.rig", "--params", PARAMS, "--road",
                          scenarios.ROAD, "--duration", str(DRIVE_S), "--vecu", vecu_path(),
                          "--name", name, "--no-analysis", "--channel", IFACE],
                         stdout=fh, stderr=fh, cwd=ROOT, start_new_session=True)
    fh.close()
    t_end = time.time() + 120
    while time.time() < t_end and p.poll() is None:
        if STARTED_AT in err.read_text(errors="replace"):
            return p, out
        time.sleep(0.2)
    p.kill()
    pytest.fail(f"the drive did not get under way: {err.read_text(errors='replace')[-2000:]}")


def _run_json(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())


def _no_orphans(out: Path) -> dict:
    from plant_sim.hil import rig
    t_end = time.time() + 15
    while time.time() < t_end and rig.RunStatus.survivors(out):
        time.sleep(0.2)
    assert not rig.RunStatus.survivors(out)
    state = _run_json(out)
    assert {c["cmd"] for c in state["children"]} >= {"candump", "vecu"}
    return state


def _not_linked(out: Path) -> None:
    for link in ("latest", "last-drive"):
        lk = HIL / link
        assert not (lk.is_symlink() and lk.resolve() == out.resolve()), link


def _trace(out: Path):
    from plant_sim.bus import trace
    return trace.read(out / "trace.log")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_keeps_the_whole_partial_run_and_leaves_no_process(sig):
    from plant_sim.bus.trace import ID_CHS, ID_TICK
    from plant_sim.hil import rig
    p, out = _start(f"test-{sig.name.lower()}")
    t0 = time.perf_counter()
    p.send_signal(sig)
    rc = p.wait(60)
    stop_s = time.perf_counter() - t0
    assert rc == 128 + sig, rc
    state = _run_json(out)
    assert state["state"] == "incomplete" and state["reason"] == sig.name
    _no_orphans(out)
    node = json.loads((out / "node.json").read_text())
    c = node["counters"]
    assert c["stopped"] == sig.name and 0 < c["samples"] < DRIVE_S * 1000
    tr = _trace(out)
    cnt = tr.count()
    # nothing of what was sent is missing from the trace, no DROPCOUNT
    assert cnt[ID_TICK] == c["sent_tick"] and cnt[ID_CHS] == c["sent_chs"] and not tr.drop_lines
    with pytest.raises(rig.RigError, match="incomplete"):
        rig.analyse_dir(out, plots=False, offline=False)
    _not_linked(out)
    print(f"{sig.name}: stopped in {stop_s:.1f} s after {c['samples']} steps; trace {len(tr.frames)} "
          f"frames, {cnt[ID_TICK]} ticks = sent")


def test_a_killed_rig_leaves_no_process_and_its_trace():
    """SIGKILL of the rig: the plant node dies with it; the kernel SIGTERMs candump and the ECU
    (PR_SET_PDEATHSIG), what candump had read reaches the file through the trace writer."""
    from plant_sim.bus.trace import ID_TICK
    from plant_sim.hil import rig
    p, out = _start("test-sigkill")
    p.kill()
    p.wait(30)
    state = _run_json(out)
    _no_orphans(out)
    assert state["state"] == "running"          # never marked complete
    tr = _trace(out)
    # what candump had read when it was stopped (its niced backlog in the kernel is lost with it)
    assert tr.count()[ID_TICK] > 0 and not tr.other_lines
    with pytest.raises(rig.RigError, match="incomplete"):
        rig.analyse_dir(out, plots=False, offline=False)
    _not_linked(out)
    print(f"SIGKILL: trace kept {len(tr.frames)} frames, {tr.count()[ID_TICK]} ticks")


def test_an_ecu_that_dies_ends_the_drive_incomplete():
    from plant_sim.bus.trace import ID_TICK
    p, out = _start("test-ecu-dies")
    state = _run_json(out)
    ecu = [c["pid"] for c in state["children"] if c["cmd"] == "vecu"]
    os.kill(ecu[0], signal.SIGKILL)
    rc = p.wait(60)
    assert rc == 1
    state = _run_json(out)
    assert state["state"] == "incomplete" and "virtual ECU exited" in state["reason"]
    _no_orphans(out)
    c = json.loads((out / "node.json").read_text())["counters"]
    assert _trace(out).count()[ID_TICK] == c["sent_tick"]
    _not_linked(out)


def test_candump_records_error_frames(tmp_path):
    """Error frames from user space (CAN_ERR_FLAG), as the issue sent them, are in the trace."""
    from plant_sim.bus import trace
    from plant_sim.hil import rig
    log = tmp_path / "trace.log"
    with open(log, "wb") as fh:
        cd = subprocess.Popen([*rig.CANDUMP, IFACE + rig.CANDUMP_FILTER], stdout=fh, stderr=subprocess.DEVNULL)
        time.sleep(1.0)
        for frame in ("123#00", "20000004#0010000000000000", "123#01"):
            subprocess.run(["cansend", IFACE, frame], check=True)
        time.sleep(1.0)
        cd.send_signal(signal.SIGINT)
        cd.wait(10)
    tr = trace.read(log)
    assert [f.id for f in tr.frames] == [0x123, 0x123]
    assert [(e.id, e.data[1]) for e in tr.errors] == [(0x004, 0x10)]


def test_the_node_counts_the_frames_its_socket_dropped():
    from plant_sim.hil import node as nodemod
    from plant_sim.physics import roads
    node = nodemod.PlantNode(PARAMS, roads.from_spec("zero:1"), channel=IFACE, log=lambda s: None)
    assert node.fast_io
    node._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)   # a few frames
    tx = can.Bus(interface="socketcan", channel=IFACE)
    sent = 500
    try:
        for i in range(sent):
            tx.send(can.Message(arbitration_id=nodemod.ID_STATUS, data=bytes(8), is_extended_id=False))
        got = 0
        while node._recv_now() is not None:
            got += 1
        # one more frame after the overflow carries the final drop count
        tx.send(can.Message(arbitration_id=nodemod.ID_STATUS, data=bytes(8), is_extended_id=False))
        time.sleep(0.1)
        while node._recv_now() is not None:
            got += 1
    finally:
        tx.shutdown()
        node.bus.shutdown()
    lost = node.c["rx_lost"]
    assert 0 < got < sent and got + lost == sent + 1, (got, lost)
