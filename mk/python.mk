# Python half: plant simulator, LQR design, golden model, offline closed loop.
.PHONY: sim sizing test-python typecheck
TEST_TARGETS += test-python typecheck

# ROAD=<spec> (plant_sim.physics.roads.from_spec) replaces the default class C drive
sim: $(SETUP_STAMP)
	$(PY) -m plant_sim.sim --params $(PARAMS) --out $(BUILD)/sim $(if $(ROAD),--road $(ROAD))

# test_eval_report.py asserts on results that report-ci (mk/report.mk) writes first; it runs there.
test-python: $(SETUP_STAMP)
	$(PY) -m pytest -q tests/python --ignore=tests/python/test_eval_report.py

# Sizing check before the drive: can PARAMS's actuator deliver the LQR on ROAD (ISO 8608)?
ROAD ?= iso8608:C:20:10:1
sizing: $(SETUP_STAMP)
	$(PY) -m plant_sim.control.sizing --params $(PARAMS) --road $(ROAD)

# The type checker over plant_sim (pyproject.toml [tool.mypy]).
typecheck: $(SETUP_STAMP)
	$(PY) -m mypy plant_sim
