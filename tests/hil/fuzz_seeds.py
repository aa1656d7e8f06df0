#!/usr/bin/env python3
"""Seed corpus for tests/hil/fuzz_rx.c: valid lockstep sequences (frames encoded by the project
codec, plant_sim.bus.codec, then a RIG_Tick op) so the fuzzer starts from inputs that reach ACTIVE.

    fuzz_seeds.py CORPUS_DIR
"""
import struct
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from plant_sim.bus.codec import Codec  # noqa: E402
from plant_sim.physics.sensors import StrutMeasurement  # noqa: E402


def raw_op(msg) -> bytes:
    """op 0: a raw struct can_frame as read() returns it (16 bytes)."""
    cf = struct.pack("<IB3x8s", msg.arbitration_id, len(msg.data), bytes(msg.data).ljust(8, b"\0"))
    return bytes([0, len(cf)]) + cf


def tick_op(k: int) -> bytes:
    return bytes([4, k & 0xFF, (k >> 8) & 0xFF])


def main():
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    c = Codec()
    rng = np.random.default_rng(1)
    for seed in range(4):
        b = bytearray()
        for k in range(60):
            a_s, a_u, x1 = (float(v) for v in rng.normal(0, [2.0, 30.0, 0.01]))
            m = StrutMeasurement(a_s, a_u, x1, 0.0, *(float(v) for v in rng.normal(1.05e7, 2e5, 2)))
            faults = {"chassis": seed == 1 and 30 <= k < 35, "actuator": False}
            for f in c.encode_sensors(m, k, faults):
                if seed == 2 and 20 <= k < 30:
                    continue          # a burst of loss
                b += raw_op(f)
            b += tick_op(k)
        (out / f"seed{seed}").write_bytes(bytes(b))
    print(f"fuzz_seeds: 4 seed inputs in {out}")


if __name__ == "__main__":
    main()
