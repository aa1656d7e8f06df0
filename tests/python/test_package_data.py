"""Every data file the package reads ships with it: pyproject.toml's package-data globs match each
parameter, tuning, target and source file under plant_sim/ (a non-editable `pip install` would
otherwise miss it, which an editable install never shows)."""
from __future__ import annotations

import tomllib

from plant_sim.paths import ROOT

PKG = ROOT / "plant_sim"
DATA_SUFFIXES = (".toml", ".c")


def test_every_data_file_is_package_data() -> None:
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["plant_sim"]
    shipped = {p for g in globs for p in PKG.glob(g)}
    data = {p for p in PKG.rglob("*") if p.suffix in DATA_SUFFIXES and "__pycache__" not in p.parts}
    missing = sorted(str(p.relative_to(ROOT)) for p in data - shipped)
    assert not missing, f"not in [tool.setuptools.package-data]: {missing}"
