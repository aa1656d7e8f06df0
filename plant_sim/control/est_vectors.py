"""Estimator vectors for the fixed-point core (tests/vectors/est/*.csv, docs/estimator.md).

    python -m plant_sim.control.est_vectors [--out tests/vectors/est] [--params seed authority] [--check]

Each vector is a closed-loop drive of the golden estimated-state controller (closed_loop run
`lqg`) whose strut readings (StrutSensors, rated worst biases) are written as the raw counts the
ECU reads: body and wheel acceleration, travel, pressure A and B. The outputs are the bit-exact
golden model's (plant_sim.control.est_golden) on those inputs with the measured force as the known
input: the status, x_hat in the LQR's counts and the posterior z+ (Q16.16 raw). The C core must
reproduce every output bit for bit (tests/firmware/run_vectors.py, est_vector_check.c); `--check`
replays the committed inputs through the golden model with the current design (a design change
fails until the vectors are regenerated). `compare_float` runs the double-precision estimator on
the same readings (the counts times the LSBs) for the tolerance test.
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from plant_sim.control.est_golden import EST_OK, N_X, N_Z, FixedEstimator
from plant_sim.control.est_header import to_fixed
from plant_sim.control.estimator import STATES, Estimator, count_scales, estimator_design
from plant_sim.paths import ROOT
from plant_sim.physics import roads
from plant_sim.physics.params import Params, load_params
from plant_sim.sim.closed_loop import SENSOR_SEED, closed_loop

DEFAULT_OUT = ROOT / "tests" / "vectors" / "est"
SETS = ("seed", "authority")
SCENARIOS = {
    "drive": "iso8608:C:20:10:1",         # the `make sim` road
    "pothole": "pothole:0.04:0.5:20:3",   # the tyre lifts off: the lift term and x3's saturation
}
INPUTS = ("body_accel", "wheel_accel", "travel", "p_a", "p_b")
COLUMNS = ("k", *INPUTS, "status", *(f"x{i + 1}" for i in range(N_X)), *(f"z_{s}" for s in STATES))
Q16 = 65536.0


def _lsbs(params: Params) -> np.ndarray:
    s = params.strut_sensors
    return np.array([s.body_accel_lsb, s.wheel_accel_lsb, s.height_lsb, s.pressure_lsb, s.pressure_lsb])


def to_counts(strut_meas: np.ndarray, params: Params) -> np.ndarray:
    """The readings (n x 5, SI: quantised to the parts' LSBs) as integer counts."""
    c = np.asarray(strut_meas, float) / _lsbs(params)[None, :]
    r = np.rint(c)
    if np.max(np.abs(c - r)) > 1e-6:
        raise ValueError("strut readings are not whole LSBs")
    return r.astype(np.int64)


def run_fixed(fx: dict, counts: np.ndarray) -> list[tuple[int, list[int], list[int]]]:
    """(status, x_hat counts, z+) per row of counts, the measured force as the known input."""
    est = FixedEstimator(fx)
    out = []
    for row in counts:
        f = est.force_n(int(row[3]), int(row[4]))
        x, st = est.step(row[:3], f, f)
        out.append((st, x, list(est.post)))
    return out


def write_vector(path: str | Path, pset: str, scenario: str) -> int:
    params = load_params(pset)
    road = roads.from_spec(SCENARIOS[scenario])
    res = closed_loop(params, road, "lqg", sensor_seed=SENSOR_SEED)
    counts = to_counts(res["strut_meas"], params)
    fx = to_fixed(estimator_design(params), params)
    with open(path, "w", newline="\n") as fh:
        fh.write(f"# params={pset} scenario={scenario} road={road.spec} sensor_seed={SENSOR_SEED} "
                 "generator=plant_sim.control.est_vectors\n")
        fh.write(",".join(COLUMNS) + "\n")
        for k, (row, (st, x, z)) in enumerate(zip(counts, run_fixed(fx, counts))):
            fh.write(",".join(str(int(v)) for v in (k, *row, st, *x, *z)) + "\n")
    return len(counts)


def read_vector(path: str | Path) -> tuple[str, np.ndarray]:
    """(parameter set, the integer table) of a vector."""
    lines = Path(path).read_text().splitlines()
    if not lines[0].startswith("# params=") or lines[1] != ",".join(COLUMNS):
        raise ValueError(f"{path}: not an estimator vector (header {lines[0]!r})")
    pset = lines[0].split()[1].split("=", 1)[1]
    return pset, np.array([[int(v) for v in ln.split(",")] for ln in lines[2:]], dtype=np.int64)


def replay(path: str | Path) -> tuple[int, str, str] | None:
    """The golden model on a vector's inputs with the current design: None when every output
    equals the file's, else (line, expected, got) of the first difference."""
    pset, tab = read_vector(path)
    params = load_params(pset)
    fx = to_fixed(estimator_design(params), params)
    n_in = 1 + len(INPUTS)
    for i, (row, (st, x, z)) in enumerate(zip(tab, run_fixed(fx, tab[:, 1:n_in])), start=3):
        got = [st, *x, *z]
        if list(row[n_in:]) != got:
            return i, ",".join(str(v) for v in row[n_in:]), ",".join(str(v) for v in got)
    return None


def compare_float(path: str | Path) -> dict[str, np.ndarray]:
    """The fixed-point posterior (from the vector) against the double-precision estimator on the
    same readings, in counts of each state's scale, over the rows where the core clipped nothing
    (status EST_OK; the float filter has no range): {'rms': RMS of the difference per state,
    'max': max |difference|, 'sd': RMS of the float estimate itself, 'clipped': rows left out}."""
    pset, tab = read_vector(path)
    params = load_params(pset)
    zs, _ = count_scales(params)
    lsb = _lsbs(params)
    n_in = 1 + len(INPUTS)
    est = Estimator(estimator_design(params))
    ref = np.empty((len(tab), N_Z))
    for k, row in enumerate(tab):
        si = row[1:n_in] * lsb
        F = params.actuator.Ap * (si[3] - si[4])
        ref[k] = est.update(si[:3], F)
        est.predict(F)
    ok = tab[:, n_in] == EST_OK
    ref = ref[ok] / zs[None, :]
    d = tab[ok, n_in + 1 + N_X:] / Q16 - ref
    return {"rms": np.sqrt(np.mean(d ** 2, axis=0)), "sd": np.sqrt(np.mean(ref ** 2, axis=0)),
            "max": np.max(np.abs(d), axis=0), "clipped": np.array(int(np.sum(~ok)))}


WriteVector = Callable[[Path, str, str], int]
Replay = Callable[[Path], "tuple[int, str, str] | None"]


def generate(out: str | Path = DEFAULT_OUT, sets: Sequence[str] = SETS,
             scenarios: Sequence[str] = tuple(SCENARIOS), write: WriteVector = write_vector) -> list[Path]:
    """Write <out>/<set>_<scenario>.csv for every set and scenario with `write`."""
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for pset in sets:
        for sc in scenarios:
            p = out_dir / f"{pset}_{sc}.csv"
            n = write(p, pset, sc)
            print(f"{p}: {n} rows", file=sys.stderr)
            written.append(p)
    return written


def vector_main(argv: Sequence[str] | None, module: str, label: str, default_out: Path, sets: Sequence[str],
                scenarios: Sequence[str], write: WriteVector, replay_one: Replay) -> int:
    """The CLI of a core module's vector generator: write the vectors, or --check the committed
    ones against the golden model."""
    mod = sys.modules[module]
    ap = argparse.ArgumentParser(prog=f"python -m {module}", description=(mod.__doc__ or "").split("\n")[0])
    ap.add_argument("--out", default=str(default_out))
    ap.add_argument("--params", nargs="+", default=list(sets))
    ap.add_argument("--check", action="store_true", help="replay the committed vectors through the golden model")
    a = ap.parse_args(argv)
    if a.check:
        files = sorted(Path(a.out).glob("*.csv"))
        bad = {f.name: r for f in files if (r := replay_one(f)) is not None}
        if bad or not files:
            print(f"{label} vectors: stale or missing (regenerate with `python -m {module}`): "
                  + (", ".join(f"{k} {v}" for k, v in bad.items()) or "no files"))
            return 1
        print(f"{label} vectors: {len(files)} up to date")
        return 0
    generate(a.out, sets=a.params, scenarios=scenarios, write=write)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return vector_main(argv, __name__, "est", DEFAULT_OUT, SETS, tuple(SCENARIOS), write_vector, replay)

if __name__ == "__main__":
    sys.exit(main())
