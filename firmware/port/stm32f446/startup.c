/*
 * startup.c - vector table, reset handler and fault handlers of the STM32F446RE image.
 *
 * Vector table: 16 Cortex-M4 entries (PM0214 2.3.4) + 97 STM32F446 interrupt positions
 * (RM0390 10.2, Table 38), placed at 0x08000000 (aliased at 0 on boot from main flash).
 * Every interrupt this port does not enable points to Default_Handler, which - like NMI,
 * HardFault, MemManage, BusFault and UsageFault - ends in fault_safe_state(): bypass solenoid
 * de-energised (bypass open, strut passive), valve DAC to mid-scale (0 V), CAN controller off the
 * bus, then wait for the independent watchdog to reset the part (after which the pin is Hi-Z and
 * the external pull-down keeps the solenoid off). The FPU is deliberately left disabled (CPACR at reset: no access): no code in this
 * image uses it (checked by tools/check_nofpu.py), and an FPU instruction would UsageFault
 * into the same safe state.
 *
 * Memory layout (stm32f446re.ld): the main stack is at the BOTTOM of SRAM, below .data/.bss, so
 * an overflow faults at 0x1FFFFFFx (reserved) instead of silently corrupting controller state;
 * HardFault_Handler reloads MSP with the linker's stack top before running any C code.
 */
#include <stdint.h>
#include "board.h"
#include "crt.h"
#include "regs.h"

typedef void (*vector_t)(void);

extern uint32_t _estack;   /* initial MSP: top of the stack region */

int main(void);
void Reset_Handler(void);
void Default_Handler(void);
void HardFault_Handler(void);
void CAN1_RX0_IRQHandler(void);
void TIM6_DAC_IRQHandler(void);

void Reset_Handler(void)
{
    crt_init();
    (void)main();
    fault_safe_state();                        /* main never returns; if it does: safe state */
}

void cpu_sleep(void)
{
    /* PRIMASK set around the check-then-sleep: an IRQ pending since the check still wakes WFI */
    __asm volatile ("cpsid i\n wfi\n cpsie i" ::: "memory");
}

void fault_safe_state(void)
{
    __asm volatile ("cpsid i" ::: "memory");
    bypass_safe();                             /* the strut's passive path first */
    valve_dac_safe();
    can_stop();
    IWDG_KR = IWDG_KEY_START;                  /* ensure the watchdog runs (no-op if it does) */
    for (;;) {
        /* no refresh: the IWDG resets the part (< 10 ms once iwdg_init ran, else 512 ms) */
    }
}

void Default_Handler(void)
{
    fault_safe_state();
}

/* Naked: runs on whatever MSP the fault left; reset it first, then go to C. */
__attribute__((naked)) void HardFault_Handler(void)
{
    __asm volatile (
        "ldr r0, =_estack      \n"
        "msr msp, r0           \n"
        "b   fault_safe_state  \n");
}

__attribute__((section(".isr_vector"), used))
static const vector_t g_vectors[16U + IRQ_COUNT] = {
    (vector_t)(uintptr_t)&_estack,             /* 0: initial MSP */
    Reset_Handler,                             /* 1 */
    HardFault_Handler,                         /* 2: NMI -> same safe state */
    HardFault_Handler,                         /* 3: HardFault */
    HardFault_Handler,                         /* 4: MemManage (not enabled: escalates anyway) */
    HardFault_Handler,                         /* 5: BusFault */
    HardFault_Handler,                         /* 6: UsageFault */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, /* 7..10 reserved */
    Default_Handler,                           /* 11: SVCall */
    Default_Handler,                           /* 12: DebugMonitor */
    Default_Handler,                           /* 13: reserved */
    Default_Handler,                           /* 14: PendSV */
    Default_Handler,                           /* 15: SysTick (unused) */
    /* RM0390 Table 38: position 20 = CAN1_RX0, 54 = TIM6_DAC; all others unused here */
    /* IRQ  0.. 7 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ  8..15 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 16..23 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, CAN1_RX0_IRQHandler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 24..31 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 32..39 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 40..47 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 48..55 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, TIM6_DAC_IRQHandler, Default_Handler,
    /* IRQ 56..63 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 64..71 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 72..79 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 80..87 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 88..95 */ Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    /* IRQ 96..96 */ Default_Handler,
};
