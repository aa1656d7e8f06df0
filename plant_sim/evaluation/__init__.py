"""Robustness and evaluation of the force loops, from the real firmware core.

Modules: loops (closed-loop drives: TDC and open loop on the fixed-point core via plant_sim.control.fxcore,
PI via plant_sim.control.pi_loop), uncertainty (Monte Carlo cases, stability prediction), run
(`make report`), report (figures, Markdown), bench (`make bench-all`). The ISO 2631-1 Wk weighting
is plant_sim.sim.wk and the ride-first scorecard plant_sim.sim.scorecard (shared with make sim, HIL).
See docs/evaluation.md.
"""
