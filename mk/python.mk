# Python half: plant simulator, LQR design, golden model, offline closed loop.
.PHONY: sim test-python
TEST_TARGETS += test-python

sim: $(SETUP_STAMP)
	$(PY) -m plant_sim.sim --params $(PARAMS) --out $(BUILD)/sim

test-python: $(SETUP_STAMP)
	$(PY) -m pytest -q tests/python
