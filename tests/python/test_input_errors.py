"""Bad input gets a clear one-line error before anything starts (issue 14's table): unknown fault
kinds, fault windows that inject nothing, negative durations, a rig --params path the analysis
must use as the drive did, parameter values and road specs outside their physical ranges (the
range in the message)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plant_sim.hil import node as nodemod
from plant_sim.hil import rig
from plant_sim.paths import PARAMS_DIR, ROOT
from plant_sim.physics import roads
from plant_sim.physics.params import ParamsError, load_params

SEED_TEXT = (PARAMS_DIR / "seed.toml").read_text()


def _rig(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "plant_sim.hil.rig", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)


def _one_line_error(r: subprocess.CompletedProcess) -> str:
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plant-sim rig: error: "), r.stderr
    return lines[0]


@pytest.fixture
def nothing_starts(monkeypatch: pytest.MonkeyPatch) -> None:
    """rig.run must refuse before it touches the bus or starts a process."""
    def started(*a, **k):
        raise AssertionError("the rig started something before checking its input")
    monkeypatch.setattr(rig, "ensure_iface", started)
    monkeypatch.setattr(rig, "Proc", started)


@pytest.mark.parametrize("extra", [[], ["--offline-only"]])
def test_a_typo_in_a_fault_kind_is_an_error_naming_the_valid_ones(extra):
    line = _one_line_error(_rig("--faults", "brust:1:1.2", *extra))
    assert "'brust'" in line and "burst" in line and "kill_ecu" in line


@pytest.mark.parametrize("extra", [[], ["--offline-only"]])
def test_a_negative_duration_is_an_error(extra):
    line = _one_line_error(_rig("--duration", "-1", *extra))
    assert "--duration -1.0" in line and "> 0" in line


def test_run_checks_every_input_before_anything_starts(nothing_starts):
    for kw, text in ((dict(duration=-1.0), "--duration"), (dict(duration=float("nan")), "--duration"),
                     (dict(faults="brust:1:1.2"), "brust"), (dict(faults="burst:20:21"), "inject nothing"),
                     (dict(faults="burst:2:1"), "start < end"), (dict(road="iso8608:C:inf:10"), "speed"),
                     (dict(params="nosuchset"), "nosuchset")):
        with pytest.raises((rig.RigError, nodemod.FaultError, ParamsError, roads.RoadError)) as e:
            rig.run(**kw)
        assert text in str(e.value) and "\n" not in str(e.value), (kw, str(e.value))


def test_fault_keys_a_kind_does_not_have_are_an_error():
    with pytest.raises(nodemod.FaultError) as e:
        nodemod.parse_faults([dict(kind="burst", start=1, end=2, trget="chassis")])
    assert "'trget'" in str(e.value) and "target" in str(e.value)
    with pytest.raises(nodemod.FaultError):
        nodemod.parse_faults("drop:1:2:chassis:0")
    assert nodemod.parse_faults([dict(kind="babble", start=1, end=2, id="050", gap_ms=0.2)])


def _params_file(tmp_path: Path, old: str, new: str) -> Path:
    assert old in SEED_TEXT
    f = tmp_path / "car.toml"
    f.write_text(SEED_TEXT.replace(old, new, 1))
    return f


@pytest.mark.parametrize("old,new,key", [
    ("Ps = 210.0e5", "Ps = 1e300", "actuator.Ps"),
    ("noise_force = 2.0 ", "noise_force = 1e9 ", "sensors.noise_force"),
    ("ms = 450.0", "ms = 4.5e7", "vehicle.ms"),
    ("g = 9.81", "g = 98.1", "vehicle.g"),
])
def test_parameter_outside_its_physical_range_names_the_range(tmp_path, old, new, key):
    with pytest.raises(ParamsError) as e:
        load_params(_params_file(tmp_path, old, new))
    msg = str(e.value)
    assert key in msg and "physical range [" in msg and "\n" not in msg


@pytest.mark.parametrize("spec,field", [
    ("iso8608:C:inf:10", "speed"), ("iso8608:C:20:1e9", "duration"), ("bump:0.05:-2:10:3", "length"),
    ("bump:5:2:10:3", "height"), ("pothole:0.04:0.5:10:3:0.2:nan", "edge"), ("white:1e6:5", "intensity"),
    ("sweep:0.005:0.5:2500:2", "frequency"), ("zero:-1", "duration"),
])
def test_road_outside_its_physical_range_names_the_range(spec, field):
    with pytest.raises(roads.RoadError) as e:
        roads.from_spec(spec)
    assert f"{field} = " in str(e.value) and "physical range [" in str(e.value)


def test_a_params_file_needs_its_own_virtual_ecu(tmp_path, nothing_starts):
    f = _params_file(tmp_path, "ms = 450.0", "ms = 500.0")
    with pytest.raises(rig.RigError) as e:
        rig.run(params=str(f))
    assert "--vecu" in str(e.value)


def test_the_analysis_reads_the_params_file_the_drive_ran_with(tmp_path, monkeypatch):
    """The issue's case: `--params path` analysed against the stock set of the file's name."""
    f = _params_file(tmp_path, "ms = 450.0", "ms = 500.0")      # still named "seed"
    p = load_params(f)
    out = tmp_path / "run"
    out.mkdir()
    (out / "trace.log").write_text("(0.000000) vcan0 7F0#0000\n")
    np.savez_compressed(out / "plant.npz", r=np.zeros(1))
    scenario = dict(params=p.name, params_path=p.path, params_digest=rig.params_digest(p),
                    road="zero:0.1", n=1, faults=[], realtime=False, mode="tdc")
    (out / "node.json").write_text(json.dumps(dict(counters={}, events=[], scenario=scenario)))
    seen = {}

    def analyse(out_, p_, *a, **k):
        seen["ms"] = p_.vehicle.ms
        raise RuntimeError("stop here")
    monkeypatch.setattr(rig, "analyse", analyse)
    monkeypatch.setattr(rig.trace_mod, "export", lambda tr, d: {})
    with pytest.raises(RuntimeError):
        rig.analyse_dir(out, plots=False, offline=False)
    assert seen["ms"] == 500.0
    f.write_text(SEED_TEXT.replace("ms = 450.0", "ms = 550.0", 1))    # edited after the drive
    with pytest.raises(rig.RigError) as e:
        rig.analyse_dir(out, plots=False, offline=False)
    assert "changed since the drive" in str(e.value)
