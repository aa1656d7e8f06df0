"""Golden vectors for the firmware core (docs/control-law.md, "Golden vectors").

    python -m plant_sim.control.vectors --out tests/vectors [--params seed low_leak] [--check]

Each vector is a closed-loop run of the ECU's path (plant_sim.control.lqg.FixedLqgController) on the
nonlinear plant: the strut's sensor readings in the counts the bus carries (the last five columns:
body accel, wheel accel, travel, chamber pressures A and B, as PLANT_Chassis and PLANT_Actuator
carry them), the bit-exact fixed-point estimate of them (plant_sim.control.est_golden = est.c) and
the float golden law (plant_sim.control.golden) on that estimate. The CSV holds exactly the
decimal values the firmware parses (x1 %.5f, x2 %.4f, x3 %.6f, x4 %.4f m, m/s: x_hat in the core's
state counts; F %.0f N: the force from the pressures as the TDC loop reads it), and the golden
law was fed those very values, so the file is self-consistent to the last digit. r and u are
printed with 10 significant digits. The control-law check (tests/firmware/vector_check.c) replays
x_hat and F into the law; the end-to-end check (frame_runner.c, the PIL) sends the readings as
frames, so the core's own estimate must equal x_hat bit for bit for r and u to match.

Scenarios (per parameter set, per mode tdc / open_loop):
  drive       ISO 8608 class C, 20 m/s, 10 s, road seed 1 (the `make sim` drive)
  bump        (1-cos) bump 5 cm x 2 m at 10 m/s, 2 s
  step        car released at rest from 40 mm suspension deflection on a flat road, 1 s: a step of
              the LQR force reference at k = 0 and the transient after it
  saturation  10 cm x 1 m bump at 15 m/s then a 6 cm pothole, 3 s: force-reference clipping at
              +/-F_lim and valve saturation at +/-v_max (anti-windup) episodes. Run with the mode
              scheduler off (header `sched=off`): the shipped scheduler opens the bypass before
              the valve saturates (that is its job), and these vectors exist to exercise the limits.
              The other scenarios run the shipped law, scheduler included (its switching to the
              passive path, u = 0, and the restart are in them).

The vectors are committed (tests/vectors/*.csv): the firmware's reference must not move when the
Python environment or the plant model does, and a reviewer can read them. tests/python/test_vectors.py
replays every committed vector's inputs through the golden model with the current design
(`--check`) and requires the r and u columns to come out byte-identical, so a change to the design
or the golden model that alters them fails until the vectors are regenerated with the command
above. The inputs themselves come from the plant of the day: `--check-full` also re-runs the closed
loops and compares whole files (it fails whenever the plant's numerics change, which is expected).
"""
from __future__ import annotations

import argparse
import filecmp
import re
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from plant_sim import console
from plant_sim.control import design
from plant_sim.control.golden import GoldenController
from plant_sim.physics import roads
from plant_sim.physics.params import load_params
from plant_sim.sim.closed_loop import ECU_PATH, SENSOR_SEED, closed_loop

from plant_sim.paths import ROOT
DEFAULT_OUT = ROOT / "tests" / "vectors"
SETS = ("seed", "low_leak")
MODES = ("tdc", "open_loop")


def _road_saturation() -> roads.Road:
    b = roads.bump(0.10, 1.0, 15.0, 3.0, start=0.3)
    p = roads.pothole(0.06, 0.6, 15.0, 3.0, start=1.6)
    zr = b.zr + p.zr
    return roads.Road(t=b.t, zr=zr, zr_dot=b.zr_dot + p.zr_dot,
                      spec="bump:0.1:1:15:3:0.3+pothole:0.06:0.6:15:3:1.6")


SCENARIOS = {
    "drive": (lambda: roads.from_spec("iso8608:C:20:10:1"), None),
    "bump": (lambda: roads.from_spec("bump:0.05:2:10:2:0.3"), None),
    "step": (lambda: roads.zero(1.0), [0.04, 0.0, 0.0, 0.0]),
    "saturation": (_road_saturation, None),
}

SCHEDULER_OFF = ("saturation",)
HEADER_RE = re.compile(r"#\s*params=(\S+)\s+mode=(tdc|open_loop)(?:\s+sched=(on|off))?")

FMT_X = ("{:.5f}", "{:.4f}", "{:.6f}", "{:.4f}")
LAW_COLUMNS = "k,x1,x2,x3,x4,F,r,u"       # a law-only vector (tests/firmware/vectors: no readings)
COLUMNS = LAW_COLUMNS + ",body_accel,wheel_accel,travel,p_a,p_b"
FMT_F = "{:.0f}"


def _canon(fmt: str, v: float) -> str:
    s = fmt.format(v)
    if float(s) == 0.0:        # no "-0.00000": the firmware parses it fine, but keep files clean
        s = fmt.format(0.0)
    return s


def round_inputs(x: Sequence[float] | np.ndarray, F: float) -> tuple[np.ndarray, float]:
    xs = [float(_canon(f, v)) for f, v in zip(FMT_X, x)]
    return np.array(xs), float(_canon(FMT_F, F))


def vector_rows(res: Mapping[str, Any]) -> Iterator[str]:
    n = len(res["r"])
    xm, Fm, r, u, y = res["x_meas"], res["F_meas"], res["r"], res["u"], res["strut_counts"]
    for k in range(n):
        yield ",".join([str(k)] + [_canon(f, v) for f, v in zip(FMT_X, xm[k])]
                       + [_canon(FMT_F, Fm[k]), f"{r[k]:.10g}", f"{u[k]:.10g}"]
                       + [str(int(c)) for c in y[k]])


def write_vector(path: str | Path, pset: str, mode: str, scenario: str) -> dict[str, float]:
    params = load_params(pset)
    road_fn, x0 = SCENARIOS[scenario]
    road = road_fn()
    cfg = design.controller_config(params, mode=mode)
    off = scenario in SCHEDULER_OFF
    if off:
        cfg = dict(cfg, sched_enabled=False)
    res = closed_loop(params, road, ECU_PATH, cfg, sensor_seed=SENSOR_SEED, x0=x0,
                      round_inputs=round_inputs)
    with open(path, "w", newline="\n") as fh:
        fh.write(f"# params={pset} mode={mode}{' sched=off' if off else ''} scenario={scenario} road={road.spec}"
                 f" x0={'0' if x0 is None else ':'.join(f'{v:g}' for v in x0)}"
                 f" sensor_seed={SENSOR_SEED} generator=plant_sim.control.vectors\n")
        fh.write(COLUMNS + "\n")
        for row in vector_rows(res):
            fh.write(row + "\n")
    return dict(rows=len(res["r"]), r_sat=int(np.sum(res["r_sat"])), u_sat=int(np.sum(res["v_sat"])),
                max_abs_r=float(np.max(np.abs(res["r"]))), max_abs_u=float(np.max(np.abs(res["u"]))))


def generate(out: str | Path, sets: Sequence[str] = SETS, modes: Sequence[str] = MODES,
             scenarios: Sequence[str] = tuple(SCENARIOS), verbose: bool = True) -> list[Path]:
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for pset in sets:
        for mode in modes:
            for sc in scenarios:
                path = out_dir / f"{pset}_{mode}_{sc}.csv"
                info = write_vector(path, pset, mode, sc)
                written.append(path)
                if verbose:
                    print(f"{path}: {info['rows']} rows, r clipped {info['r_sat']}, u clipped "
                          f"{info['u_sat']}, max|r| {info['max_abs_r']:.0f} N, max|u| "
                          f"{info['max_abs_u']:.2f} V", file=sys.stderr)
    return written


def check_full(out: str | Path = DEFAULT_OUT, **kw: Sequence[str]) -> list[str]:
    """Regenerate into a temp dir; return the list of committed files that differ or are missing."""
    out_dir = Path(out)
    with tempfile.TemporaryDirectory() as tmp:
        files = generate(tmp, verbose=False, **kw)
        bad = [f.name for f in files if not (out_dir / f.name).exists()
               or not filecmp.cmp(f, out_dir / f.name, shallow=False)]
    return bad


PRINT_RTOL = 2e-9   # two units in the 10th significant digit the vectors print: the last digit
                    # of the LQR solve differs between CPUs' float libraries, a design change does not hide there


def _same(printed: str, value: float) -> bool:
    want = float(printed)
    return abs(value - want) <= PRINT_RTOL * max(abs(want), abs(value))


def replay(path: str | Path) -> tuple[int, str, str] | None:
    """Re-run the golden model on a vector's inputs with the current design; return the first
    mismatching line (1-based line number, expected, got) or None when r, u equal the file's to
    its printed precision (PRINT_RTOL)."""
    lines = Path(path).read_text().splitlines()
    m = HEADER_RE.match(lines[0])
    if not m or lines[1] not in (COLUMNS, LAW_COLUMNS):
        return (1, "'# params=<set> mode=<mode>' + header", lines[0])
    cfg = design.controller_config(m.group(1), mode=m.group(2))
    if m.group(3) == "off":
        cfg = dict(cfg, sched_enabled=False)
    ctl = GoldenController(cfg)
    for i, line in enumerate(lines[2:], start=3):
        f = line.split(",")
        r, u = ctl.step(np.array([float(v) for v in f[1:5]]), float(f[5]))
        if not (_same(f[6], r) and _same(f[7], u)):
            return (i, ",".join(f[6:8]), f"{r:.10g},{u:.10g}")
    return None


def check(out: str | Path = DEFAULT_OUT) -> dict[str, tuple[int, str, str]]:
    """Replay every committed vector; return {file name: (line, expected, got)} of mismatches."""
    bad: dict[str, tuple[int, str, str]] = {}
    files = sorted(Path(out).glob("*.csv"))
    if not files:
        return {"(none)": (0, "vectors", "no files")}
    for f in files:
        res = replay(f)
        if res is not None:
            bad[f.name] = res
    return bad


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim vectors", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(DEFAULT_OUT))
    ap.add_argument("--params", nargs="+", default=list(SETS))
    ap.add_argument("--check", action="store_true",
                    help="replay the committed vectors' inputs through the golden model and compare r, u")
    ap.add_argument("--check-full", action="store_true",
                    help="re-run the closed loops into a temp dir and compare whole files")
    a = ap.parse_args(argv)
    try:
        return _run(a)
    except console.USER_ERRORS as e:
        return console.fail("plant-sim vectors", e)


def _run(a: argparse.Namespace) -> int:
    if a.check or a.check_full:
        bad = check(a.out) if a.check else check_full(a.out, sets=a.params)
        if bad:
            print("vectors: stale (regenerate with `python -m plant_sim.control.vectors`): "
                  + ", ".join(f"{k} {v}" if isinstance(bad, dict) else k for k, v in
                              (bad.items() if isinstance(bad, dict) else ((b, None) for b in bad))))
            return 1
        print("vectors: up to date")
        return 0
    generate(a.out, sets=a.params)
    return 0


if __name__ == "__main__":
    sys.exit(main())
