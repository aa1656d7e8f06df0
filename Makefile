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
# A parameter set is a file plant_sim/params/<set>.toml; any other PARAMS= stops make in one line.
PARAM_SETS := $(sort $(basename $(notdir $(wildcard $(ROOT)/plant_sim/params/*.toml))))
ifneq ($(words $(PARAMS)) $(filter $(PARAMS),$(PARAM_SETS)),1 $(PARAMS))
$(error PARAMS=$(PARAMS) is not a parameter set; valid: $(PARAM_SETS))
endif
# The plant's matrices are tiny: BLAS threads only cost CPU on a 2-core machine.
export OPENBLAS_NUM_THREADS := 1

.PHONY: help setup test clean
# One line per target users run; `make help` prints exactly this table
# (tests/python/test_console.py: every .PHONY target of Makefile and mk/*.mk is in it).
define HELP
main jobs
  make hil            lockstep HIL drive over vcan (microVM when the kernel has no vcan) -> build/hil/latest
  make test           every test in the project (runs make setup first)
  make sim            offline closed loop: passive, ideal LQR, open loop, TDC, table + plots (PARAMS=$(subst $(eval) ,|,$(PARAM_SETS)), ROAD=<spec>)
  make sizing         sizing check before the drive: flow / force demand vs the actuator, expected saturation (PARAMS, ROAD=iso8608:C:20:10:1)
  make firmware       flash-ready STM32F446RE image, size / stack / no-FPU reports (PARAMS, MCU_LOCKSTEP=1, MCU_SYNC=0)
  make flash          write the image to a Nucleo-F446RE: st-flash (stlink-tools), FLASHER=openocd; refuses a wrong image or chip
HIL
  make hil-faults     the HIL drive with every fault kind injected
  make hil-rt         real-time check: a 10 s lockstep recording replayed at 1 kHz by a C frame source into the real-time ECU (HIL_RT_ARGS="--speed 1.25 --gap 500:20 --stop-at MS --rt-prio 50")
  make hil-trace      decode build/hil/latest/trace.log (or TRACE=file): table, bus load, latency
  make hil-replay     replay a lockstep run (TRACE=file, default build/hil/latest/trace.log) into a fresh virtual ECU: every answer bit for bit, drops counted
  make hil-bench      lockstep speed and real-time figures (benchmark, not a test; leaves build/hil/latest alone)
  make test-hil       fuzzing, then the HIL tests over vcan (microVM when needed)
  make test-hil-safe  the safe-state HIL drives alone (low_leak, authority; HIL_PYTEST_ARGS= narrows make test-hil)
  make test-vecu-frame  the virtual ECU's CAN error-report path on the host (cmocka; vcan raises none)
  make hil-fuzz       libFuzzer + safety oracles on the frame-receive path (HIL_FUZZ_RUNS=1000000)
  make hil-vecu       build the virtual ECU alone;  make hil-kernel  fetch the microVM's kernel alone
evaluation and checks
  make report         robustness evaluation, full form -> build/report (FORM=large: the 10,080-case certification form -> build/report-large; resumable)
  make report-docs    copy the numbers of build/report into README.md and docs/evaluation.md
  make report-ci      the short form with its assertions (part of make test)
  make bench          every performance figure, measured side by side in one run;  make bench-all  the same
  make bench-step     the firmware control-step benchmark alone (callgrind)
  make misra          MISRA C:2012 on core + generated code;  make test-misra  the check rejects known violations
  make coverage       line coverage of firmware/core (>= 95 %)
  make misra-mcu      MISRA C:2012 on the STM32 port
  make pil            the core on an emulated Cortex-M4, bit-identical to the host build, cycle counts
  make boot-smoke     the flash image booted on qemu (STM32F4) down to its safe state
  make mcu-unit       the STM32 drivers' logic on fake registers
  make fxcore-lib     the core as a shared library for Python (FXCORE_SET=<set>)
  make generated      the DBC's C code in firmware/generated (cantools)
tests
  make test-python    pytest tests/python
  make typecheck      mypy over plant_sim (pyproject.toml [tool.mypy]; in make test)
  make test-firmware  cmocka suites, strict and sanitized;  make test-vectors  golden vectors
  make test-mcu       firmware + pil + misra-mcu + boot-smoke + mcu-unit
housekeeping
  make setup          Debian packages and the pinned Python environment (.venv), idempotent
  make clean          remove build/ and the generated firmware sources;  make mcu-clean  the MCU build alone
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
