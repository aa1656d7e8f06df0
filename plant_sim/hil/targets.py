"""The targets of a HIL drive, read from targets.toml (one owner: `make hil`'s summary, the HIL
benchmark and tests/hil use these)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from plant_sim.datafile import load_toml

TARGETS_FILE = Path(__file__).with_name("targets.toml")


class TargetsError(ValueError):
    """targets.toml is missing a key or has a bad value (names the file)."""


@dataclass(frozen=True)
class HilTargets:
    tracking_reachable_rel_max: float
    offline_accel_rms_rel_diff_max: float
    offline_accel_error_rms_rel_max: float
    bus_load_pct_max: float
    ride_retained_min: float
    lockstep_vm_wall_per_sim_max: float
    lockstep_native_speed_min: float


def load(path: Path = TARGETS_FILE) -> HilTargets:
    return load_toml(path, lambda d: HilTargets(
        float(d["tracking"]["reachable_rel_max"]), float(d["offline"]["accel_rms_rel_diff_max"]),
        float(d["offline"]["accel_error_rms_rel_max"]), float(d["bus"]["load_pct_max"]),
        float(d["ride"]["retained_min"]), float(d["lockstep"]["vm_wall_per_sim_max"]),
        float(d["lockstep"]["native_speed_min"])), TargetsError)


TARGETS = load()


def verdict(met: bool) -> str:
    return "met" if met else "NOT met"
