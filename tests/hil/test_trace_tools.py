"""Trace tools: candump -L parsing, worst-case bus-load arithmetic, latency matching, and the
cantools/canplayer compatibility of the trace format. No bus needed."""
import subprocess
import sys

from conftest import ROOT
from plant_sim.bus import trace


def test_worst_case_frame_bits_match_canbusload_arithmetic():
    # 47 + 8n + floor((34 + 8n - 1) / 4): canbusload -e for classic 11-bit frames
    assert trace.frame_bits_worst(8) == 135
    assert trace.frame_bits_worst(7) == 125
    assert trace.frame_bits_worst(6) == 115
    assert trace.frame_bits_worst(2) == 75
    assert trace.frame_bits_worst(0) == 55


def _synthetic(path, n=200, drop_line=False):
    from plant_sim.bus.codec import Codec
    from plant_sim.physics.sensors import StrutMeasurement
    import numpy as np
    c = Codec()
    lines = []
    t = 1000.0
    for k in range(n):
        for m in c.encode_sensors(StrutMeasurement(0.0, 0.0, 0.0, 0.0, 1.05e7, 1.05e7), k):
            lines.append(f"({t:.6f}) vcan0 {m.arbitration_id:03X}#{bytes(m.data).hex().upper()}")
            t += 20e-6
        tick = c.encode_tick(k)
        lines.append(f"({t:.6f}) vcan0 7F0#{bytes(tick.data).hex().upper()}")
        t += 50e-6
        cmd = c.encode_valve_cmd(0.5, 10.0, k, k)
        lines.append(f"({t:.6f}) vcan0 080#{bytes(cmd.data).hex().upper()}")
        if k % 10 == 0:
            st = c.encode_status(k, 1)
            lines.append(f"({t + 10e-6:.6f}) vcan0 300#{bytes(st.data).hex().upper()}")
        t = 1000.0 + (k + 1) * 1e-3
    if drop_line:
        lines.insert(5, "DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 3)")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_parse_bus_load_and_latency(tmp_path):
    tr = trace.read(_synthetic(tmp_path / "t.log"))
    assert tr.count()[0x101] == 200 and tr.count()[0x300] == 20
    bl = trace.bus_load(tr)
    # the trace's frames: 135 + 115 + 125 bits per ms + 135 per 10 ms = 38.85 % (chassis 8, actuator
    # 6, valve command 7 bytes every 1 ms, status 8 every 10 ms; no MAC frames: a rig without a key);
    # the DBC's nominal adds PLANT_Auth and ECU_Auth, 115 bits each every 20 ms: 40.00 %
    assert abs(bl["bus_load_pct_sim_time"] - 38.85) < 0.01
    assert abs(bl["bus_load_pct"] - 38.85) < 0.5
    assert abs(bl["bus_load_pct_nominal"] - 40.00) < 1e-9
    assert bl["bus_load_pct"] <= 40.0
    lat = trace.latency(tr)
    assert 90 <= lat["sensor_to_cmd_us_p50"] <= 110     # chassis -> cmd = 20 + 20 + 50 us + jitter
    assert lat["tick_to_cmd_us_p99"] < 60


def test_drop_lines_are_reported(tmp_path):
    tr = trace.read(_synthetic(tmp_path / "t.log", n=20, drop_line=True))
    assert len(tr.drop_lines) == 1


def test_trace_decodes_with_cantools_and_hil_trace(tmp_path):
    p = _synthetic(tmp_path / "t.log", n=20)
    out = subprocess.run([sys.executable, "-m", "cantools", "decode", str(ROOT / "dbc" / "suspension.dbc")],
                         stdin=open(p), capture_output=True, text=True, check=True).stdout
    assert "PLANT_Chassis(" in out and "ECU_ValveCmd(" in out and "RIG_Tick(" in out
    out = subprocess.run([sys.executable, "-m", "plant_sim.bus.trace_cli", str(p), "--rows", "5"],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert "PLANT_Chassis" in out and "bus load" in out and "!!" not in out


def test_table_flags_bad_crc(tmp_path):
    p = tmp_path / "bad.log"
    p.write_text("(1.000000) vcan0 101#0000000000000000\n(1.001000) vcan0 050#11\n")
    txt = trace.format_table(trace.read(p))
    assert "!! PLANT_Chassis: CRC" in txt and "foreign" in txt
