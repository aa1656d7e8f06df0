"""Hardware-in-the-loop: the plant node on the bus and the rig that runs a drive."""
