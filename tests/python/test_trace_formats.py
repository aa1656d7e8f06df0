"""Traces in the formats users open (plant_sim.bus.trace): python-can's LogReader for every format,
unparseable lines counted, and the exports of a lockstep run (trace.asc, trace.blf, trace_sim.log
on the simulated clock) giving the DBC's periods and bus load."""
from __future__ import annotations

import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from plant_sim.bus import trace
from plant_sim.bus.codec import Codec
from plant_sim.hil import rig
from plant_sim.paths import DBC_PATH, ROOT
from plant_sim.physics.sensors import StrutMeasurement

STEPS = 1000
DB = cantools.database.load_file(str(DBC_PATH))


def lockstep_trace(path: Path, steps: int = STEPS, wall_per_step: float = 4e-3) -> Path:
    """A lockstep run as candump -L records it: per sample k the plant's two sensor frames (and every
    20th sample PLANT_Auth), RIG_Tick(k), the ECU's ECU_ValveCmd, every 10th step its ECU_Status and
    after each PLANT_Auth its ECU_Auth, on a wall clock 4x slower than the simulated one (as in the
    microVM)."""
    c = Codec()
    lines, t0 = [], 1797502142.0
    for k in range(steps):
        t = t0 + k * wall_per_step
        frames = [(m.arbitration_id, bytes(m.data)) for m in
                  c.encode_sensors(StrutMeasurement(0.1 * (k % 7), 1.0 * (k % 5), 1e-3 * (k % 7), 0.0, 1.0e7 + 1e4 * k, 1.0e7), k)]
        auth = k % 20 == 19
        if auth:
            frames.append(c.encode_frame("PLANT_Auth", {"PAU_Tag": k, "PAU_Freshness": k // 20}))
        frames.append((trace.ID_TICK, bytes(c.encode_tick(k).data)))
        frames.append((trace.ID_CMD, bytes(c.encode_valve_cmd(0.5, 10.0, k, k).data)))
        if k % 10 == 0:
            frames.append((trace.ID_STATUS, bytes(c.encode_status(k, 1).data)))
        if auth:
            frames.append(c.encode_frame("ECU_Auth", {"EAU_Tag": k, "EAU_Freshness": k // 20}))
        for i, (fid, data) in enumerate(frames):
            lines.append(f"({t + i * 3e-4:.6f}) vcan0 {fid:03X}#{data.hex().upper()}")
    path.write_text("\n".join(lines) + "\n")
    return path


def periods_ms(stamps: dict[int, list[float]]) -> dict[int, float]:
    return {fid: float(np.median(np.diff(ts))) * 1e3 for fid, ts in stamps.items()}


def test_sim_time_copy_has_the_dbcs_periods_and_bus_load(tmp_path: Path) -> None:
    tr = trace.read(lockstep_trace(tmp_path / "trace.log"))
    written = trace.export(tr, tmp_path)
    assert set(written) == set(trace.EXPORTS)
    for path in list(written.values()):
        assert stat.S_IMODE(path.stat().st_mode) == 0o644
    # python-can's LogReader on the simulated-time copy: every DBC frame at its GenMsgCycleTime
    stamps: dict[int, list[float]] = {}
    for msg in can.LogReader(tmp_path / "trace_sim.log"):
        stamps.setdefault(msg.arbitration_id, []).append(msg.timestamp)
    assert len(stamps[trace.ID_CMD]) == STEPS
    for fid, ms in periods_ms(stamps).items():
        assert ms == pytest.approx(DB.get_message_by_frame_id(fid).cycle_time, abs=1e-9), hex(fid)
    # the wall-clock original is 4x slower: tools reading it see a quarter of the bus
    sim = trace.bus_load(trace.read(tmp_path / "trace_sim.log"))
    wall = trace.bus_load(tr)
    nominal = 100.0 * trace.nominal_bits_per_s() / trace.BITRATE       # the DBC's prediction
    assert wall["bus_load_pct"] < 0.3 * nominal
    # over the copy's span (first to last frame end: STEPS - 1 periods + one period's frames)
    assert sim["bus_load_pct"] == pytest.approx(nominal, rel=2.0 / STEPS)
    assert sim["bus_load_pct_sim_time"] == pytest.approx(nominal, abs=1e-9)
    # frames of one period never overlap on the simulated bus and stay inside their period
    ts = np.array([f.t for f in trace.read(tmp_path / "trace_sim.log").frames])
    assert np.all(np.diff(ts) > 0) and ts[-1] < STEPS * trace.TICK_PERIOD_S


def test_cantools_decode_reads_the_sim_time_copy(tmp_path: Path) -> None:
    trace.export(trace.read(lockstep_trace(tmp_path / "trace.log", steps=50)), tmp_path)
    with open(tmp_path / "trace_sim.log") as fh:
        out = subprocess.run([sys.executable, "-m", "cantools", "decode", str(DBC_PATH)], stdin=fh,
                             capture_output=True, text=True, check=True).stdout
    cmd_t = [float(m) for m in re.findall(r"^\((\d+\.\d+)\) vcan0 080#\w+ ::", out, re.M)]
    assert len(cmd_t) == 50 and "ECU_ValveCmd(" in out and "PLANT_Chassis(" in out
    # 1 ms apart, but in a period with PLANT_Auth the command leaves the bus that frame later
    auth_s = trace.frame_bits_worst(DB.get_message_by_name("PLANT_Auth").length) / trace.BITRATE
    d = np.diff(cmd_t)
    assert np.all(np.isclose(d, 1e-3, atol=1e-6) | np.isclose(d, 1e-3 + auth_s, atol=1e-6)
                  | np.isclose(d, 1e-3 - auth_s, atol=1e-6))
    assert np.isclose(d, 1e-3, atol=1e-6).sum() >= len(d) - 2 * (50 // 20)


def test_cantools_plot_draws_the_sim_time_copy(tmp_path: Path) -> None:
    trace.export(trace.read(lockstep_trace(tmp_path / "trace.log", steps=50)), tmp_path)
    png = tmp_path / "voltage.png"
    with open(tmp_path / "trace_sim.log") as fh:
        r = subprocess.run([sys.executable, "-m", "cantools", "plot", str(DBC_PATH), "CMD_Voltage", "-o", str(png)],
                           stdin=fh, capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0 and "Failed to parse" not in r.stdout + r.stderr, r.stderr
    assert png.stat().st_size > 0


def test_asc_and_blf_open_with_python_can(tmp_path: Path) -> None:
    tr = trace.read(lockstep_trace(tmp_path / "trace.log", steps=100))
    trace.export(tr, tmp_path)
    want = [(f.id, f.data) for f in tr.frames]
    assert "\n 0.000000 1  101 " in (tmp_path / "trace.asc").read_text()     # Vector channel 1
    for name in ("trace.asc", "trace.blf"):
        got = [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(tmp_path / name)]
        assert got == want, name
        assert [(f.id, f.data) for f in trace.read(tmp_path / name).frames] == want


def test_direction_suffix_of_python_can_and_asc2log_is_read(tmp_path: Path) -> None:
    tr = trace.read(lockstep_trace(tmp_path / "trace.log", steps=20))
    suffixed = tmp_path / "rt.log"
    with can.CanutilsLogWriter(suffixed) as w:                # writes ' R' / ' T' after each frame
        for m in trace.messages(tr):
            w.on_message_received(m)
    assert suffixed.read_text().splitlines()[0].endswith(" R")
    back = trace.read(suffixed)
    assert [(f.id, f.data) for f in back.frames] == [(f.id, f.data) for f in tr.frames]
    assert back.other_lines == []


def test_lines_that_are_not_frames_are_counted_not_dropped(tmp_path: Path) -> None:
    p = lockstep_trace(tmp_path / "trace.log", steps=20)
    lines = p.read_text().splitlines()
    lines.insert(5, "DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 3)")
    lines.insert(9, "(1797502142.0) vcan0 101#ZZ")
    p.write_text("\n".join(lines) + "\n")
    tr = trace.read(p)
    assert len(tr.frames) == len(lines) - 2
    assert len(tr.other_lines) == 2 and len(tr.drop_lines) == 1
    out = subprocess.run([sys.executable, "-m", "plant_sim.bus.trace_cli", str(p), "--rows", "0"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0
    assert "1 DROPCOUNT line(s): the trace is INCOMPLETE" in out.stdout
    assert "2 line(s) that are not frames" in out.stdout


@pytest.mark.parametrize("content", ["", "garbage\nmore garbage\n", "(1.0) vcan0 101#0011 R T X\n"])
def test_a_trace_without_frames_is_an_error(tmp_path: Path, content: str) -> None:
    p = tmp_path / "empty.log"
    p.write_text(content)
    with pytest.raises(trace.TraceError, match="0 CAN frames"):
        trace.read(p)
    out = subprocess.run([sys.executable, "-m", "plant_sim.bus.trace_cli", str(p)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "empty.log" in out.stderr


@pytest.mark.parametrize("name, content", [("trace.xyz", b"x\n"),            # no LogReader format
                                           ("trace.blf", bytes(range(256)) * 8),   # not a BLF
                                           ("trace.log", b"\xff\xfe\x00garbage" * 20)])  # not text
def test_a_file_that_is_no_trace_is_a_one_line_error(tmp_path: Path, name: str, content: bytes) -> None:
    p = tmp_path / name
    p.write_bytes(content)
    out = subprocess.run([sys.executable, "-m", "plant_sim.bus.trace_cli", str(p)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and name in out.stderr


def test_the_rigs_consistency_check_fails_on_lines_that_are_not_frames(tmp_path: Path) -> None:
    p = lockstep_trace(tmp_path / "trace.log", steps=30)
    n = 30
    counters = dict(sent_chs=n, sent_act=n, sent_tick=n, rx_cmd=n, rx_cmd_bad=0, rx_cmd_stale=0,
                    rx_status=n // 10, rx_status_bad=0, tx_errors=0, sent_auth=n // 20,
                    rx_frames_ECU_Auth=n // 20)
    ecus = [dict(tx_frames=n + n // 10 + n // 20, tx_status=n // 10, auth_sent=n // 20, tx_errors=0,
                 rxq_ovfl_drops=0)]
    assert rig.consistency(trace.read(p), counters, ecus)["all_ok"]
    p.write_text(p.read_text() + "(1797502142.5) vcan0 080#GARBAGE\n")
    cons = rig.consistency(trace.read(p), counters, ecus)
    assert cons["trace_lines_not_frames"] == dict(value=1, ok=False) and not cons["all_ok"]


# candump -L -e lines of error frames (CAN_ERR_FLAG 0x20000000 in the ID): a controller problem
# (class 0x004, error passive in data[1]) and a protocol/bus error (0x088), as candump prints them
ERROR_LINES = ["(1797502142.100000) vcan0 20000004#0010000000000000",
               "(1797502142.200000) vcan0 20000088#0000190000000000"]
FD_LINE = "(1797502142.300000) vcan0 080##1" + "11" * 12


def test_error_and_fd_frames_are_kept_and_flagged_never_dropped(tmp_path: Path) -> None:
    """Issue 14: candump records error frames (error mask #FFFFFFFF); the parser keeps them (python-can's .log reader
    alone turns the controller one into an extended data frame 0x4) and keeps CAN FD frames
    flagged; the CLI reports both and the rig's check fails on an FD frame."""
    p = lockstep_trace(tmp_path / "trace.log", steps=30)
    clean = trace.read(p)
    p.write_text(p.read_text() + "\n".join(ERROR_LINES + [FD_LINE]) + "\n")
    tr = trace.read(p)
    assert [(e.id, e.data[:3]) for e in tr.errors] == [(0x004, b"\x00\x10\x00"), (0x088, b"\x00\x00\x19")]
    assert tr.error_frames == 2 and not any(f.id == 0x004 for f in tr.frames)
    fd = [f for f in tr.frames if f.fd]
    assert len(fd) == 1 and fd[0].id == 0x080 and fd[0].data == b"\x11" * 12
    assert len(tr.frames) == len(clean.frames) + 1 and tr.other_lines == []
    summ = trace.summary(p, tr)
    assert summ["error_frames"] == 2 and summ["fd_frames"] == 1
    out = subprocess.run([sys.executable, "-m", "plant_sim.bus.trace_cli", str(p), "--rows", "1"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and "2 error frame(s)" in out.stdout and "1 CAN FD frame(s)" in out.stdout
    n = 30
    counters = dict(sent_chs=n, sent_act=n, sent_tick=n, rx_frames_ECU_ValveCmd=n + 1, rx_cmd=n,
                    rx_cmd_bad=0, rx_cmd_stale=0, rx_status=n // 10, rx_status_bad=0, tx_errors=0,
                    sent_auth=n // 20, rx_frames_ECU_Auth=n // 20)
    ecus = [dict(tx_frames=n + n // 10 + n // 20 + 1, tx_status=n // 10, auth_sent=n // 20, tx_errors=0,
                 rxq_ovfl_drops=0)]
    cons = rig.consistency(tr, counters, ecus)
    assert cons["trace_fd_frames"] == dict(value=1, ok=False) and not cons["all_ok"]
    assert cons["trace_error_frames"]["value"] == 2
    # the FD frame survives the exports (python-can's writers, candump -L on the simulated clock)
    trace.export(tr, tmp_path)
    assert sum(f.fd for f in trace.read(tmp_path / "trace_sim.log").frames) == 1

