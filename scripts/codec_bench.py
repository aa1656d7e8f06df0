"""Micro-benchmark of the per-step CAN codec work of the HIL plant node (no bus needed).

One lockstep step as plant_sim.hil.node does it: encode PLANT_Chassis + PLANT_Actuator
(encode_sensors) and RIG_Tick, then E2E-check and decode one ECU_ValveCmd (and an ECU_Status
every 10th step). Prints microseconds per step (best of --repeat runs of --steps steps).
--cantools: the same with the fast packers switched off (every frame through cantools, as
before them). --node N: also the whole plant-node loop (plant_sim.hil.node.PlantNode.run, N steps)
against an in-process fake bus that answers every RIG_Tick with a ready-made ECU_ValveCmd.

    .venv/bin/python scripts/codec_bench.py [--steps 5000] [--repeat 5] [--cantools] [--node 5000]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from plant_sim.bus.codec import Codec  # noqa: E402
from plant_sim.physics.sensors import StrutMeasurement  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cantools", action="store_true", help="switch the fast packers off")
    ap.add_argument("--node", type=int, default=0, help="also time N steps of the node loop")
    a = ap.parse_args(argv)
    codec = Codec()
    if a.cantools:
        codec._tx = {n: (*t[:4], None, t[5]) for n, t in codec._tx.items()}
        codec._packer = {}
    rng = np.random.default_rng(1)
    meas = [StrutMeasurement(*(float(v) for v in rng.uniform(-1, 1, 3) * (20.0, 300.0, 0.05)), 0.0,
                             *(float(v) for v in rng.uniform(0.8e7, 1.3e7, 2)))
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
    print(("cantools only: " if a.cantools else "") +
          " ".join(f"{p} {v:.1f} us/step" for p, v in best.items()))
    if a.node:
        print(f"node loop {node_loop(a.node, codec):.1f} us/step (fake bus, {a.node} steps)")
    return 0


def node_loop(steps: int, codec: Codec) -> float:
    import collections

    import can

    from plant_sim.hil import node as nodemod
    from plant_sim.physics import roads
    cmds = [codec.encode_valve_cmd(0.1 * (k % 50) - 2.0, float(k % 300), k & 15, k & 15)
            for k in range(64)]
    status = [codec.encode_status(k, state=1) for k in range(16)]

    class FakeBus:
        def __init__(self, *args, **kwargs):
            self.q, self.k = collections.deque(), 0

        def send(self, msg, timeout=None):
            if msg.arbitration_id == nodemod.ID_TICK:
                self.q.append(cmds[self.k & 63])
                if self.k % 10 == 0:
                    self.q.append(status[self.k & 15])
                self.k += 1

        def recv(self, timeout=None):
            return self.q.popleft() if self.q else None

        def shutdown(self):
            pass

    real_bus, can.Bus = can.Bus, FakeBus
    try:
        node = nodemod.PlantNode("seed", roads.from_spec("iso8608:C:20:10:1"), log=lambda s: None)
        node.codec.codec = codec
        res = node.run(duration=steps / 1000)
    finally:
        can.Bus = real_bus
    return res["counters"]["wall_s"] / steps * 1e6


if __name__ == "__main__":
    sys.exit(main())
