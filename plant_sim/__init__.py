"""Quarter-car active suspension plant simulator, CAN codec and (design/golden/sim) tooling.

Plant-side API (docs/architecture.md): load_params, linear_model, linearised, Plant, roads, Sensors,
Codec / crc8_j1850.
"""
from plant_sim.physics.params import Params, ParamsError, load_params
from plant_sim.physics.quarter_car import linear_model
from plant_sim.physics.actuator import linearised
from plant_sim.physics.plant import Plant
from plant_sim.physics.roads import Road, from_spec
from plant_sim.physics.sensors import Measurement, Sensors
from plant_sim.bus.codec import BusError, Codec, crc8_j1850

__all__ = [
    "Params", "ParamsError", "load_params", "linear_model", "linearised", "Plant", "Road",
    "from_spec", "Measurement", "Sensors", "BusError", "Codec", "crc8_j1850",
]
