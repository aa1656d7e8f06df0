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
help:
	@sed -n '2,6p' Makefile | sed 's/^# *//'

# Idempotent: re-runs when the setup script or the pins change.
$(SETUP_STAMP): scripts/setup.sh requirements.txt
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
