"""can-utils see the DBC's bus load on the simulated-time trace: the make-hil drive's trace_sim.log
(candump -L on the simulated clock, plant_sim.bus.trace.export) replayed by `canplayer -I` onto
vcan0 while `canbusload` (worst-case bit stuffing, its default) counts it. Over the whole replay
canbusload counts exactly the DBC's worst-case bits per simulated second times the simulated
time, RIG_Tick included (canbusload cannot filter an ID: the production share is that minus
RIG_Tick's 7.50 %). Its per-second windows reach the 1 kHz rate only where canplayer keeps real
time: natively; in the TCG microVM it replays 10 s in ~13 s (measured: windows at 68-88 % of the
rate), which the test prints and does not rate."""
import re
import subprocess
import time

from conftest import IFACE, ROOT, needs_vcan

from plant_sim.bus.trace import BITRATE, TICK_PERIOD_S, nominal_bits_per_s

pytestmark = needs_vcan

LINE = re.compile(rf"^\s*{IFACE}@\d+\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)%")


def test_canbusload_counts_the_dbc_load_on_the_sim_time_trace(make_hil_drive):
    sim_log = ROOT / "build" / "hil" / "test-make-hil" / "trace_sim.log"
    load = subprocess.Popen(["stdbuf", "-oL", "canbusload", f"{IFACE}@{int(BITRATE)}"],
                            stdout=subprocess.PIPE, text=True)
    try:
        time.sleep(1.5)          # canbusload's first window starts empty: nothing is lost before
        t0 = time.monotonic()
        subprocess.run(["canplayer", "-I", str(sim_log)], check=True, timeout=120)
        wall = time.monotonic() - t0
        time.sleep(1.5)          # ... and after the replay: its last window is counted
    finally:
        load.terminate()
        out, _ = load.communicate(timeout=10)
    windows = [int(m.group(2)) for m in map(LINE.match, out.splitlines()) if m]
    sim_s = make_hil_drive["hil"]["node"]["samples"] * TICK_PERIOD_S
    want = nominal_bits_per_s(exclude=()) * sim_s
    print(f"canbusload: {sum(windows)} bits over the replay of {sim_s:.1f} s simulated ({wall:.1f} s wall), "
          f"DBC {want:.0f} = {100 * want / (sim_s * BITRATE):.2f} % incl. RIG_Tick; per 1 s window "
          f"{[round(100 * b / BITRATE, 1) for b in windows if b]} %")
    assert sum(windows) == round(want)
