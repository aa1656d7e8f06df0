# Active-suspension ECU: top-level entry points. Each area's rules live in mk/<area>.mk.
#   make hil       lockstep HIL drive over vcan (microVM fallback when the kernel has no vcan)
#   make sim       offline closed loop (passive / ideal LQR / open loop / TDC), table + plots
#   make test      every test in the project (sets up what it needs first)
#   make firmware  flash-ready Cortex-M image     make misra / coverage / bench  checks alone
SHELL := /bin/bash
.DEFAULT_GOAL := help
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
BUILD := $(ROOT)/build
VENV := $(ROOT)/.venv
PY := $(VENV)/bin/python
SETUP_STAMP := $(VENV)/.setup-done
PARAMS ?= seed
# The plant's matrices are tiny: BLAS threads only cost CPU on a 2-core machine.
export OPENBLAS_NUM_THREADS := 1

.PHONY: help setup test clean
# One line per entry point; `make help` prints exactly this table.
define HELP
main jobs
  make hil            lockstep HIL drive over vcan (microVM when the kernel has no vcan) -> build/hil/latest
  make test           every test in the project (runs make setup first)
  make sim            offline closed loop: passive, ideal LQR, open loop, TDC, table + plots (PARAMS=seed|low_leak|authority)
  make sizing         sizing check before the drive: flow / force demand vs the actuator, expected saturation (PARAMS, ROAD=iso8608:C:20:10:1)
  make firmware       flash-ready STM32F446RE image, size / stack / no-FPU reports
HIL
  make hil-faults     the HIL drive with every fault kind injected
  make hil-trace      decode build/hil/latest/trace.log (or TRACE=file): table, bus load, latency
  make hil-bench      lockstep speed and real-time figures (benchmark, not a test)
  make test-hil-safe  the safe-state HIL drives alone (low_leak, authority; HIL_PYTEST_ARGS= narrows make test-hil)
evaluation and checks
  make report         robustness evaluation, full form (FORM=large: 10,080-case certification form, resumable); make report-docs copies its numbers into README and docs
  make report-ci      the short form with its assertions (part of make test)
  make bench          every performance figure, measured side by side in one run
  make misra          MISRA C:2012 on core + generated code;  make coverage  line coverage of firmware/core
  make test-python | test-firmware | test-vectors | test-mcu | test-hil   one test group alone
housekeeping
  make setup          Debian packages and the pinned Python environment (.venv), idempotent
  make clean          remove build/ and the generated firmware sources
endef
export HELP
help:
	@echo "$$HELP"

# Idempotent: re-runs when the setup script or the pins change.
$(SETUP_STAMP): scripts/setup.sh requirements.txt pyproject.toml
	bash scripts/setup.sh
	touch $@
setup: $(SETUP_STAMP)

include mk/python.mk
include mk/firmware.mk
include mk/mcu.mk
include mk/hil.mk
include mk/report.mk

# TEST_TARGETS is extended by every mk/<area>.mk.
test: $(SETUP_STAMP) $(TEST_TARGETS)
	@echo "make test: all test groups passed ($(TEST_TARGETS))"

clean:
	rm -rf $(BUILD) firmware/generated/*.c firmware/generated/*.h
