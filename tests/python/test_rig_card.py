"""The HIL rig's ride-first card (plant_sim.hil.rig.scorecard_of, what `make hil` prints) gives the
verdict `make sim` gives (plant_sim.sim.closed_loop.summary) for the same set, road and ride,
"passive" included: the rig passes the drive's road to the one scorecard."""
from __future__ import annotations

from typing import Any

import pytest

from plant_sim.control import design, sizing
from plant_sim.hil import rig
from plant_sim.physics import roads
from plant_sim.physics.params import load_params
from plant_sim.sim import closed_loop as sim
from plant_sim.sim import scorecard

ON_LIST = "iso8608:C:20:10:1"        # make hil's road (tuning seed 1), on seed's passive list
OFF_LIST = "iso8608:B:20:10:1"       # an active law beats passive here on a tuning seed


def _ride(accel: float, tyre: float, **kw: Any) -> dict[str, Any]:
    return dict(rms_sprung_accel=accel, rms_wk_accel=0.6 * accel, rms_tire_deflection=tyre,
                rms_susp_travel=9e-3, **kw)


def _hil_runs(pset: str, road: str, passive_share: float) -> dict[str, dict[str, Any]]:
    """A HIL run's metrics as rig.analyse keys them: the bus run a little above the passive car
    (half the open bypass's residual on this road, tyre -0.1 %), ridden on the passive path."""
    bound = sizing.check(load_params(pset), road)["passive_path"]["accel_change"]
    assert 0.0 < bound < 0.01
    pas = _ride(3.25, 3.3e-3)
    bus = _ride(3.25 * (1.0 + 0.5 * bound), 3.3e-3 * 0.999, strut_passive_share=passive_share)
    return {"hil": bus, "passive": pas, "tdc_offline": dict(bus), "lqr_ideal_offline": _ride(2.75, 3.6e-3)}


def _sim_word(pset: str, road: str, runs: dict[str, dict[str, Any]]) -> str:
    """make sim's outcome word for the same ride (closed_loop.summary's card)."""
    mets = {"passive": runs["passive"], "tdc": runs["hil"], "lqr_ideal": runs["lqr_ideal_offline"]}
    p = load_params(pset)
    card = sim.summary(pset, roads.from_spec(road), design.controller_config(p), mets)["scorecard"]
    return scorecard.verdict_word(card["outcome"])


@pytest.mark.parametrize("pset, road, share, word", [
    ("seed", ON_LIST, 0.995, "passive"),          # make hil's default drive
    ("seed", OFF_LIST, 0.995, "NOT met"),         # off the passive list: no excuse
    ("seed", ON_LIST, 0.90, "NOT met"),           # on the list but ridden actively 10 %
    ("low_leak", "iso8608:D:20:10:1", 0.995, "passive"),
    ("low_leak", "iso8608:B:20:10:1", 0.995, "NOT met"),
])
def test_rig_card_gives_make_sims_word(pset: str, road: str, share: float, word: str) -> None:
    runs = _hil_runs(pset, road, share)
    card = rig.scorecard_of(pset, runs, "tdc", road)
    assert scorecard.verdict_word(card["outcome"]) == word == _sim_word(pset, road, runs)
    assert card["outcome"]["text"].startswith(f"RIDE OUTCOME [{pset}]: {word} <- tdc {word}")
    printed = scorecard.format_card(card, where="HIL").splitlines()[0]
    assert printed.startswith(f"RIDE OUTCOME HIL [{pset}]: {word}")


def test_rig_card_without_a_road_cannot_say_passive() -> None:
    """The bug this guards: no road, so a passive-path ride on a passive road read NOT met."""
    runs = _hil_runs("seed", ON_LIST, 0.995)
    assert scorecard.verdict_word(rig.scorecard_of("seed", runs, "tdc", None)["outcome"]) == "NOT met"
