# firmware rules: the portable core (firmware/core), generated code (firmware/generated) and its
# checks. Variables below are reused by mk/mcu.mk and mk/hil.mk:
#   CORE_SRCS  core C sources           GEN_SRCS  generated C sources (cantools, plant_sim.bus.cgen)
#   CORE_INC   -I flags for core + generated headers      GEN_HDRS  generated headers (order-only prerequisite)
#   FW_WARN    the strict warning set every C build of the core uses
#   FW_GEN     firmware/generated       CTL_CONFIG  firmware/generated/ctl_config.h (PARAMS set)
#   EST_CONFIG firmware/generated/est_config.h (the estimator's gains, PARAMS set)
#   RX_POLICY  firmware/generated/rx_policy.h (rx.c's timeout and E2E policy, every set)
#   SENS_CONFIG firmware/generated/sens_config.h (the sensor monitor's thresholds, PARAMS set)
# Targets: generated  test-firmware  test-vectors  misra  coverage  bench-step
.PHONY: generated test-firmware test-vectors misra test-misra coverage bench-step

FW_CORE    := firmware/core
FW_GEN     := firmware/generated
CORE_SRCS  := $(wildcard $(FW_CORE)/*.c)
CORE_HDRS  := $(wildcard $(FW_CORE)/*.h)
GEN_SRCS   := $(FW_GEN)/suspension.c $(FW_GEN)/suspension_flags.c $(FW_GEN)/suspension_plausibility.c
CTL_CONFIG := $(FW_GEN)/ctl_config.h
EST_CONFIG := $(FW_GEN)/est_config.h
RX_POLICY  := $(FW_GEN)/rx_policy.h
SENS_CONFIG := $(FW_GEN)/sens_config.h
GEN_HDRS   := $(FW_GEN)/suspension.h $(FW_GEN)/suspension_flags.h $(FW_GEN)/suspension_plausibility.h \
              $(CTL_CONFIG) $(EST_CONFIG) $(RX_POLICY) $(SENS_CONFIG)
CORE_INC   := -I$(FW_CORE) -I$(FW_GEN)
FW_WARN    := -std=c11 -Wall -Wextra -Wconversion -Wsign-conversion -Wshadow -Wstrict-prototypes \
              -Wmissing-prototypes -Wundef -Wcast-qual -Wdouble-promotion -Wfloat-equal -Werror
FW_CC      ?= gcc
FW_BUILD   := $(BUILD)/fw
CANTOOLS   := $(VENV)/bin/cantools
# the parameter sets and the strut sensor parts every set shares
PARAM_FILES := $(wildcard plant_sim/params/*.toml) $(wildcard plant_sim/params/parts/*.toml)
# (header.py writes the sensor monitor's thresholds into CTL_CONFIG_INIT too: sens_monitor.py)
CTL_DEPS   := plant_sim/control/header.py plant_sim/control/design.py plant_sim/control/supervisor.py \
              plant_sim/control/sens_monitor.py $(wildcard plant_sim/control/tuning/*.toml) $(PARAM_FILES)
EST_DEPS   := plant_sim/control/est_header.py plant_sim/control/estimator.py plant_sim/physics/sensors.py \
              plant_sim/physics/quarter_car.py $(wildcard plant_sim/control/tuning/*.toml) $(PARAM_FILES)
SENS_DEPS  := plant_sim/control/sens_monitor.py plant_sim/physics/sensors.py plant_sim/control/tuning/sensor_monitor.toml \
              $(PARAM_FILES)

TEST_TARGETS += test-firmware test-vectors misra test-misra coverage

# ---- generated code -------------------------------------------------------------------------
$(FW_GEN)/suspension.c $(FW_GEN)/suspension.h &: dbc/suspension.dbc | $(SETUP_STAMP)
	$(CANTOOLS) generate_c_source --no-floating-point-numbers -o $(FW_GEN) $<

# the fault word of ECU_Status and the RX plausibility checks (what cantools does not emit)
$(FW_GEN)/suspension_flags.c $(FW_GEN)/suspension_flags.h $(FW_GEN)/suspension_plausibility.c $(FW_GEN)/suspension_plausibility.h &: dbc/suspension.dbc plant_sim/bus/cgen.py plant_sim/bus/flags.py | $(SETUP_STAMP)
	$(PY) -m plant_sim.bus.cgen --dbc $< --out $(FW_GEN)

$(CTL_CONFIG): $(CTL_DEPS) | $(SETUP_STAMP)
	$(PY) -m plant_sim.control.design --params $(PARAMS) --header $@

# the estimator's gains (firmware/core/est.h's est_config_t) from plant_sim.control.estimator
$(EST_CONFIG): $(EST_DEPS) | $(SETUP_STAMP)
	$(PY) -m plant_sim.control.est_header --params $(PARAMS) --header $@

$(RX_POLICY): plant_sim/control/supervisor.py plant_sim/control/tuning/supervisor.toml | $(SETUP_STAMP)
	$(PY) -m plant_sim.control.supervisor --header $@

# the sensor monitor's thresholds (firmware/core/sens.h's sens_config_t) from [strut_sensors]
$(SENS_CONFIG): $(SENS_DEPS) | $(SETUP_STAMP)
	$(PY) -m plant_sim.control.sens_monitor --params $(PARAMS) --header $@

generated: $(GEN_SRCS) $(GEN_HDRS)

# ---- cmocka unit tests (strict warnings; then ASan+UBSan) ------------------------------------
FW_TESTS     := $(basename $(notdir $(wildcard tests/firmware/test_*.c)))
FW_TEST_LIBS := -lcmocka
FW_TEST_INC  := $(CORE_INC) -Itests/firmware

define fw_test_build
$(FW_BUILD)/$(1)/%: tests/firmware/%.c $(CORE_SRCS) $(CORE_HDRS) tests/firmware/fw_test.h $(GEN_SRCS) $(GEN_HDRS)
	@mkdir -p $$(@D)
	$(FW_CC) $(FW_WARN) $(2) $(FW_TEST_INC) -o $$@ $$< $(CORE_SRCS) $(GEN_SRCS) $(FW_TEST_LIBS) -lm
endef
$(eval $(call fw_test_build,strict,-O2 -g))
# the sanitizer flags through a variable: a comma written inside $(call ...) splits the argument
# (the asan build got -fsanitize=address alone, no UBSan, before)
FW_SAN_FLAGS := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all
$(eval $(call fw_test_build,asan,$(FW_SAN_FLAGS)))
$(eval $(call fw_test_build,cov,-O0 -g --coverage))

test-firmware: $(addprefix $(FW_BUILD)/strict/,$(FW_TESTS)) $(addprefix $(FW_BUILD)/asan/,$(FW_TESTS))
	@# no floating point in the core: with -mgeneral-regs-only any float/double use is a compile error
	@mkdir -p $(FW_BUILD)/nofloat
	@set -e; for f in $(CORE_SRCS) $(GEN_SRCS); do \
	  gcc $(FW_WARN) -O2 -mgeneral-regs-only $(CORE_INC) -c $$f -o $(FW_BUILD)/nofloat/$$(basename $$f .c).o; done
	@echo 'double f(double x) { return x * 2.0; }' > $(FW_BUILD)/nofloat/probe.c
	@if gcc -O2 -mgeneral-regs-only -c $(FW_BUILD)/nofloat/probe.c -o $(FW_BUILD)/nofloat/probe.o 2>/dev/null; then \
	  echo "test-firmware: -mgeneral-regs-only does not reject floating point"; exit 1; fi
	@echo "test-firmware: firmware/core + generated compile with -mgeneral-regs-only (no floating point; a float probe is rejected)"
	@set -e; for t in $(FW_TESTS); do \
	  echo "== $$t (strict -O2)"; $(FW_BUILD)/strict/$$t; \
	  echo "== $$t (asan+ubsan)"; ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1 $(FW_BUILD)/asan/$$t; \
	done
	@echo "test-firmware: $(words $(FW_TESTS)) cmocka suites passed, strict and sanitized"

# ---- golden vectors ---------------------------------------------------------------------------
test-vectors: $(GEN_SRCS) $(GEN_HDRS) | $(SETUP_STAMP)
	$(PY) tests/firmware/run_vectors.py --build $(FW_BUILD)/vectors --cc $(FW_CC)
	$(PY) -m pytest -q -p no:cacheprovider tests/firmware/test_cheader.py tests/python/test_est_golden.py \
	  tests/python/test_sens_monitor.py

# ---- MISRA C:2012 (cppcheck misra addon) -----------------------------------------------------
MISRA_PY   := $(firstword $(wildcard /usr/share/cppcheck/addons/misra.py /usr/lib/x86_64-linux-gnu/cppcheck/addons/misra.py))
MISRA_SUPP := firmware/misra/suppressions.txt
# 32-bit int like the Cortex-M target; no --inline-suppr: every deviation sits in MISRA_SUPP.
MISRA_RUN   = cppcheck --quiet --error-exitcode=1 --std=c11 --language=c --platform=unix32 \
              --addon=$(FW_BUILD)/misra/misra.json --suppressions-list=$(MISRA_SUPP) \
              $(CORE_INC) --cppcheck-build-dir=$(FW_BUILD)/misra/$(1) \
              --template='{file}:{line}: {severity}: {id}: {message}'

# The addon's rule texts are copyrighted and not shipped: findings print the rule number only.
$(FW_BUILD)/misra/misra.json: mk/firmware.mk
	@mkdir -p $(@D)
	@echo '{"script": "$(MISRA_PY)"}' > $@

# cppcheck's exit code misses some addon findings (rule 2.5 comes with exit code 0): the gate is
# "no finding printed". $(1): build subdirectory, $(2): options and files.
MISRA_CORE_OPTS := --enable=warning,style,portability
misra_gate = $(call MISRA_RUN,$(1)) $(2) > $(FW_BUILD)/misra/$(1).log 2>&1; rc=$$?; \
  cat $(FW_BUILD)/misra/$(1).log; [ $$rc -eq 0 ] && ! grep -q ': misra-c2012-' $(FW_BUILD)/misra/$(1).log

misra: $(GEN_SRCS) $(GEN_HDRS) $(FW_BUILD)/misra/misra.json
	@test -n "$(MISRA_PY)" || { echo "misra: misra.py not found (cppcheck addons)"; exit 1; }
	@mkdir -p $(FW_BUILD)/misra/core $(FW_BUILD)/misra/gen
	@$(call misra_gate,core,$(MISRA_CORE_OPTS) $(CORE_SRCS)) || { echo "misra: findings in firmware/core"; exit 1; }
	@$(call misra_gate,gen,$(GEN_SRCS)) || { echo "misra: findings in firmware/generated"; exit 1; }
	@echo "misra: 0 unsuppressed findings in firmware/core and firmware/generated (deviations: firmware/misra/deviations.md)"

# The check must be able to fail: a file with known violations has to produce findings, and one
# whose only finding cppcheck reports with exit code 0 (an unused macro) must fail the gate too.
test-misra: $(FW_BUILD)/misra/misra.json
	@mkdir -p $(FW_BUILD)/misra/neg $(FW_BUILD)/misra/neg25
	@if ($(call misra_gate,neg,tests/firmware/misra/violation.c)) > /dev/null; then \
	  echo "test-misra: FAILED, the gate accepted a file with known violations"; exit 1; fi
	@grep -q 'misra-c2012-15.5\|misra-c2012-17.7\|misra-c2012-10.4' $(FW_BUILD)/misra/neg.log || \
	  { cat $(FW_BUILD)/misra/neg.log; echo "test-misra: expected rule not reported"; exit 1; }
	@if ($(call misra_gate,neg25,tests/firmware/misra/unused_macro.c)) > /dev/null; then \
	  echo "test-misra: FAILED, the gate accepted an unused macro (2.5)"; exit 1; fi
	@echo "test-misra: the MISRA gate rejects tests/firmware/misra/violation.c ($$(grep -c misra-c2012 $(FW_BUILD)/misra/neg.log) findings) and unused_macro.c (rule 2.5, reported with exit code 0)"

# ---- coverage -----------------------------------------------------------------------------------
coverage: $(addprefix $(FW_BUILD)/cov/,$(FW_TESTS))
	@find $(FW_BUILD)/cov -name '*.gcda' -delete
	@set -e; for t in $(FW_TESTS); do (cd $(FW_BUILD)/cov && ./$$t > /dev/null); done
	gcovr --root $(ROOT) --filter '$(FW_CORE)/' --object-directory $(FW_BUILD)/cov \
	  --fail-under-line 95 --print-summary --txt $(FW_BUILD)/cov/coverage.txt $(FW_BUILD)/cov
	@cat $(FW_BUILD)/cov/coverage.txt

# ---- benchmark (not a test) -----------------------------------------------------------------------
# The step benchmark alone, in full; `make bench` (mk/report.mk) includes its figures.
bench-step: $(GEN_SRCS) $(GEN_HDRS) | $(SETUP_STAMP)
	bash scripts/bench_step.sh
