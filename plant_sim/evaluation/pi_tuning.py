"""`plant-sim pi` / `python -m plant_sim.evaluation.pi_tuning --params seed`: the PI comparison loop's
tuning (plant_sim.control.pi_loop.tune) on the nominal plant, driven here in this process, printed
as JSON. `make report` runs the same tuning with its candidates on the cluster (run.pi_tuning).
"""
from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import Any

from plant_sim import console
from plant_sim.control import design
from plant_sim.control.pi_loop import tune
from plant_sim.physics.params import load_params
from plant_sim.physics.roads import from_spec
from . import loops

ROAD = "iso8608:C:20:3:11"     # the tuning road (seed 11: tuned on, never reported)


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim pi", description=__doc__.split("\n")[0])
    ap.add_argument("--params", default="seed")
    ap.add_argument("--grid", type=int, default=9)
    a = ap.parse_args(argv)
    try:
        p = load_params(a.params)
    except console.USER_ERRORS as e:
        return console.fail("plant-sim pi", e)
    road = from_spec(ROAD)

    def evaluate_many(cfg: dict[str, Any], cands: list[tuple[float, float]]) -> list[float]:
        return [loops.pi_tracking_error(p, road, cfg, kp, ki) for kp, ki in cands]

    res = tune(p, evaluate_many, config=design.controller_config(p), road_spec=ROAD, grid=a.grid)
    res["poles"] = [str(c) for c in res["poles"]]
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
