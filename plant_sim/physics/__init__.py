"""Physics: parameter sets, the quarter car, the electro-hydraulic actuator, the plant, roads, sensors.
May touch numpy/scipy and the parameter files; knows nothing of the bus or the controller."""
