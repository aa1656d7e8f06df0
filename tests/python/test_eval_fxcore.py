"""The real fixed-point core through ctypes (plant_sim.control.fxcore), driven by plant_sim.bus.codec frames."""
import warnings

import numpy as np
import pytest

from plant_sim.control import design
from plant_sim.bus.codec import Codec
from plant_sim.control.fxcore import FxCore
from plant_sim.control.golden import GoldenController, nyquist_share
from plant_sim.evaluation.loops import make_controller
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant
from plant_sim.physics.roads import event_start, from_spec, iso8608
from plant_sim.sim.closed_loop import closed_loop
from plant_sim.control.estimator import estimator_design
from plant_sim.control.lqg import FixedLqgController
from plant_sim.physics.sensors import StrutMeasurement, StrutSensors


@pytest.fixture(scope="module")
def seed():
    p = load_params("seed")
    return p, design.controller_config(p)


def test_compiled_config_is_the_design(seed):
    p, cfg = seed
    core = FxCore("seed", "tdc")
    assert core.params_name == "seed"
    assert core.g_V_per_N == pytest.approx(cfg["tdc_gain_V_per_N"], rel=1e-5)
    assert core.gamma_max_N_per_V == pytest.approx(cfg["gamma_max_N_per_V"], rel=1e-5)
    assert core.force_limit_N == pytest.approx(cfg["force_limit_N"], rel=1e-6)


@pytest.mark.parametrize("mode", ["tdc", "open_loop"])
def test_core_follows_the_golden_model_in_closed_loop(seed, mode):
    """Same plant, same strut readings: the core (after its 20 ms qualification) and the float
    golden model on the bit-exact golden estimate (FixedLqgController.estimate, the ECU's path)
    agree step by step to the bus resolution of the command (1 mV) plus rounding."""
    p, cfg = seed
    core = FxCore("seed", mode)
    gold = GoldenController(dict(cfg, mode=mode))
    path = FixedLqgController(dict(cfg, mode=mode), estimator_design(p), p)
    plant, sens = Plant(p), StrutSensors(p, seed=3)
    road = iso8608("C", 20, 0.6, seed=2)
    q = int(round(core.qual_s / 1e-3))
    states, du, dr = [], [], []
    for k in range(len(road)):
        m = sens.measure(plant)
        r, u = core.step(m)
        states.append(core.state)
        x, F = path.estimate(m)
        if k >= q:
            rg, ug = gold.step(x, F)
            du.append(abs(u - ug))
            dr.append(abs(r - rg))
            gold.set_applied(u)          # keep both on the command the valve got
        else:
            assert u == 0.0
        plant.step(u, road.zr_dot[k])
    assert states[0] == "INIT" and states[-1] == "ACTIVE"
    assert max(dr) <= 1e-3 * cfg["force_limit_N"]            # 0.1 % of full scale
    assert max(du) <= 1e-3 + 1e-3 * cfg["v_max_V"]            # 1 mV LSB + 0.1 % FS


def test_core_and_golden_model_detune_alike(seed):
    """A plant whose one-period gain is ~7x the design's (leakage x0.15): the bare law would
    oscillate at the Nyquist rate; the core's oscillation monitor and the golden model's trip at
    the same periods, so their commands stay equal to the bus resolution throughout, and the
    loop ends without the Nyquist-rate component the bare law has on this plant."""
    from plant_sim.evaluation import uncertainty as U
    p, cfg = seed
    pt = U.perturb(p, dict(U.NOMINAL, leakage_factor=0.15))
    core = FxCore("seed", "tdc")
    gold = GoldenController(dict(cfg, mode="tdc"))
    path = FixedLqgController(dict(cfg, mode="tdc"), estimator_design(p), p)   # the nominal design
    plant, sens = Plant(pt), StrutSensors(pt, seed=3)
    road = iso8608("C", 20, 1.0, seed=2)
    q = int(round(core.qual_s / 1e-3))
    du, us = [], []
    for k in range(len(road)):
        m = sens.measure(plant)
        r, u = core.step(m)
        x, F = path.estimate(m)
        if k >= q:
            _, ug = gold.step(x, F)
            du.append(abs(u - ug))
            gold.set_applied(u)
        us.append(u)
        plant.step(u, road.zr_dot[k])
    assert gold.detune >= 1
    assert max(du) <= 1e-3 + 1e-3 * cfg["v_max_V"]
    # the bare law: no monitor, and no mode scheduler (it would open the bypass on the shaking
    # car and end the oscillation itself)
    bare = GoldenController(dict(cfg, mode="tdc", osc_max_level=0, sched_enabled=False))
    plant, sens = Plant(pt), StrutSensors(pt, seed=3)
    path.reset()
    ub = []
    for k in range(len(road)):
        m = sens.measure(plant)
        x, F = path.estimate(m)
        _, u = bare.step(x, F) if k >= q else (0.0, 0.0)
        ub.append(u)
        plant.step(u, road.zr_dot[k])
    print(f"Nyquist share of the last 0.5 s: monitored {nyquist_share(us[-500:]):.3g}, bare {nyquist_share(ub[-500:]):.3g}")
    assert nyquist_share(ub[-500:]) > 0.1
    assert nyquist_share(us[-500:]) < 1e-3


def test_a_corrupted_frame_is_rejected_by_the_core():
    core = FxCore("seed", "tdc")
    codec = Codec()
    chs, act = codec.encode_sensors(StrutMeasurement(0.0, 0.0, 0.0, 0.0, 1.05e7, 1.05e7), 1)
    assert core.receive(chs, 0) == 0                          # ECU_RX_ACCEPTED
    bad = bytearray(act.data)
    bad[0] ^= 0x5A
    act.data = bytes(bad)
    assert core.receive(act, 0) == 3                          # ECU_RX_BAD_CRC


def test_two_sets_load_side_by_side():
    a, b = FxCore("seed", "tdc"), FxCore("low_leak", "tdc")
    assert a.params_name == "seed" and b.params_name == "low_leak"
    assert b.g_V_per_N < a.g_V_per_N / 5                      # low_leak has ~10x the plant gain


def test_fault_flag_bits_match_the_generated_header():
    """plant_sim.bus.flags.FLAG (read from the DBC) is the ECU_FAULT_* table the core is built
    with (firmware/generated/suspension_flags.h, generated from the same DBC)."""
    import re
    from pathlib import Path
    from plant_sim.bus.flags import FLAG
    text = (Path(__file__).resolve().parents[2] / "firmware" / "generated" / "suspension_flags.h").read_text()
    want = {m.group(1): int(m.group(2), 16) for m in re.finditer(r"#define ECU_FAULT_(\w+)\s+\((0x[0-9A-Fa-f]+)U\)", text)}
    assert want and FLAG == want


def test_fault_flags_above_bit_15_reach_python():
    """The fault word is 32 bits (ecu_fault_flags): a step repeated at the same time is the
    core's CLOCK_BACK (bit 16), and the binding must not truncate it."""
    from plant_sim.bus.flags import FLAG
    core = FxCore("seed", "tdc")
    core.tick(1000)
    core.tick(1000)
    assert FLAG["CLOCK_BACK"] > 0xFFFF
    assert core.fault_flags & FLAG["CLOCK_BACK"]


class _QualifiedPath:
    """The ECU's path in golden models as the core runs it: the estimate from the first sample, the
    law (a fresh golden model) from the step the supervisor activates, passive (0 V, bypass open)
    before it. The law's flags (saturated, r_saturated) are the path's."""

    def __init__(self, path: FixedLqgController, q: int) -> None:
        self.path, self.q, self.k = path, q, 0

    def __getattr__(self, name: str):
        return getattr(self.path, name)

    def step_strut(self, meas: StrutMeasurement) -> tuple[float, float]:
        x, F = self.path.estimate(meas)
        self.k += 1
        return (self.path.inner.step(x, F, wheel_innov=self.path.fixed.innovation[1])
                if self.k > self.q else (0.0, 0.0))

    @property
    def strut_active(self) -> bool:
        return self.k > self.q and self.path.inner.strut_active


POTHOLE = "pothole:0.04:0.5:20:3:0.5"     # the evaluation's pothole at 20 m/s


def _core_on_pothole() -> tuple:
    """(params, config, road, edge period, the core's drive) of low_leak on POTHOLE."""
    p = load_params("low_leak")
    cfg = design.controller_config(p)
    road = from_spec(POTHOLE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        core = closed_loop(p, road, "tdc_core", cfg, controller=make_controller("tdc", cfg, "low_leak"))
    return p, cfg, road, int(round(event_start(road) / road.dt)), core


def _first_passive(res: dict, k_edge: int) -> int:
    return k_edge + int(np.argmax(~res["strut_active"][k_edge:]))


def test_core_and_golden_model_open_the_bypass_on_the_same_road_step():
    """The evaluation's pothole at 20 m/s on low_leak: the core's road-step detector
    (ctl_observe_tyre, on the estimated tyre deflection) and the golden model's on the ECU's path
    (the same bit-exact estimate from the first sample, the law from the core's activation on, as
    the supervisor starts it) ask for the passive path on the same period, and the drives ride
    alike (accel within 0.05 % of the passive car's RMS)."""
    p, cfg, road, k_edge, core = _core_on_pothole()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pas = closed_loop(p, road, "passive")
        q = int(round(FxCore("low_leak", "tdc").qual_s / road.dt))
        gold = closed_loop(p, road, "ecu_path", cfg, controller=_QualifiedPath(
            FixedLqgController(dict(cfg, mode="tdc"), estimator_design(p), p), q))
    assert _first_passive(gold, k_edge) == _first_passive(core, k_edge)
    rms = lambda r: float(np.sqrt(np.mean(r["accel"] ** 2)))
    assert abs(rms(core) - rms(gold)) <= 5e-4 * rms(pas)


def test_the_core_opens_the_bypass_within_2_periods_of_the_road_step():
    """The pothole's falling edge (low_leak, 20 m/s): the estimated x3 alone saw it 8 periods
    late (k=509 for the edge at k=501); the wheel-innovation cue (ctl_observe_wheel, the wheel
    falling free) trips within 2 periods (docs/control-law.md, "The ECU's path on bumps and
    potholes")."""
    _, _, _, k_edge, core = _core_on_pothole()
    print(f"pothole edge k={k_edge}, core passive from k={_first_passive(core, k_edge)}")
    assert _first_passive(core, k_edge) <= k_edge + 2


def test_authority_pothole_short_passive_window_core_and_golden_model():
    """authority on the 10 m/s tuning pothole: the wheel cue passes its roughness gate on the level
    lead-in, the core and the golden model on the ECU's path go passive on the same period (within
    2 of the edge) and back to active on the same period, at most step_dwell_s after it (not the
    whole dwell; earlier with the tyre's re-contact), and both ride below the passive car (docs/control-law.md, "Authority: a gated wheel
    cue and a short passive window")."""
    p = load_params("authority")
    cfg = design.controller_config(p)
    road = from_spec("pothole:0.04:0.5:10:3:0.5")
    k_edge = int(round(event_start(road) / road.dt))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        core = closed_loop(p, road, "tdc_core", cfg, controller=make_controller("tdc", cfg, "authority"))
        pas = closed_loop(p, road, "passive")
        q = int(round(FxCore("authority", "tdc").qual_s / road.dt))
        gold = closed_loop(p, road, "ecu_path", cfg, controller=_QualifiedPath(
            FixedLqgController(dict(cfg, mode="tdc"), estimator_design(p), p), q))
    k_off = _first_passive(core, k_edge)
    assert k_off == _first_passive(gold, k_edge) <= k_edge + 2
    back = lambda r: k_off + int(np.argmax(r["strut_active"][k_off:]))
    assert back(core) == back(gold) <= k_off + cfg["sched_step_dwell_periods"]
    rms = lambda r: float(np.sqrt(np.mean(r["accel"] ** 2)))
    assert abs(rms(core) - rms(gold)) <= 5e-4 * rms(pas)
    assert rms(core) < rms(pas)
