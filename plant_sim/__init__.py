"""Quarter-car active suspension: plant simulator, CAN codec, controller design and HIL rig.

Split by domain (docs/architecture.md): physics (parameters, quarter car, actuator, plant, roads,
sensors), bus (codec from the DBC, traces, flags), control (design, golden model, header, vectors,
PI loop, fxcore), sim (offline closed loop, metrics, plots), hil (plant node, rig), evaluation.
Console command: `plant-sim` (plant_sim/cli.py). Importing the package loads nothing heavy.
"""
