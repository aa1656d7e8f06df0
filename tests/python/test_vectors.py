"""Golden vectors (tests/vectors/*.csv) are committed: replaying their inputs through the golden
model with the current design must give byte-identical r and u columns."""
import re
from pathlib import Path

import pytest

from plant_sim.control import vectors

ROOT = Path(__file__).resolve().parents[2]


def test_committed_vectors_are_up_to_date():
    bad = vectors.check(ROOT / "tests" / "vectors")
    assert not bad, ("golden vectors are stale (design or golden model changed); regenerate with "
                     "`.venv/bin/python -m plant_sim.control.vectors --out tests/vectors`: "
                     + "; ".join(f"{k} line {v[0]}: file {v[1]} now {v[2]}" for k, v in bad.items()))


def test_replay_detects_a_changed_output(tmp_path):
    src = ROOT / "tests" / "vectors" / "seed_tdc_step.csv"
    lines = src.read_text().splitlines()
    f = lines[10].split(",")
    f[7] = f"{float(f[7]) + 1e-6:.10g}"
    lines[10] = ",".join(f)
    bad = tmp_path / "seed_tdc_step.csv"
    bad.write_text("\n".join(lines) + "\n")
    assert vectors.replay(bad)[0] == 11
    assert vectors.replay(src) is None


def test_vector_format():
    files = sorted((ROOT / "tests" / "vectors").glob("*.csv"))
    assert len(files) == len(vectors.SETS) * len(vectors.MODES) * len(vectors.SCENARIOS)
    for f in files:
        with f.open() as fh:
            first, header, row = fh.readline(), fh.readline(), fh.readline()
        assert re.match(r"# params=(seed|low_leak) mode=(tdc|open_loop) ", first), first
        assert header.strip() == vectors.COLUMNS
        k, *vals = row.strip().split(",")
        assert k == "0" and len(vals) == 12
        # the law's inputs are whole counts of the core's state (x_hat) and whole N (F) ...
        for v, scale in zip(vals[:5], (1e-5, 1e-4, 1e-6, 2e-4, 1.0)):
            c = float(v) / scale
            assert abs(c - round(c)) < 1e-6
        # ... the readings whole counts of the parts, within the DBC's plausibility ranges
        y = [int(v) for v in vals[7:]]
        assert all(-8099 <= a <= 8099 for a in y[:1]) and -2050 <= y[1] <= 2050 and -1639 <= y[2] <= 1639
        assert all(0 <= p_ <= 4096 for p_ in y[3:])


@pytest.mark.parametrize("scenario", ["saturation"])
def test_saturation_vectors_saturate(scenario):
    """The saturation vectors really exercise force-reference clipping and valve saturation."""
    for pset in vectors.SETS:
        for mode in vectors.MODES:
            f = ROOT / "tests" / "vectors" / f"{pset}_{mode}_{scenario}.csv"
            rows = [l.split(",") for l in f.read_text().splitlines()[2:]]
            u = [abs(float(r[7])) for r in rows]
            assert max(u) == pytest.approx(10.0) and sum(x >= 10.0 for x in u) > 50
