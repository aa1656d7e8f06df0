"""Robustness and evaluation of the force loops (issue 6), from the real firmware core.

Modules: loops (closed-loop drives: TDC and open loop on the fixed-point core via plant_sim.control.fxcore,
PI via plant_sim.control.pi_loop), uncertainty (Monte Carlo cases, stability prediction), wk (ISO 2631-1 Wk
weighting), run (`make report`), report (figures, Markdown), bench (`make bench-all`).
See docs/evaluation.md.
"""
