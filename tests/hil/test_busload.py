"""can-utils see the real bus rate on the simulated-time trace: the make-hil drive's trace_sim.log
(candump -L on the simulated clock, plant_sim.bus.trace.export) replayed by `canplayer -I` onto
vcan0 while `canbusload` watches it gives the DBC's worst-case load, RIG_Tick included (the
wall-clock trace.log of a lockstep run replays at the rig's speed, a fraction of the bus rate)."""
import re
import subprocess
import time

from conftest import IFACE, ROOT, needs_vcan

from plant_sim.bus.trace import BITRATE, nominal_bits_per_s

pytestmark = needs_vcan

LINE = re.compile(rf"^\s*{IFACE}@\d+\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)%")
# canbusload's one-second windows are its own, not the replay's: the first and last one hold a part
# of the replay; every window in between must carry the DBC's rate (canplayer catches up after a
# late frame, so a slow guest shifts frames within a window, not out of it)
RATE_TOL = 0.02


def test_canbusload_sees_the_dbc_load_on_the_sim_time_trace(make_hil_drive):
    sim_log = ROOT / "build" / "hil" / "test-make-hil" / "trace_sim.log"
    load = subprocess.Popen(["stdbuf", "-oL", "canbusload", f"{IFACE}@{int(BITRATE)}"],
                            stdout=subprocess.PIPE, text=True)
    try:
        time.sleep(0.5)
        subprocess.run(["canplayer", "-I", str(sim_log)], check=True, timeout=120)
        time.sleep(1.5)
    finally:
        load.terminate()
        out, _ = load.communicate(timeout=10)
    windows = [int(m.group(2)) for m in map(LINE.match, out.splitlines()) if m and int(m.group(1))]
    print(f"canbusload bits per 1 s window: {windows}")
    inner = windows[1:-1]
    want = nominal_bits_per_s(exclude=())
    assert len(inner) >= 7, windows
    assert all(abs(b - want) <= RATE_TOL * want for b in inner), (want, windows)
