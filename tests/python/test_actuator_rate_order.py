"""Issue 14: a PLANT_Actuator sender at 1/3 rate (the bus test's `slow` attack) de-tunes the TDC before
its E2E error. Which should the supervisor report first, and does the ride reach the safe state
within the bounds either way? The whole HIL loop on the host, deterministic: the plant node on
python-can's virtual bus against the fixed-point core (test_node_virtual.LockstepPort), the core's
state and fault word read after every step.

The decision (docs/firmware-core.md "E2E policy", the oscillation monitor): the order is right.
The force loop runs on the newest actuator sample; held for 2 of 3 periods it oscillates, and the
oscillation monitor is the fastest protection: it halves the TDC feedback at +59 ms. The
E2E rate share must not trip that fast (frames bunched by jitter, the campaign's 50 % loss for
100 ms are tolerated), so it names the input (ACT_E2E) at 119 steps, within its bound, and the
supervisor goes to 0 V and recovers within the E2E bounds. Where E2E does not trip at all (every
2nd actuator frame lost for 100 ms, tolerated by design) the seed loop still de-tunes. Both levels
are learnt on faulty inputs (frame-rate events, lost samples): provisional, never reported as
DETUNED (the actuator is not blamed), and dropped once the inputs have been clean for the
monitor's memory (ecu.h, ecu_monitor_config_t): the TDC runs at full gain again."""
from __future__ import annotations

import os

import can
import numpy as np
import pytest

from plant_sim.bus.codec import Codec
from plant_sim.bus.flags import FLAG, word
from plant_sim.bus.trace import ID_STATUS
from plant_sim.control.fxcore import FxCore
from plant_sim.control.design import load_controller
from plant_sim.hil import node as nodemod
from plant_sim.hil import bounds, rig
from plant_sim.physics import roads

from test_node_virtual import LockstepPort

ROAD = "iso8608:B:10:2:1"
T0_MS = 500             # fault start (the core is ACTIVE from k = 20)


class RecordingPort(LockstepPort):
    """LockstepPort that records (k, state, fault word so far) after every step, (k, fault
    word) of every ECU_Status it sends (the word is cleared with each status) and the monitor's
    applied level after every step (detune[k])."""

    def __init__(self, bus: can.BusABC, core: FxCore) -> None:
        super().__init__(bus, core)
        self.log: list[tuple[int, str, int]] = []
        self.status: list[tuple[int, int]] = []
        self.detune: dict[int, int] = {}
        self.codec = Codec()

    def on_step(self, k: int, txs: list[can.Message]) -> None:
        for tx in txs:
            if tx.arbitration_id == ID_STATUS:
                self.status.append((k, word(self.codec.decode(tx))))
        self.log.append((k, self.core.state, self.core.fault_flags))
        self.detune[k] = self.core.detune


def _drive(params: str, fault: dict, duration_s: float):
    channel = f"rate-order-{os.getpid()}-{params}-{fault['kind']}"
    core = FxCore(params, mode="tdc")
    ecu_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    port = RecordingPort(ecu_bus, core)
    node = nodemod.PlantNode(params, roads.from_spec(ROAD), channel=channel, interface="virtual",
                             log=lambda s: None, progress_s=0.0, faults=[fault])
    port.start()
    try:
        res = node.run(duration=duration_s)
    finally:
        port.stop.set()
        port.join(5.0)
        ecu_bus.shutdown()
    return res, port.log, port.status, port.detune


def _first(log, name: str) -> int | None:
    return next((k - T0_MS for k, _, f in log if k >= T0_MS and f & FLAG[name]), None)


def _first_detune(detune: dict[int, int]) -> int | None:
    return next((k - T0_MS for k in sorted(detune) if k >= T0_MS and detune[k] > 0), None)


def _memory_periods() -> int:
    """The oscillation monitor's memory, 2^(filter_shift + 2) periods (ecu.h)."""
    return 4 << int(load_controller()["osc_shift"])


def _assert_level_dropped(log, detune: dict[int, int], end_ms: int) -> None:
    """The provisional level is gone once the loop has run a memory on clean inputs after the
    fault (the monitor counts the periods it runs, i.e. ACTIVE ones)."""
    active = [k for k, s, _ in log if k >= end_ms and s == "ACTIVE"]
    k_clean = active[_memory_periods()]
    assert all(detune[k] == 0 for k in active if k >= k_clean), (k_clean, max(detune.values()))


def test_slow_actuator_detunes_first_then_names_the_input_within_the_e2e_bounds():
    end_ms = T0_MS + 300
    res, log, status, detune = _drive("seed", dict(kind="slow", start=T0_MS / 1000,
                                                   end=end_ms / 1000, target="actuator", every=3), 1.3)
    det, e2e = _first_detune(detune), _first(log, "ACT_E2E")
    print(f"\nslow actuator 1/3: de-tuned (provisional) +{det} ms, ACT_E2E +{e2e} ms")
    # (bounds.BOUND_DETUNE_MS counts from an oscillation's onset; this one builds up from the
    # fault's start, so only the order and the E2E bound are asserted)
    assert det is not None and e2e is not None and det < e2e <= bounds.E2E_SHARE_MS
    # the input is named, the other row is not blamed
    assert not any(f & (FLAG["CHS_E2E"] | FLAG["CHS_TIMEOUT"]) for _, _, f in log)
    # the safe state within the E2E bounds: out of ACTIVE from the error on, FAILSAFE (0 V) within
    # the ramp, never ACTIVE again before the fault ends, ACTIVE again after it
    states = {k: s for k, s, _ in log}
    k_err = T0_MS + e2e
    assert states[k_err] != "ACTIVE"
    k_fs = next(k for k in range(k_err, end_ms) if states[k] == "FAILSAFE")
    assert k_fs - T0_MS <= bounds.BOUND_E2E_SHARE_ZERO_V_MS
    assert all(states[k] != "ACTIVE" for k in range(k_err, end_ms))
    k_back = next(k for k in range(end_ms, max(states)) if states[k] == "ACTIVE")
    assert k_back - end_ms <= bounds.BOUND_E2E_SHARE_RECOVER_MS
    assert np.all(res["rec"]["u"][k_fs + 1:end_ms] == 0.0)
    # the level learnt from the input fault is no actuator finding: no status blames the
    # actuator, and it is dropped after a memory of clean inputs
    assert not any(w & (FLAG["DETUNED"] | FLAG["OSC_PERSISTS"]) for _, w in status)
    _assert_level_dropped(log, detune, end_ms)


@pytest.mark.parametrize("params", ["seed", "low_leak", "authority"])
def test_tolerated_actuator_loss_makes_no_limit_cycle(params):
    """Every 2nd PLANT_Actuator lost for 100 ms (the fault campaign's drop, on the actuator row):
    E2E tolerates it by design and the ECU stays ACTIVE. On the full-state bus the force loop on
    the held samples went into a limit cycle on low_leak (sprung accel RMS per 10 ms up to 15.4
    m/s^2 from 0.81, until the monitor tripped); on the estimate (issue 17: the actuator frame
    carries only the chamber pressures, the estimator predicts the state through the gap) no set's
    10 ms RMS reaches 5x its level before the loss, the criterion that marked the limit cycle."""
    res, log, _, _ = _drive(params, dict(kind="drop", start=T0_MS / 1000, end=(T0_MS + 100) / 1000,
                                         target="actuator", every=2), 0.8)
    assert _first(log, "ACT_E2E") is None and all(s == "ACTIVE" for k, s, _ in log if k >= 20)
    acc = res["rec"]["accel"]
    rms = [float(np.sqrt(np.mean(acc[i:i + 10] ** 2))) for i in range(T0_MS, T0_MS + 100, 10)]
    before = float(np.sqrt(np.mean(acc[T0_MS - 200:T0_MS] ** 2)))
    print(f"\n{params}, every 2nd actuator frame lost: sprung accel RMS per 10 ms "
          f"{' '.join(f'{r:.1f}' for r in rms)} m/s^2 (before {before:.2f})")
    assert max(rms) < 5 * before


@pytest.mark.parametrize("params", ["seed", "low_leak", "authority"])
def test_tolerated_actuator_loss_detunes_seed_only_and_not_for_good(params):
    """... but on seed the monitor still de-tunes; low_leak and authority ride it out. The level
    is learnt on lost samples: provisional, so no ECU_Status blames the actuator (DETUNED), and
    the loop is back at full gain one monitor memory of clean inputs after the loss (before, it
    stayed DETUNED until restart)."""
    end_ms = T0_MS + 100
    _, log, status, detune = _drive(params, dict(kind="drop", start=T0_MS / 1000,
                                                 end=end_ms / 1000, target="actuator", every=2), 0.8)
    det = _first_detune(detune)
    print(f"\n{params}, every 2nd actuator frame lost: de-tuned (provisional) +{det} ms")
    assert (det is not None) == (params == "seed"), det
    assert not any(w & (FLAG["DETUNED"] | FLAG["OSC_PERSISTS"]) for _, w in status)
    _assert_level_dropped(log, detune, end_ms)
