"""Bumpless re-activation after an ECU restart (issue 11), offline: the HIL safe-state drive's
kill_ecu case (tests/hil/scenarios.py: the ECU process killed at 3.0 s and started again at 3.8 s
on low_leak and authority) as a closed loop with the real fixed-point core (a fresh ecu_init:
INIT for the 20 ms qualification, then ACTIVE from the valve's 0 V with the bypass shutting) and
with the golden law on the ECU's bit-exact estimate (plant_sim.control.lqg.FixedLqgController, a
fresh instance). While the ECU is dead the plant gets 0 V with its
bypass open, as the plant node does.

After the restart the strut must come back as the undisturbed drive rides, for the drive's
remaining 400 ms:
  - the strut force stays within the law's own force limit (force_limit_N, the most the LQR ever
    asks for): a force beyond it is the loop's swing, not a reference it was tracking;
  - the valve never reaches its limit (v_max): a start from the voltage the valve has changes the
    command by the loop's own bracket only, and on this road the undisturbed drive never needs the
    limit either (checked here too).
The CI failure (2026-12-17) was the rig's lockstep pairing after the restart (the answer to tick
k-1 applied at tick k: plant_sim.hil.node, rx_cmd_late); the same bounds catch it when the
restarted ECU's commands are applied one period late (the last test)."""
from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from plant_sim.control import design
from plant_sim.control.fxcore import FxCore
from plant_sim.control.estimator import estimator_design
from plant_sim.control.lqg import FixedLqgController
from plant_sim.evaluation.loops import SETTLE
from plant_sim.physics.params import load_params
from plant_sim.physics.roads import Road, from_spec
from plant_sim.physics.sensors import SensorRangeWarning, StrutMeasurement
from plant_sim.sim import closed_loop as sim

ROAD = "iso8608:B:10:10:1"          # tests/hil/scenarios.py ROAD, driven for SAFE_STATE_DRIVE_S
DRIVE_S = 4.2
KILL_S, RESTART_S = 3.0, 3.8        # scenarios.SAFE_STATE_FAULTS, kill_ecu
SETS = ("low_leak", "authority")    # scenarios.SAFE_STATE_SETS


class RestartedEcu:
    """A controller that dies at k_kill (0 V, bypass open) and runs again from scratch at
    k_restart; `late`: from the restart on, each command reaches the valve one period late. It
    reads the strut's sensors, as the ECU does (closed_loop hands it their readings)."""

    reads_strut = True

    def __init__(self, fresh: Callable[[], Any], fixed: bool, k_kill: int, k_restart: int,
                 late: bool = False) -> None:
        self.fresh, self.fixed, self.k_kill, self.k_restart, self.late = fresh, fixed, k_kill, k_restart, late
        self.ctl = fresh()
        self.k = 0
        self.pending: tuple[float, float, bool] = (0.0, 0.0, False)
        self.saturated = self.r_saturated = False
        self._strut = False

    @property
    def strut_active(self) -> bool:
        return self._strut

    def step_strut(self, meas: StrutMeasurement) -> tuple[float, float]:
        k, self.k = self.k, self.k + 1
        if self.k_kill <= k < self.k_restart:
            self._strut = False
            return 0.0, 0.0
        if k == self.k_restart:
            self.ctl = self.fresh()
        r, u = self.ctl.step_strut(meas) if not self.fixed else self.ctl.step(meas)
        strut = self.ctl.strut_active and (not self.fixed or self.ctl.state == "ACTIVE")
        if self.late and k >= self.k_restart:
            (r, u, strut), self.pending = self.pending, (r, u, strut)
        self._strut = strut
        return r, u


def _drive(pset: str, model: str, restart: bool = True, late: bool = False) -> dict[str, Any]:
    p = load_params(pset)
    cfg = design.controller_config(p)
    full = from_spec(ROAD)
    n = int(round(DRIVE_S / full.dt))
    road = Road(t=full.t[:n], zr=full.zr[:n], zr_dot=full.zr_dot[:n], spec=full.spec)
    fixed = model == "fixed"
    est = estimator_design(p)
    fresh = (lambda: FxCore(pset, "tdc")) if fixed else (lambda: FixedLqgController(dict(cfg, mode="tdc"), est, p))
    k_kill, k_restart = (int(round(KILL_S / road.dt)), int(round(RESTART_S / road.dt))) if restart else (n, n)
    ctl = RestartedEcu(fresh, fixed, k_kill, k_restart, late)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SensorRangeWarning)
        res = sim.closed_loop(p, road, f"tdc_{model}", cfg, controller=ctl)
    return dict(res, cfg=cfg, k_restart=int(round(RESTART_S / road.dt)))


def _peaks(res: dict[str, Any], k0: int) -> dict[str, float]:
    """max |F| and max |u| from period k0 to the end of the drive."""
    return dict(F_max=float(np.abs(res["F"][k0:-1]).max()), u_max=float(np.abs(res["u"][k0:]).max()))


def _after_restart(res: dict[str, Any]) -> dict[str, float]:
    return _peaks(res, res["k_restart"])


@pytest.mark.parametrize("model", ["fixed", "golden"])
@pytest.mark.parametrize("pset", SETS)
def test_reactivation_after_an_ecu_restart_is_bumpless(pset, model):
    res = _drive(pset, model)
    cfg = res["cfg"]
    f_lim, v_max = float(cfg["force_limit_N"]), float(cfg["v_max_V"])
    a = _after_restart(res)
    ref = _peaks(_drive(pset, model, restart=False), SETTLE)
    print(f"{pset} {model}: after the restart max |F| {a['F_max']:.0f} N (undisturbed drive {ref['F_max']:.0f}, "
          f"limit {f_lim:.0f}), max |u| {a['u_max']:.2f} V (undisturbed {ref['u_max']:.2f}, limit {v_max:g})")
    assert ref["u_max"] < v_max and ref["F_max"] <= f_lim        # the road asks for neither limit
    assert a["F_max"] <= f_lim
    assert a["u_max"] < v_max


def test_the_bounds_catch_commands_applied_one_period_late_after_the_restart():
    """The CI run's pairing (the restarted ECU's answer to tick k-1 applied at tick k) on low_leak:
    the stiff strut's loop oscillates, and the force and valve bounds above both fail."""
    res = _drive("low_leak", "fixed", late=True)
    a = _after_restart(res)
    assert a["F_max"] > float(res["cfg"]["force_limit_N"])
    assert a["u_max"] >= float(res["cfg"]["v_max_V"]) - 1e-3
