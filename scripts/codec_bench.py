"""Micro-benchmark of the per-step CAN codec work of the HIL plant node (no bus needed).

One lockstep step as plant_sim.node does it: encode PLANT_Chassis + PLANT_Actuator
(encode_sensors) and RIG_Tick, then E2E-check and decode one ECU_ValveCmd (and an ECU_Status
every 10th step). Prints microseconds per step (best of --repeat runs of --steps steps).

    .venv/bin/python scripts/codec_bench.py [--steps 5000] [--repeat 5]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from plant_sim.bus import Codec  # noqa: E402
from plant_sim.sensors import Measurement  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    codec = Codec()
    rng = np.random.default_rng(1)
    meas = [Measurement(x=rng.uniform(-0.02, 0.02, 4), force=float(rng.uniform(-2000, 2000)))
            for _ in range(64)]
    cmds = [codec.encode_valve_cmd(float(v), float(f), k & 0xF, k & 0xF)
            for k, (v, f) in enumerate(zip(rng.uniform(-9, 9, 64), rng.integers(-3000, 3000, 64)))]
    status = codec.encode_status(3, state=1)
    faults = {"chassis": False, "actuator": False}
    best = {}
    for part in ("encode", "decode", "step"):
        times = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            for k in range(a.steps):
                if part in ("encode", "step"):
                    codec.encode_sensors(meas[k & 63], k & 0xF, faults)
                    codec.encode_tick(k & 0xFFFF)
                if part in ("decode", "step"):
                    c = cmds[k & 63]
                    if not codec.check(c):
                        codec.decode(c, verify=False)
                    if k % 10 == 0 and not codec.check(status):
                        codec.decode(status, verify=False)
            times.append((time.perf_counter() - t0) / a.steps * 1e6)
        best[part] = min(times)
    print(" ".join(f"{p} {v:.1f} us/step" for p, v in best.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
