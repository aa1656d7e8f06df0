"""The evaluation's store keys (plant_sim.evaluation.store): what invalidates which results."""
import shutil

import pytest

from plant_sim.evaluation import store as S
from plant_sim.paths import ROOT


@pytest.fixture()
def checkout(tmp_path):
    shutil.copytree(ROOT / "plant_sim", tmp_path / "plant_sim", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "dbc", tmp_path / "dbc")
    return tmp_path


def _edit(path):
    path.write_text(path.read_text() + "\n# edited\n")


def test_code_hash_follows_the_drives_not_the_box_the_schedule_or_a_parameter_set(checkout):
    h0 = S.code_hash(checkout)
    assert h0 == S.code_hash(ROOT)
    for rel in ("plant_sim/evaluation/box.py", "plant_sim/evaluation/run.py", "plant_sim/params/seed.toml"):
        _edit(checkout / rel)
        assert S.code_hash(checkout) == h0, rel
    _edit(checkout / "plant_sim/evaluation/loops.py")
    h1 = S.code_hash(checkout)
    assert h1 != h0
    _edit(checkout / "dbc/suspension.dbc")
    assert S.code_hash(checkout) != h1


def test_a_changed_core_library_invalidates_its_own_set_only():
    libs = {"seed": b"a", "seed--bare": b"b", "low_leak": b"c", "low_leak--bare": b"d"}
    seed, low = S.set_hash("seed", libs), S.set_hash("low_leak", libs)
    changed = dict(libs, **{"seed--bare": b"B"})
    assert S.set_hash("seed", changed) != seed
    assert S.set_hash("low_leak", changed) == low


def test_job_keys_follow_the_arguments_and_the_salt():
    case = dict(index=3, ms=420.0, extra_delay=1)
    k = S.job_key("case", ["seed", case, 2.0], "salt")
    assert k == S.job_key("case", ["seed", dict(reversed(list(case.items()))), 2.0], "salt")
    assert k != S.job_key("case", ["seed", dict(case, ms=420.5), 2.0], "salt")
    assert k != S.job_key("case", ["seed", case, 2.0], "other salt")
    assert k != S.job_key("drive", ["seed", case, 2.0], "salt")


def test_the_store_keeps_a_result_under_its_key_and_no_temporary_file(tmp_path):
    st = S.Store(tmp_path / "store")
    key = S.job_key("case", [1], "s")
    assert key not in st
    st.put(key, {"x": [1.5, None]})
    assert key in st and st.get(key) == {"x": [1.5, None]} and len(st) == 1
    assert not list((tmp_path / "store").rglob(".tmp-*"))
