"""Where the project's data lives: the one owner of every repository path the package reads."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PARAMS_DIR = ROOT / "plant_sim" / "params"  # parameter sets, one TOML each
STRUT_SENSORS_FILE = PARAMS_DIR / "parts" / "strut_sensors.toml"  # the strut's sensor parts, every set
TUNING_DIR = ROOT / "plant_sim" / "control" / "tuning"  # controller weights and tuning (not parameter sets)
DBC_PATH = ROOT / "dbc" / "suspension.dbc"  # the bus contract
PHYSICAL_RANGES = ROOT / "plant_sim" / "physics" / "ranges.toml"  # admissible parameter and road values
RIDE_TARGETS = ROOT / "plant_sim" / "sim" / "ride_targets.toml"  # the scorecard's ride targets
