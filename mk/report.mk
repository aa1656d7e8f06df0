# report rules: robustness and evaluation of the force loops, from the real firmware core.
#   make report      full evaluation (minutes, progress on stderr) -> build/report/{report.md,results.json,*.png}
#                    FORM=large: the certification form (10,080 cases; hours) -> build/report-large/
#                    runs on a Dask LocalCluster on every core, or on PLANT_SIM_SCHEDULER=tcp://host:8786;
#                    every finished job is kept in <out>/store, so a killed run resumes where it was
#   make report-docs rewrite the numbers blocks of docs/evaluation.md and README.md from build/report
#   make report-ci   short form (same code, fewer cases, shorter drives) + its assertions; in TEST_TARGETS
#   make bench-all   every issue's performance figure as ratios, measured side by side in one run
#                    (`make bench` is the same; `make bench-step` prints the firmware step alone)
#   make fxcore-lib FXCORE_SET=<set>   the core as a shared library for plant_sim/control/fxcore.py
# Reuses CORE_SRCS, CORE_HDRS, GEN_SRCS, CORE_INC, FW_WARN, FW_CC, FW_GEN from mk/firmware.mk.
.PHONY: report report-ci report-docs test-report bench-all bench fxcore-lib

FXCORE_DIR  := $(BUILD)/fxcore
FXCORE_SHIM := plant_sim/evaluation/fxcore_shim.c
FXCORE_SET  ?= $(PARAMS)
FORM        ?= full
REPORT_DIR  := $(BUILD)/report$(if $(filter-out full,$(FORM)),-$(FORM))
REPORT_ARGS ?=

TEST_TARGETS += report-ci

# The core's configuration is compiled in, so the library is built per parameter set:
# build/fxcore/<set>/ctl_config.h from the design tool, then core + generated + shim -> .so.
# A directory <set>--<tag> is a controller variant: its controller.toml (written there by
# plant_sim.evaluation before it asks for the build) replaces plant_sim/control/tuning/controller.toml.
$(FXCORE_DIR)/%/ctl_config.h: $(CTL_DEPS) | $(SETUP_STAMP)
	@mkdir -p $(@D)
	@ctl=$(@D)/controller.toml; extra=""; if [ -f $$ctl ]; then extra="--controller $$ctl"; fi; \
	  $(PY) -m plant_sim.control.design --params $(firstword $(subst --, ,$*)) $$extra --header $@

$(FXCORE_DIR)/%/libfxcore.so: $(FXCORE_DIR)/%/ctl_config.h $(FXCORE_SHIM) $(CORE_SRCS) $(CORE_HDRS) \
                              $(GEN_SRCS) $(FW_GEN)/suspension.h $(RX_POLICY)
	$(FW_CC) $(FW_WARN) -O2 -fPIC -shared -I$(@D) $(CORE_INC) -o $@ $(FXCORE_SHIM) $(CORE_SRCS) $(GEN_SRCS)

.PRECIOUS: $(FXCORE_DIR)/%/ctl_config.h

fxcore-lib: $(FXCORE_DIR)/$(FXCORE_SET)/libfxcore.so

report: $(GEN_SRCS) $(FW_GEN)/suspension.h | $(SETUP_STAMP)
	$(PY) -m plant_sim.evaluation --form $(FORM) --out $(REPORT_DIR) $(REPORT_ARGS)

# The numbers blocks of docs/evaluation.md and README.md, rewritten from build/report/results.json.
report-docs: | $(SETUP_STAMP)
	$(PY) -m plant_sim.evaluation --out $(REPORT_DIR) --rerender --doc docs/evaluation.md --doc README.md

report-ci: $(GEN_SRCS) $(FW_GEN)/suspension.h | $(SETUP_STAMP)
	$(PY) -m plant_sim.evaluation --ci --out $(BUILD)/report-ci
	EVAL_RESULTS=$(BUILD)/report-ci/results.json $(PY) -m pytest -q tests/python/test_eval*.py

bench-all: $(GEN_SRCS) $(FW_GEN)/suspension.h | $(SETUP_STAMP)
	$(PY) -m plant_sim.evaluation.bench $(BENCH_ARGS)

bench: bench-all
