"""Sensor-monitor vectors for the fixed-point core (tests/vectors/sens/*.csv, docs/sensor-monitor.md).

    python -m plant_sim.control.sens_vectors [--out tests/vectors/sens] [--params seed authority] [--check]

Each vector is a closed-loop drive of the golden estimated-state controller (closed_loop run
`lqg`), fault-free or with one strut-sensor fault (plant_sim.physics.sensors.StrutFault), whose
readings (the three of est_meas_t and the two chamber pressures) are written as the raw counts
the ECU reads, beside the bias estimates b_s, b_u (Q16.16
raw) of the bit-exact estimator (plant_sim.control.est_golden) on them. The outputs are the
bit-exact monitor's (plant_sim.control.sens_golden): the status, the faulty mask and each
channel's reasons. The C core must reproduce them bit for bit (tests/firmware/run_vectors.py,
sens_vector_check.c); `--check` replays the committed inputs through the golden model with the
current thresholds (a threshold change fails until the vectors are regenerated).
"""
from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from plant_sim.control.est_golden import FixedEstimator
from plant_sim.control.est_header import to_fixed as est_to_fixed
from plant_sim.control.est_vectors import to_counts, vector_main
from plant_sim.control.estimator import STATES, estimator_design
from plant_sim.control.sens_golden import N_CH, SensorMonitor
from plant_sim.control.sens_monitor import CHANNELS, to_fixed
from plant_sim.paths import ROOT
from plant_sim.physics import roads
from plant_sim.physics.params import Params, load_params
from plant_sim.physics.sensors import StrutFault
from plant_sim.sim.closed_loop import SENSOR_SEED, closed_loop

DEFAULT_OUT = ROOT / "tests" / "vectors" / "sens"
SETS = ("seed", "authority")
DRIVE = "iso8608:C:20:3:1"        # the `make sim` road, 3 s
ONSET_S = 1.0
# name: (road, faults)
SCENARIOS: dict[str, tuple[str, tuple[StrutFault, ...]]] = {
    "pothole": ("pothole:0.04:0.5:20:3", ()),          # the wheel accelerometer touches its rail
    "stuck_body": (DRIVE, (StrutFault("body_accel", "stuck", ONSET_S),)),
    "dropout_wheel": (DRIVE, (StrutFault("wheel_accel", "dropout", ONSET_S),)),
    "saturated_travel": (DRIVE, (StrutFault("height", "saturated", ONSET_S, value=-1.0),)),
    "drift_body": (DRIVE, (StrutFault("body_accel", "drift", ONSET_S, rate=2.0),)),
    "stuck_pressure_a": (DRIVE, (StrutFault("pressure_a", "stuck", ONSET_S),)),
    "dropout_pressure_b": (DRIVE, (StrutFault("pressure_b", "dropout", ONSET_S),)),   # reads 0: the low rail
    "saturated_pressure_a": (DRIVE, (StrutFault("pressure_a", "saturated", ONSET_S),)),
    # 1 bar/s (10 x rated per s): the sum crosses its 0.3 bar limit 0.3 s after the onset
    "drift_pressure_b": (DRIVE, (StrutFault("pressure_b", "drift", ONSET_S, rate=1.0e5),)),
}
BIAS = ("b_s", "b_u")
COLUMNS = ("k", *CHANNELS, *BIAS, "status", "faulty", *(f"why_{c}" for c in CHANNELS))
N_IN = 1 + len(CHANNELS) + len(BIAS)
_B0 = STATES.index("b_s")


def inputs(params: Params, road_spec: str, faults: Sequence[StrutFault]) -> np.ndarray:
    """(n x 7) readings (counts) and the fixed-point estimator's b_s, b_u (Q16.16 raw) of a drive."""
    res = closed_loop(params, roads.from_spec(road_spec), "lqg", sensor_seed=SENSOR_SEED, strut_faults=faults)
    return monitor_inputs(params, res["strut_meas"])


def monitor_inputs(params: Params, strut_meas: np.ndarray) -> np.ndarray:
    """The monitor's inputs of a drive's strut readings (closed_loop's strut_meas, SI): the
    readings as counts and b_s, b_u of the bit-exact estimator (est.c) on them, its measured force
    as the known input (what closed_loop run lqg_fx's controller computes)."""
    counts = to_counts(strut_meas, params)
    est = FixedEstimator(est_to_fixed(estimator_design(params), params))
    out = np.empty((len(counts), len(CHANNELS) + len(BIAS)), dtype=np.int64)
    for k, row in enumerate(counts):
        f = est.force_n(int(row[3]), int(row[4]))
        est.step(row[:3], f, f)
        out[k] = (*row[:len(CHANNELS)], *est.post[_B0:_B0 + len(BIAS)])
    return out


def run_monitor(fx: dict, tab: np.ndarray) -> list[list[int]]:
    """(status, faulty, why per channel) per row of [readings, b_s, b_u]."""
    mon = SensorMonitor(fx)
    out = []
    for row in tab:
        st, mask = mon.step([int(v) for v in row[:N_CH]], [int(v) for v in row[N_CH:]])
        out.append([st, mask, *mon.why])
    return out


def write_vector(path: str | Path, pset: str, scenario: str) -> int:
    params = load_params(pset)
    road, faults = SCENARIOS[scenario]
    tab = inputs(params, road, faults)
    desc = ";".join(f"{f.channel}:{f.mode}:{f.onset:g}:rate={f.rate:g}:value={f.value}" for f in faults) or "none"
    with open(path, "w", newline="\n") as fh:
        fh.write(f"# params={pset} scenario={scenario} road={road} faults={desc} sensor_seed={SENSOR_SEED} "
                 "generator=plant_sim.control.sens_vectors\n")
        fh.write(",".join(COLUMNS) + "\n")
        for k, (row, outs) in enumerate(zip(tab, run_monitor(to_fixed(params), tab))):
            fh.write(",".join(str(int(v)) for v in (k, *row, *outs)) + "\n")
    return len(tab)


def read_vector(path: str | Path) -> tuple[str, np.ndarray]:
    lines = Path(path).read_text().splitlines()
    if not lines[0].startswith("# params=") or lines[1] != ",".join(COLUMNS):
        raise ValueError(f"{path}: not a sensor-monitor vector (header {lines[0]!r})")
    pset = lines[0].split()[1].split("=", 1)[1]
    return pset, np.array([[int(v) for v in ln.split(",")] for ln in lines[2:]], dtype=np.int64)


def replay(path: str | Path) -> tuple[int, str, str] | None:
    """None when the golden model on the vector's inputs gives every output of the file, else
    (line, expected, got) of the first difference."""
    pset, tab = read_vector(path)
    for i, (row, got) in enumerate(zip(tab, run_monitor(to_fixed(load_params(pset)), tab[:, 1:N_IN])), start=3):
        if list(row[N_IN:]) != got:
            return i, ",".join(str(v) for v in row[N_IN:]), ",".join(str(v) for v in got)
    return None


def main(argv: Sequence[str] | None = None) -> int:
    return vector_main(argv, __name__, "sens", DEFAULT_OUT, SETS, tuple(SCENARIOS), write_vector, replay)

if __name__ == "__main__":
    sys.exit(main())
