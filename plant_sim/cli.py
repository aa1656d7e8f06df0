"""`plant-sim`: one console command, one subcommand per job (as `cantools decode`, `cantools plot`).

Each subcommand is the `main(argv)` of its own module; this file only maps names to modules. The
module is imported when its subcommand runs, so `plant-sim --help` does not load scipy, cantools
and matplotlib (import by table, not a hidden cycle).
"""
from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

# subcommand -> (module whose main(argv) runs it, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("plant_sim.sim.closed_loop", "offline closed loop: passive, ideal LQR, open loop, TDC (make sim)"),
    "design": ("plant_sim.control.design", "LQR gains and controller config; --header writes ctl_config.h"),
    "sizing": ("plant_sim.control.sizing", "sizing check before the drive: can the actuator deliver on this road (make sizing)"),
    "weights": ("plant_sim.control.weight_study", "the ideal LQR's accel / tyre pair on untuned roads, the weight front"),
    "vectors": ("plant_sim.control.vectors", "golden vectors: write or --check"),
    "pi": ("plant_sim.evaluation.pi_tuning", "tune the PI comparison force loop"),
    "rig": ("plant_sim.hil.rig", "HIL drive over a CAN bus, or --analyse a run (make hil)"),
    "node": ("plant_sim.hil.node", "the plant node alone on a CAN interface"),
    "replay": ("plant_sim.hil.lockstep_replay", "replay a lockstep run into a fresh virtual ECU, every answer bit for bit (make hil-replay)"),
    "trace": ("plant_sim.bus.trace_cli", "decode a trace (.log/.asc/.blf): table, bus load, latency; --export (make hil-trace)"),
    "report": ("plant_sim.evaluation.run", "robustness evaluation (make report)"),
    "bench": ("plant_sim.evaluation.bench", "every performance figure side by side (make bench-all)"),
}


def usage() -> str:
    width = max(len(n) for n in SUBCOMMANDS)
    rows = "\n".join(f"  {n:<{width}}  {h}" for n, (_, h) in SUBCOMMANDS.items())
    return f"usage: plant-sim <command> [options]   (plant-sim <command> --help)\n\ncommands:\n{rows}"


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(usage())
        return 0
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(f"plant-sim: error: unknown command {name!r}; commands: {', '.join(SUBCOMMANDS)}",
              file=sys.stderr)
        return 2
    module = importlib.import_module(SUBCOMMANDS[name][0])
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
