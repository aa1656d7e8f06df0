"""Offline closed loop (`python -m plant_sim.sim`), its metrics and plots."""
