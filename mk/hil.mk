# hil rules: virtual ECU (firmware/port/linux), vcan rig, microVM fallback, fuzzing, HIL tests.
#   make hil            default lockstep drive (class C, 20 m/s, 10 s, $(PARAMS)) -> build/hil/latest
#   make hil-faults     the same drive with every fault kind injected
#   make test-hil       fuzz the frame-receive path, then tests/hil (inside the microVM if needed)
#   make hil-bench      lockstep speed + real-time deadlines/latency (benchmark, not a test)
#   make hil-replay     replay a lockstep run (TRACE=, default the newest) into a fresh ECU, bit for bit
#   make hil-vecu       just build the virtual ECU        make hil-kernel  just fetch the VM kernel
# Where the host kernel has no vcan (CONFIG_CAN off) scripts/vm_run.sh boots Debian's stock kernel
# (fetched into build/vm, never /boot) under virtme-ng + qemu TCG and runs the command there.
.PHONY: hil hil-rt hil-faults hil-vecu hil-kernel hil-fuzz test-vecu-frame test-hil test-hil-safe hil-bench hil-trace hil-replay
TEST_TARGETS += test-vecu-frame test-hil
.SECONDARY: $(BUILD)/hil/gen/seed/ctl_config.h $(BUILD)/hil/gen/low_leak/ctl_config.h $(BUILD)/hil/gen/authority/ctl_config.h $(BUILD)/hil/gen/$(PARAMS)/ctl_config.h

HIL_BUILD  := $(BUILD)/hil
HIL_PORT   := firmware/port/linux
HIL_SRCS   := $(HIL_PORT)/vecu.c $(HIL_PORT)/vecu_frame.c $(HIL_PORT)/port_args.c
HIL_HDRS   := $(wildcard $(HIL_PORT)/*.h)
HIL_CC     ?= gcc
# The port is Linux/glibc code: the core's strict set minus -Wconversion noise from libc macros.
HIL_WARN   := $(filter-out -Wsign-conversion,$(FW_WARN))
HIL_ROAD   ?=
HIL_ROAD_ARG = $(if $(HIL_ROAD),--road $(HIL_ROAD))
HIL_ARGS   ?=
VM_RUN     := bash scripts/vm_run.sh
HIL_FUZZ_RUNS ?= 1000000

# Per parameter set: its own ctl_config.h (the design's header for that set) and vecu binary.
$(HIL_BUILD)/gen/%/ctl_config.h: $(CTL_DEPS) | $(SETUP_STAMP)
	@mkdir -p $(@D)
	$(PY) -m plant_sim.control.design --params $* --header $@

$(HIL_BUILD)/bin/%/vecu: $(HIL_SRCS) $(HIL_HDRS) $(CORE_SRCS) $(CORE_HDRS) $(GEN_SRCS) $(FW_GEN)/suspension.h $(RX_POLICY) $(HIL_BUILD)/gen/%/ctl_config.h
	@mkdir -p $(@D)
	$(HIL_CC) $(HIL_WARN) -O2 -g -I$(FW_CORE) -I$(HIL_BUILD)/gen/$* -I$(FW_GEN) -I$(HIL_PORT) \
	  -o $@ $(HIL_SRCS) $(CORE_SRCS) $(GEN_SRCS)

HIL_VECU := $(HIL_BUILD)/bin/$(PARAMS)/vecu
hil-vecu: $(HIL_VECU)

# The port's CAN error-report path on the host (vcan never raises a controller's report), cmocka
# with ASan+UBSan: kernel reports taken, forged ones not, the health moved as each says.
HIL_FRAME_TEST := $(HIL_BUILD)/test/test_vecu_frame
$(HIL_FRAME_TEST): tests/hil/test_vecu_frame.c $(HIL_PORT)/vecu_frame.c $(HIL_HDRS) $(CORE_HDRS) $(FW_GEN)/suspension.h
	@mkdir -p $(@D)
	$(HIL_CC) $(HIL_WARN) -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -I$(FW_CORE) -I$(FW_GEN) \
	  -I$(HIL_PORT) -o $@ $< $(HIL_PORT)/vecu_frame.c -lcmocka
test-vecu-frame: $(HIL_FRAME_TEST)
	$<

# The real-time check's 1 kHz frame source (plain Linux C, no core code): replays a recording.
HIL_SOURCE := $(HIL_BUILD)/bin/frame_source
$(HIL_SOURCE): $(HIL_PORT)/tools/frame_source.c $(HIL_PORT)/port_args.c $(HIL_PORT)/port_args.h
	@mkdir -p $(@D)
	$(HIL_CC) $(HIL_WARN) -O2 -g -I$(HIL_PORT) -o $@ $(HIL_PORT)/tools/frame_source.c $(HIL_PORT)/port_args.c

$(BUILD)/vm/kernel.path: scripts/vm_kernel.sh
	bash scripts/vm_kernel.sh

hil-kernel: $(BUILD)/vm/kernel.path

# The bus run happens where vcan is (natively or in the microVM); the analysis (offline reference,
# metrics, plots) runs on the host afterwards: float-heavy Python is ~50x slower under TCG.
# Each drive's arguments are checked on the host (rig --check-args) before the microVM boots: a
# bad road, duration or fault spec is a one-line error in a second, not after the boot.
HIL_CHECK = $(PY) -m plant_sim.hil.rig --check-args
hil: $(SETUP_STAMP) $(HIL_VECU)
	$(HIL_CHECK) --params $(PARAMS) $(HIL_ROAD_ARG) --vecu $(HIL_VECU) $(HIL_ARGS)
	$(VM_RUN) $(PY) -m plant_sim.hil.rig --params $(PARAMS) $(HIL_ROAD_ARG) --vecu $(HIL_VECU) --no-analysis $(HIL_ARGS)
	$(PY) -m plant_sim.hil.rig --analyse $(HIL_BUILD)/last-drive

HIL_FAULTS_ARGS = --duration 5.2 --faults "$$($(PY) tests/hil/scenarios.py)"
hil-faults: $(SETUP_STAMP) $(HIL_VECU)
	$(HIL_CHECK) --params $(PARAMS) $(HIL_ROAD_ARG) --vecu $(HIL_VECU) $(HIL_FAULTS_ARGS)
	$(VM_RUN) $(PY) -m plant_sim.hil.rig --params $(PARAMS) $(HIL_ROAD_ARG) --vecu $(HIL_VECU) --no-analysis \
	  --name faults $(HIL_FAULTS_ARGS)
	$(PY) -m plant_sim.hil.rig --analyse $(HIL_BUILD)/faults

# Real-time check without a 1 kHz Python plant: a 10 s lockstep recording replayed at 1 kHz by
# the C frame source into vecu --realtime (natively on a vcan host; else in the microVM).
HIL_RT_S ?= 10
hil-rt: $(SETUP_STAMP) $(HIL_VECU) $(HIL_SOURCE)
	$(HIL_CHECK) --params $(PARAMS) $(HIL_ROAD_ARG) --vecu $(HIL_VECU) --duration $(HIL_RT_S)
	$(VM_RUN) bash -c '$(PY) -m plant_sim.hil.rig --params $(PARAMS) $(HIL_ROAD_ARG) --vecu $(HIL_VECU) \
	  --no-analysis --duration $(HIL_RT_S) --name rt-recording && \
	  $(PY) -m plant_sim.hil.replay --recording $(HIL_BUILD)/rt-recording/trace.log --vecu $(HIL_VECU) \
	  --source $(HIL_SOURCE) --out $(HIL_BUILD)/rt-replay $(HIL_RT_ARGS)'

# Trace inspection of the newest run (or TRACE=path).
TRACE ?= $(HIL_BUILD)/latest/trace.log
hil-trace: $(SETUP_STAMP)
	$(PY) -m plant_sim.bus.trace_cli $(TRACE)

# Determinism: the run's plant and rig frames into a fresh virtual ECU, paced by its answers,
# every ECU frame compared bit for bit with the recording (plant_sim.hil.lockstep_replay).
hil-replay: $(SETUP_STAMP) $(HIL_VECU)
	$(VM_RUN) $(PY) -m plant_sim.hil.lockstep_replay $(TRACE)

# ---- libFuzzer on the frame-receive path (socket checks + ecu_receive + ecu_step) --------------
HIL_FUZZ := $(HIL_BUILD)/fuzz/fuzz_rx
$(HIL_FUZZ): tests/hil/fuzz_rx.c $(HIL_PORT)/vecu_frame.c $(HIL_HDRS) $(CORE_SRCS) $(CORE_HDRS) $(GEN_SRCS) $(FW_GEN)/suspension.h $(RX_POLICY) $(CTL_CONFIG)
	@mkdir -p $(@D)
	clang -g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	  -D_GNU_SOURCE -I$(FW_CORE) -I$(FW_GEN) -I$(HIL_PORT) -o $@ tests/hil/fuzz_rx.c $(HIL_PORT)/vecu_frame.c \
	  $(CORE_SRCS) $(GEN_SRCS)

hil-fuzz: $(HIL_FUZZ)
	@mkdir -p $(HIL_BUILD)/fuzz/corpus
	$(PY) tests/hil/fuzz_seeds.py $(HIL_BUILD)/fuzz/corpus
	set -o pipefail; cd $(HIL_BUILD)/fuzz && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
	  ./fuzz_rx -runs=$(HIL_FUZZ_RUNS) -max_len=4096 -print_final_stats=1 corpus 2>&1 | tail -8
	@echo "hil-fuzz: $(HIL_FUZZ_RUNS) libFuzzer inputs (ASan+UBSan) on the frame-receive path: no crash, no oracle finding"

# ---- tests: fuzz natively (no bus needed), then the bus tests in one VM boot --------------------
# The drives (tests/hil/scenarios.py): $(PARAMS) TDC, $(PARAMS) open loop, authority TDC, faults.
# Their offline references (closed loop, passive, ideal-force LQR) are computed here on the host, on
# the tests' road (scenarios.ROAD), and for the replayed make-hil drive on make hil's default road.
HIL_AUTH_VECU := $(HIL_BUILD)/bin/authority/vecu
HIL_SCEN := $(PY) -c 'import sys; sys.path.insert(0, "tests/hil"); import scenarios as s; print(
# Safe-state drives (tests/hil/test_safe_state.py): their sets' ECUs and offline references.
HIL_SAFE_SETS  := low_leak authority
HIL_SAFE_VECUS := $(foreach s,$(HIL_SAFE_SETS),$(HIL_BUILD)/bin/$(s)/vecu)
HIL_SAFE_OFFLINE = for s in $(HIL_SAFE_SETS); do $(PY) -m plant_sim.hil.rig --offline-only --params $$s \
	  --road $$($(HIL_SCEN)s.ROAD)') --duration $$($(HIL_SCEN)s.SAFE_STATE_DRIVE_S)'); done
# pytest arguments of the VM run (default: every HIL test); e.g. HIL_PYTEST_ARGS=tests/hil/test_safe_state.py
HIL_PYTEST_ARGS ?= tests/hil
test-hil: $(SETUP_STAMP) $(HIL_VECU) $(HIL_SOURCE) $(HIL_AUTH_VECU) $(HIL_SAFE_VECUS) hil-fuzz
	@t0=$$(date +%s); set -e; \
	$(HIL_SAFE_OFFLINE); \
	$(PY) -m plant_sim.hil.rig --offline-only --params $(PARAMS); \
	for d in $$($(HIL_SCEN)s.DRIVE_S, s.FAULT_DRIVE_S, s.ACTUATOR_DRIVE_S)'); do \
	  $(PY) -m plant_sim.hil.rig --offline-only --params $(PARAMS) --road $$($(HIL_SCEN)s.ROAD)') --duration $$d; done; \
	$(PY) -m plant_sim.hil.rig --offline-only --params $(PARAMS) --road $$($(HIL_SCEN)s.ROAD)') --mode open_loop \
	  --duration $$($(HIL_SCEN)s.OPEN_LOOP_DRIVE_S)'); \
	$(PY) -m plant_sim.hil.rig --offline-only --params $$($(HIL_SCEN)s.AUTHORITY_PARAMS)') --road $$($(HIL_SCEN)s.ROAD)') \
	  --duration $$($(HIL_SCEN)s.AUTHORITY_DRIVE_S)'); \
	set +e; HIL_VECU=$(HIL_VECU) $(VM_RUN) $(PY) -m pytest -q -s -p no:cacheprovider --color=no $(HIL_PYTEST_ARGS); rc=$$?; \
	echo "test-hil: HIL tests wall time $$(( $$(date +%s) - t0 )) s (offline references, VM boot and all drives)"; exit $$rc

# The safe-state drives alone (no fuzzing, one VM boot, two drives): the safe state on the real bus.
test-hil-safe: $(SETUP_STAMP) $(HIL_SAFE_VECUS)
	@t0=$$(date +%s); set -e; $(HIL_SAFE_OFFLINE); \
	set +e; $(VM_RUN) $(PY) -m pytest -q -s -p no:cacheprovider --color=no tests/hil/test_safe_state.py; rc=$$?; \
	echo "test-hil-safe: wall time $$(( $$(date +%s) - t0 )) s (offline references, VM boot, 2 drives)"; exit $$rc

# ---- benchmarks (not tests) --------------------------------------------------------------------
# HIL_BENCH_ARGS="--baseline REV --pairs 3": lockstep speed against revision REV, side by side
HIL_BENCH_ARGS ?=
hil-bench: $(SETUP_STAMP) $(HIL_VECU)
	HIL_VECU=$(HIL_VECU) $(VM_RUN) $(PY) scripts/hil_bench.py --vecu $(HIL_VECU) --params $(PARAMS) $(HIL_BENCH_ARGS)
