"""Quarter-car active suspension plant simulator, CAN codec and (design/golden/sim) tooling.

Plant-side API (docs/architecture.md): load_params, linear_model, linearised, Plant, roads, Sensors,
Codec / crc8_j1850.
"""
from .params import Params, ParamsError, load_params
from .quarter_car import linear_model
from .actuator import linearised
from .plant import Plant
from .roads import Road, from_spec
from .sensors import Measurement, Sensors
from .bus import BusError, Codec, crc8_j1850

__all__ = [
    "Params", "ParamsError", "load_params", "linear_model", "linearised", "Plant", "Road",
    "from_spec", "Measurement", "Sensors", "BusError", "Codec", "crc8_j1850",
]
