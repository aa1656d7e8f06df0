# mcu rules: the flash-ready STM32F446RE image and the processor-in-the-loop (PIL) check.
#   make firmware     build/firmware/ecu-stm32f446.{elf,hex,bin,map} + size report + budgets
#                     (flash, RAM, core flash, stack, no FPU / soft-float in the core)
#   make pil          core + harness on qemu-system-arm -M mps2-an386 (Cortex-M4, semihosting):
#                     golden vectors in, outputs bit-identical to the host build of the same code
#   make misra-mcu    cppcheck misra addon over firmware/port/stm32f446 (deviations documented
#                     in firmware/port/stm32f446/misra-deviations.md)
#   make boot-smoke   the flash image booted on qemu netduinoplus2 (STM32F4, peripherals not
#                     modelled): DAC 0 V before enable, clock timeout -> safe state, no fault
#   make mcu-unit     cmocka tests on the host (ASan+UBSan): the drivers' logic on fake registers,
#                     main.c's boot and loop against driver fakes and the real core
#   make test-mcu     all five (in TEST_TARGETS)
# The controller configuration compiled into main.c is the design's header for PARAMS (default
# seed), generated per set into build/firmware/gen/<set>/ctl_config.h (as mk/hil.mk does).
# Options: MCU_LOCKSTEP=1 builds the HIL-rig variant (steps on RIG_Tick; never for a vehicle);
#          MCU_SYNC=0 a free-running 1 kHz tick instead of the data-synchronised step (main.c).
.PHONY: firmware flash pil misra-mcu boot-smoke mcu-unit test-mcu mcu-clean

MCU_DIR     := firmware/port/stm32f446
MCU_TOOLS   := $(MCU_DIR)/tools
MCU_OUT     := $(BUILD)/firmware
MCU_LOCKSTEP ?= 0
MCU_SYNC    ?= 1
MCU_VARIANT := $(if $(filter-out seed,$(PARAMS)),-$(PARAMS),)$(if $(filter 1,$(MCU_LOCKSTEP)),-lockstep,)$(if $(filter 0,$(MCU_SYNC)),-freerun,)
MCU_OBJ     := $(MCU_OUT)/stm32f446$(MCU_VARIANT)
MCU_NAME    := ecu-stm32f446$(MCU_VARIANT)
MCU_ELF     := $(MCU_OUT)/$(MCU_NAME).elf
PIL_OUT     := $(BUILD)/pil

# Core and generated sources, include flags and the strict warning set: from mk/firmware.mk.
MCU_CORE_DIR  := $(FW_CORE)
MCU_GEN_DIR   := $(FW_GEN)
MCU_CORE_SRCS := $(CORE_SRCS)
MCU_GEN_SRCS  := $(filter %.c,$(GEN_SRCS))
MCU_GEN_DEPS  := $(GEN_SRCS) $(GEN_HDRS)

ARM_PREFIX := arm-none-eabi-
ARM_CC     := $(ARM_PREFIX)gcc
ARM_OBJCOPY := $(ARM_PREFIX)objcopy
ARM_SIZE   := $(ARM_PREFIX)size
ARM_OBJDUMP := $(ARM_PREFIX)objdump

# Whole image soft-float ABI and FPU off: the core has no floats by contract, the port none
# either; -mfloat-abi=soft makes the compiler unable to emit FPU instructions at all.
MCU_CPU    := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft
MCU_WARN   := $(FW_WARN)
MCU_OPT    := -O2 -g3 -ffunction-sections -fdata-sections -ffreestanding -fno-common \
              -fstack-usage -fcallgraph-info=su
MCU_INC    := $(CORE_INC) -I$(MCU_DIR)
# The core and generated code: exactly these flags for the flash image AND the PIL image.
MCU_CORE_CFLAGS := $(MCU_CPU) $(MCU_WARN) $(MCU_OPT) $(MCU_INC)
MCU_CFG_DIR = $(MCU_OUT)/gen/$(1)
# The aggregated MAC's key (docs/firmware-core.md "SecOC"): the rig's public test key as a generated
# header (tools/key_header.py), main.c's provisioned constant; a deployment's key is the secure
# element's (provisioned at end of line), never the DBC's or the repository's.
MCU_KEY_FILE := plant_sim/hil/secoc_test.key
MCU_KEY_DIR  := $(MCU_OUT)/gen/key
MCU_KEY_HDR  := $(MCU_KEY_DIR)/secoc_key.h
MCU_PORT_CFLAGS := $(MCU_CPU) $(MCU_WARN) $(MCU_OPT) -I$(call MCU_CFG_DIR,$(PARAMS)) -I$(MCU_KEY_DIR) $(MCU_INC) \
                   -DPORT_LOCKSTEP=$(MCU_LOCKSTEP) -DPORT_SYNC=$(MCU_SYNC)
# Generated cantools code: same flags minus the ones its output is not written for, and minus
# -ffreestanding: its packers clear the frame with memset(dst, 0, DLC), which GCC expands in line
# (two stores) only with the builtins on; as a call it cost ~45 instructions per frame, ~90 of
# the control step on a status step (issue 17, make pil). The core itself has no library call.
MCU_GEN_CFLAGS  := $(filter-out -Wconversion -Wsign-conversion -ffreestanding,$(MCU_CORE_CFLAGS))
MCU_LDFLAGS := $(MCU_CPU) -nostdlib -nostartfiles -Wl,--gc-sections -Wl,--print-memory-usage \
               -T $(MCU_DIR)/stm32f446re.ld -Wl,-Map=$(MCU_OUT)/$(MCU_NAME).map -Wl,--cref

MCU_PORT_SRCS := $(addprefix $(MCU_DIR)/,startup.c crt.c main.c clock.c timebase.c can_bxcan.c valve_dac.c bypass_gpio.c iwdg.c)
MCU_CORE_OBJS := $(patsubst %.c,$(MCU_OBJ)/core/%.o,$(notdir $(MCU_CORE_SRCS)))
MCU_GEN_OBJS  := $(patsubst %.c,$(MCU_OBJ)/gen/%.o,$(notdir $(MCU_GEN_SRCS)))
MCU_PORT_OBJS := $(patsubst %.c,$(MCU_OBJ)/port/%.o,$(notdir $(MCU_PORT_SRCS)))

# The target chip: DBGMCU_IDCODE.DEV_ID of the STM32F446 (RM0390 33.6.1), checked by make flash.
MCU_DEV_ID := 0x421
# make flash: st-flash (Debian stlink-tools) or FLASHER=openocd (Debian openocd)
FLASHER ?= st-flash
MCU_FLASH = python3 $(MCU_TOOLS)/flash.py --flasher $(FLASHER) --elf $(MCU_ELF) --bin $(MCU_OUT)/$(MCU_NAME).bin \
            --ld $(MCU_DIR)/stm32f446re.ld --dev-id $(MCU_DEV_ID)

# Budgets (flash, RAM, stack of the STM32F446 image)
MCU_FLASH_MAX := 32768
MCU_RAM_MAX   := 8192
# the core's own budget: 10 KiB since the ECU closes its LQR on the state estimate (issue 17): the
# estimator est.o (~1.7 KiB of text) joined a core of ~7.1 KiB; 11 KiB since the sensor monitor
# (sens.o 0.5 KiB) is wired into ecu_step and the law got its start-up settle, force zero and
# wheel cue (10.4 KiB measured); 12 KiB since the port runs the aggregated MAC (SecOC, issue 14):
# auth.o 580 + auth_link.o 260 + mac.o 316 B and the auth frames' packers joined a core of
# 10,452 B (11,708 B measured, make firmware; 11,920 B with MCU_LOCKSTEP=1's tick.o); the image
# stays far below 32 KiB (15.1 KiB)
MCU_CORE_FLASH_MAX := 12288
MCU_STACK_MAX := 1024


$(MCU_OBJ)/core/%.o: $(MCU_CORE_DIR)/%.c | $(MCU_GEN_DEPS)
	@mkdir -p $(@D)
	$(ARM_CC) $(MCU_CORE_CFLAGS) -MMD -c $< -o $@
$(MCU_OBJ)/gen/%.o: $(MCU_GEN_DIR)/%.c | $(MCU_GEN_DEPS)
	@mkdir -p $(@D)
	$(ARM_CC) $(MCU_GEN_CFLAGS) -MMD -c $< -o $@
$(MCU_KEY_HDR): $(MCU_KEY_FILE) $(MCU_TOOLS)/key_header.py plant_sim/bus/secoc.py | $(SETUP_STAMP)
	$(PY) $(MCU_TOOLS)/key_header.py --key $(MCU_KEY_FILE) --header $@
$(MCU_OBJ)/port/%.o: $(MCU_DIR)/%.c $(MAKEFILE_LIST) $(call MCU_CFG_DIR,$(PARAMS))/ctl_config.h $(MCU_KEY_HDR) | $(MCU_GEN_DEPS)
	@mkdir -p $(@D)
	$(ARM_CC) $(MCU_PORT_CFLAGS) -MMD -c $< -o $@
-include $(wildcard $(MCU_OBJ)/*/*.d)

$(MCU_ELF): $(MCU_PORT_OBJS) $(MCU_CORE_OBJS) $(MCU_GEN_OBJS) $(MCU_DIR)/stm32f446re.ld
	@mkdir -p $(@D)
	$(ARM_CC) $(MCU_LDFLAGS) $(MCU_PORT_OBJS) $(MCU_CORE_OBJS) $(MCU_GEN_OBJS) -Wl,--start-group -lc_nano -lgcc -Wl,--end-group -o $@
$(MCU_OUT)/$(MCU_NAME).hex: $(MCU_ELF)
	$(ARM_OBJCOPY) -O ihex $< $@
$(MCU_OUT)/$(MCU_NAME).bin: $(MCU_ELF)
	$(ARM_OBJCOPY) -O binary $< $@

firmware: $(MCU_ELF) $(MCU_OUT)/$(MCU_NAME).hex $(MCU_OUT)/$(MCU_NAME).bin
	@echo "== size report ($(MCU_NAME), STM32F446RE: 512 KiB flash, 128 KiB SRAM)"
	$(ARM_SIZE) -A -d $(MCU_ELF) | grep -E '^(section|\.isr|\.text|\.ARM|\.data|\.bss|\.stack|Total)'
	$(ARM_SIZE) -B -d $(MCU_ELF) $(MCU_CORE_OBJS) $(MCU_GEN_OBJS)
	python3 $(MCU_TOOLS)/check_nofpu.py --self-test $(MCU_CORE_OBJS) $(MCU_GEN_OBJS) --image $(MCU_ELF)
	python3 $(MCU_TOOLS)/budget.py --elf $(MCU_ELF) --map $(MCU_OUT)/$(MCU_NAME).map \
	    --core-dirs $(MCU_OBJ)/core $(MCU_OBJ)/gen --report $(MCU_OUT)/$(MCU_NAME).budget.txt \
	    --flash-max $(MCU_FLASH_MAX) --ram-max $(MCU_RAM_MAX) --core-flash-max $(MCU_CORE_FLASH_MAX)
	python3 $(MCU_TOOLS)/stack_usage.py $(MCU_OBJ) --elf $(MCU_ELF) --max $(MCU_STACK_MAX) \
	    --report $(MCU_OUT)/$(MCU_NAME).stack.txt --entry Reset_Handler \
	    --isr CAN1_RX0_IRQHandler --isr TIM6_DAC_IRQHandler --fault HardFault_Handler --fault Default_Handler
	@echo "firmware: $(MCU_ELF) (.hex .bin .map beside it); budgets in $(MCU_OUT)/$(MCU_NAME).budget.txt and .stack.txt"

# The flasher is checked first, when make reads this file (a missing tool or a bad FLASHER stops
# make with one line naming it and its package), then the image is built and checked (vector
# table, size, entry) and, with st-flash, the probed chip id (tools/flash.py).
ifneq ($(filter flash,$(MAKECMDGOALS)),)
MCU_FLASH_TOOL := $(shell $(MCU_FLASH) --check-tool 2>&1)
ifneq ($(MCU_FLASH_TOOL),ok)
$(error $(or $(MCU_FLASH_TOOL),flash: error: python3 $(MCU_TOOLS)/flash.py did not run))
endif
endif
flash:
	@$(MAKE) -s --no-print-directory $(MCU_ELF) $(MCU_OUT)/$(MCU_NAME).bin
	@$(MCU_FLASH)

# ---- PIL: the same core objects linked into a qemu mps2-an386 harness -------------------
# The core objects are parameter-independent; only the harness (vector_runner.c) includes a
# ctl_config.h, so each parameter set gets its own harness, built with the design's header for
# that set (the vector's own configuration, docs/control-law.md), on both ARM and host.
PIL_SETS     := $(basename $(notdir $(wildcard plant_sim/params/*.toml)))
# the law's golden vectors, then the estimator's (tests/vectors/est: est_step bit for bit) and the
# sensor monitor's (tests/vectors/sens: sens_step bit for bit)
PIL_VECTORS  := $(sort $(wildcard tests/vectors/*.csv)) $(sort $(wildcard tests/vectors/est/*.csv)) \
                $(sort $(wildcard tests/vectors/sens/*.csv))
PIL_QEMU     := qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none -icount shift=0
PIL_ARM_CFLAGS = $(MCU_CPU) $(MCU_WARN) -O2 -g -ffunction-sections -fdata-sections -I$(call MCU_CFG_DIR,$(1)) $(MCU_INC)
PIL_HOST_CFLAGS = $(FW_WARN) -O2 -I$(call MCU_CFG_DIR,$(1)) $(MCU_INC)
PIL_RUNNER   := $(MCU_DIR)/pil/vector_runner.c $(MCU_DIR)/pil/vector_runner.h
PIL_STARTUP  := $(MCU_DIR)/pil/pil_startup.c $(MCU_DIR)/crt.c

define pil_set
$(call MCU_CFG_DIR,$(1))/ctl_config.h: $(CTL_DEPS) | $(SETUP_STAMP)
	@mkdir -p $$(@D)
	$(PY) -m plant_sim.control.design --params $(1) --header $$@

$(call MCU_CFG_DIR,$(1))/est_config.h: $(EST_DEPS) | $(SETUP_STAMP)
	@mkdir -p $$(@D)
	$(PY) -m plant_sim.control.est_header --params $(1) --header $$@

$(call MCU_CFG_DIR,$(1))/sens_config.h: $(SENS_DEPS) | $(SETUP_STAMP)
	@mkdir -p $$(@D)
	$(PY) -m plant_sim.control.sens_monitor --params $(1) --header $$@

$(PIL_OUT)/$(1)/pil.elf: $(MCU_DIR)/pil/pil_arm.c $(PIL_STARTUP) $(PIL_RUNNER) $(MCU_DIR)/pil/mps2_an386.ld \
        $(MCU_CORE_OBJS) $(MCU_GEN_OBJS) $(call MCU_CFG_DIR,$(1))/ctl_config.h $(call MCU_CFG_DIR,$(1))/est_config.h $(call MCU_CFG_DIR,$(1))/sens_config.h | $(MCU_GEN_DEPS)
	@mkdir -p $$(@D)
	$(ARM_CC) $(call PIL_ARM_CFLAGS,$(1)) -c $(MCU_DIR)/pil/pil_arm.c -o $$(@D)/pil_arm.o
	$(ARM_CC) $(call PIL_ARM_CFLAGS,$(1)) -c $(MCU_DIR)/pil/vector_runner.c -o $$(@D)/vector_runner.o
	$(ARM_CC) $(call PIL_ARM_CFLAGS,$(1)) -c $(MCU_DIR)/pil/pil_startup.c -o $$(@D)/pil_startup.o
	$(ARM_CC) $(call PIL_ARM_CFLAGS,$(1)) -c $(MCU_DIR)/crt.c -o $$(@D)/crt.o
	$(ARM_CC) $(MCU_CPU) --specs=rdimon.specs -nostartfiles -Wl,--gc-sections \
	    -T $(MCU_DIR)/pil/mps2_an386.ld -Wl,-Map=$$(@D)/pil.map \
	    $$(@D)/pil_arm.o $$(@D)/vector_runner.o $$(@D)/pil_startup.o $$(@D)/crt.o $(MCU_CORE_OBJS) $(MCU_GEN_OBJS) -o $$@

$(PIL_OUT)/$(1)/pil-host: $(MCU_DIR)/pil/pil_host.c $(PIL_RUNNER) $(MCU_CORE_SRCS) $(CORE_HDRS) \
        $(MCU_GEN_SRCS) $(call MCU_CFG_DIR,$(1))/ctl_config.h $(call MCU_CFG_DIR,$(1))/est_config.h $(call MCU_CFG_DIR,$(1))/sens_config.h | $(MCU_GEN_DEPS)
	@mkdir -p $$(@D)
	gcc $(call PIL_HOST_CFLAGS,$(1)) $(MCU_DIR)/pil/pil_host.c $(MCU_DIR)/pil/vector_runner.c \
	    $(MCU_CORE_SRCS) $(MCU_GEN_SRCS) -o $$@
endef
$(foreach s,$(PIL_SETS),$(eval $(call pil_set,$(s))))

# Whole control period incl. the port's drivers (registers remapped into the AN386's SRAM).
PIL_PORT_REMAP := -D'REG32(a)=(*(volatile uint32_t *)(((uint32_t)(a) & 0xFFFFFUL) | 0x20200000UL))' \
                  -D'REG8(a)=(*(volatile uint8_t *)(((uint32_t)(a) & 0xFFFFFUL) | 0x20200000UL))'
PIL_PORT_DRV  := $(addprefix $(MCU_DIR)/,can_bxcan.c timebase.c valve_dac.c bypass_gpio.c iwdg.c)
$(PIL_OUT)/port/pil-port.elf: $(MCU_DIR)/pil/pil_port.c $(PIL_STARTUP) $(PIL_RUNNER) $(PIL_PORT_DRV) $(wildcard $(MCU_DIR)/*.h) \
        $(MCU_DIR)/pil/mps2_an386.ld $(MCU_CORE_OBJS) $(MCU_GEN_OBJS) $(call MCU_CFG_DIR,$(PARAMS))/ctl_config.h \
        $(call MCU_CFG_DIR,$(PARAMS))/est_config.h $(call MCU_CFG_DIR,$(PARAMS))/sens_config.h
	@mkdir -p $(@D)
	$(ARM_CC) $(MCU_CPU) -std=c11 -Wall -Wextra -Werror -O2 -g -ffunction-sections -fdata-sections \
	    -I$(call MCU_CFG_DIR,$(PARAMS)) $(MCU_INC) -DPORT_SYNC=1 $(PIL_PORT_REMAP) \
	    --specs=rdimon.specs -nostartfiles -Wl,--gc-sections -T $(MCU_DIR)/pil/mps2_an386.ld \
	    $(MCU_DIR)/pil/pil_port.c $(PIL_STARTUP) $(MCU_DIR)/pil/vector_runner.c $(PIL_PORT_DRV) \
	    $(MCU_CORE_OBJS) $(MCU_GEN_OBJS) -o $@

pil: $(foreach s,$(PIL_SETS),$(PIL_OUT)/$(s)/pil.elf $(PIL_OUT)/$(s)/pil-host) $(PIL_OUT)/port/pil-port.elf
	bash $(MCU_TOOLS)/pil.sh "$(PIL_QEMU)" $(PIL_OUT) $(PARAMS) $(PIL_VECTORS)

# ---- MISRA (cppcheck misra addon) over the port ------------------------------------------
MISRA_MCU_OUT := $(BUILD)/misra-mcu
# Reuses mk/firmware.mk's addon config (misra.json) and core suppression list.
misra-mcu: $(GEN_SRCS) $(GEN_HDRS) $(FW_BUILD)/misra/misra.json $(MCU_KEY_HDR)
	@test -n "$(MISRA_PY)" || { echo "misra-mcu: misra.py not found (cppcheck addons)"; exit 1; }
	bash $(MCU_TOOLS)/misra.sh $(MISRA_MCU_OUT) $(FW_BUILD)/misra/misra.json $(MISRA_SUPP) "$(MCU_INC) -I$(MCU_KEY_DIR)" $(MCU_PORT_SRCS)

# Fault-injection test image: the real startup.c + drivers, a main() that faults (never flashed).
MCU_FAULT_ELF := $(MCU_OUT)/test/fault-inject.elf
MCU_FAULT_OBJS := $(addprefix $(MCU_OBJ)/port/,startup.o crt.o valve_dac.o bypass_gpio.o can_bxcan.o iwdg.o timebase.o)
$(MCU_FAULT_ELF): $(MCU_DIR)/tests/fault_inject.c $(MCU_FAULT_OBJS) $(MCU_DIR)/stm32f446re.ld
	@mkdir -p $(@D)
	$(ARM_CC) $(MCU_PORT_CFLAGS) -nostdlib -nostartfiles -Wl,--gc-sections -T $(MCU_DIR)/stm32f446re.ld \
	    $< $(MCU_FAULT_OBJS) -lgcc -o $@

# The stall image: the loop stalls in thread mode; the real stall check (timebase.c, compiled into
# the test file with TIM6's registers in RAM: qemu does not model TIM6) must take the outputs safe
MCU_STALL_ELF := $(MCU_OUT)/test/stall-inject.elf
MCU_STALL_OBJS := $(filter-out %/timebase.o,$(MCU_FAULT_OBJS))
$(MCU_STALL_ELF): $(MCU_DIR)/tests/stall_inject.c $(MCU_DIR)/timebase.c $(MCU_STALL_OBJS) $(MCU_DIR)/stm32f446re.ld
	@mkdir -p $(@D)
	$(ARM_CC) $(MCU_PORT_CFLAGS) -nostdlib -nostartfiles -Wl,--gc-sections -T $(MCU_DIR)/stm32f446re.ld \
	    $< $(MCU_STALL_OBJS) -lgcc -o $@

boot-smoke: $(MCU_ELF) $(MCU_FAULT_ELF) $(MCU_STALL_ELF)
	bash $(MCU_TOOLS)/boot_smoke.sh boot $(MCU_ELF) $(MCU_OUT)/$(MCU_NAME).boot-smoke.log
	bash $(MCU_TOOLS)/boot_smoke.sh fault $(MCU_FAULT_ELF) $(MCU_OUT)/test/fault-inject.log
	bash $(MCU_TOOLS)/boot_smoke.sh stall $(MCU_STALL_ELF) $(MCU_OUT)/test/stall-inject.log

# Driver logic on the host: the real driver sources on a fake register file (REG32/REG8).
# -Wconversion is left to the ARM build: on LP64 hosts the registers' UL constants are 64 bit.
MCU_UNIT := $(BUILD)/firmware/host/test_drivers
# The core is linked in (with the cmocka suites' hand-made configuration, tests/firmware/fw_test.h)
# for the bypass test: the pin follows ecu_strut_active() as main.c's control_step drives it.
$(MCU_UNIT): $(MCU_DIR)/tests/test_drivers.c $(MCU_PORT_SRCS) $(wildcard $(MCU_DIR)/*.h) $(CORE_SRCS) $(CORE_HDRS) \
        tests/firmware/fw_test.h | $(MCU_GEN_DEPS)
	@mkdir -p $(@D)
	gcc -std=c11 -Wall -Wextra -Wshadow -Werror -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all \
	    -DPORT_SYNC=1 $(MCU_INC) -Itests/firmware $< $(CORE_SRCS) $(GEN_SRCS) -lcmocka -o $@
# main.c itself (boot order, the loop's step schedule, lost data, rate limit, clock failure, the
# stall check's reports), compiled unchanged against driver fakes and the real core with the
# design's configuration for seed (tests/test_main.c).
MCU_MAIN_UNIT := $(BUILD)/firmware/host/test_main
$(MCU_MAIN_UNIT): $(MCU_DIR)/tests/test_main.c $(MCU_DIR)/main.c $(wildcard $(MCU_DIR)/*.h) $(CORE_SRCS) $(CORE_HDRS) \
        tests/firmware/fw_test.h $(call MCU_CFG_DIR,seed)/ctl_config.h $(MCU_KEY_HDR) | $(MCU_GEN_DEPS)
	@mkdir -p $(@D)
	gcc -std=c11 -Wall -Wextra -Wshadow -Werror -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all \
	    -DPORT_SYNC=1 -I$(call MCU_CFG_DIR,seed) -I$(MCU_KEY_DIR) $(MCU_INC) -Itests/firmware $< $(CORE_SRCS) $(GEN_SRCS) -lcmocka -o $@
mcu-unit: $(MCU_UNIT) $(MCU_MAIN_UNIT)
	$(MCU_UNIT)
	$(MCU_MAIN_UNIT)

test-mcu: firmware pil misra-mcu boot-smoke mcu-unit
	@echo "test-mcu: firmware budgets, no-FPU, stack, PIL bit-identity, MISRA (port), boot smoke and driver unit tests passed"

TEST_TARGETS += test-mcu

mcu-clean:
	rm -rf $(MCU_OUT)/stm32f446 $(MCU_ELF) $(PIL_OUT) $(MISRA_MCU_OUT)
