import sys

from plant_sim.sim.closed_loop import main

sys.exit(main())
