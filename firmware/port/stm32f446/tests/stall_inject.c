/*
 * stall_inject.c - test image for make boot-smoke (never flashed): the loop stalls, the stall
 * check must take the outputs safe before the watchdog could fire (issue 14, item 7).
 *
 * The real startup.c (fault_safe_state), drivers and the real stall check (timebase.c's
 * TIM6_DAC_IRQHandler) run on qemu's Cortex-M4. qemu models neither TIM6 nor the IWDG, so this
 * image stands in for the TIM6 hardware only: timebase.c is compiled in here with TIM6's
 * registers in RAM, and SysTick (modelled by qemu) plays the timer's update event every 1 ms of
 * virtual time (-icount): it sets TIM6_SR.UIF and pends the TIM6_DAC interrupt in the (modelled)
 * NVIC, whose vector is the real handler. Everything the stall check does from there is the
 * image's own code. The vector table is the flash one, copied to RAM with only SysTick changed
 * (in the flash table it is Default_Handler, i.e. the safe state itself, which would make the
 * test pass for the wrong reason).
 *
 * Sequence (tools/boot_smoke.sh stall checks it in qemu's log): bypass energised (PA8 high),
 * valve +5 V, the loop runs and reports every tick for STALL_HEALTHY_TICKS ticks (no safe state
 * while it does), a marker write (GPIOB BSRR) when it stalls in thread mode, then within
 * PORT_STALL_TICKS emulated ticks: PA8 low, DAC mid-scale (0 V), CAN off the bus, IWDG started.
 */
#include <stdint.h>

#define STALL_TIM6_BASE (0x40001000UL)
#define STALL_TIM6_SPAN (0x400UL)
static volatile uint32_t s_tim6_regs[STALL_TIM6_SPAN / 4UL];

/* TIM6's registers in RAM, every other register where it is */
static volatile uint32_t *stall_reg(uint32_t addr)
{
    volatile uint32_t *r = (volatile uint32_t *)addr;
    if ((addr - STALL_TIM6_BASE) < STALL_TIM6_SPAN) {
        r = &s_tim6_regs[(addr - STALL_TIM6_BASE) / 4UL];
    }
    return r;
}
#define REG32(addr) (*stall_reg((uint32_t)(addr)))

#include "../timebase.c"                      /* the real stall check, on the RAM TIM6 */

#define STALL_HEALTHY_TICKS (5UL)
#define STALL_MARKER        REG32(0x40020418UL)  /* GPIOB BSRR: unused by the port, logged by qemu */
#define SYST_CSR            REG32(0xE000E010UL)  /* PM0214 4.5: SysTick */
#define SYST_RVR            REG32(0xE000E014UL)
#define SYST_CVR            REG32(0xE000E018UL)
#define SCB_VTOR            REG32(0xE000ED08UL)  /* PM0214 4.4.4 */
#define NVIC_ISPR(n)        REG32(0xE000E200UL + (4UL * (n)))
#define STALL_SYSCLK_HZ     (168000000UL)        /* netduinoplus2's SysTick clock in qemu */
#define STALL_VECTORS       (16U + 97U)

/* RAM copy of the vector table, 512-byte aligned for VTOR (113 entries) */
static void (*s_vectors[128])(void) __attribute__((aligned(512)));

/* The TIM6 update event: what the hardware does every PORT_TICK_US */
void stall_tim6_update(void);
void stall_tim6_update(void)
{
    TIM_SR(TIM6_BASE) = TIM_SR_UIF;
    NVIC_ISPR(IRQ_TIM6_DAC / 32U) = 1UL << (IRQ_TIM6_DAC % 32U);
}

int main(void);
int main(void)
{
    void (*const *flash)(void) = (void (*const *)(void))0x08000000UL;
    for (uint32_t i = 0U; i < STALL_VECTORS; i++) {
        s_vectors[i] = flash[i];
    }
    s_vectors[15] = stall_tim6_update;
    SCB_VTOR = (uint32_t)(uintptr_t)s_vectors;

    bypass_init();
    bypass_set(true);                          /* bypass closed (active strut): the stall must open it */
    valve_dac_init();
    valve_dac_set_mv(5000);                    /* valve driven: the stall must undo this */
    timebase_init();
    SYST_RVR = (STALL_SYSCLK_HZ / 1000UL) - 1UL;
    SYST_CVR = 0UL;
    SYST_CSR = 7UL;                            /* processor clock, interrupt, enable */

    /* the loop runs: every tick seen and reported, the watchdog refreshed once per tick (as
     * main.c does per step) */
    const uint32_t first = timebase_ticks();
    uint32_t seen = first;
    timebase_serviced(seen);
    while ((seen - first) < STALL_HEALTHY_TICKS) {
        const uint32_t now = timebase_ticks();
        if (now != seen) {
            seen = now;
            timebase_serviced(seen);
            iwdg_refresh();
        }
    }
    STALL_MARKER = 1UL;                        /* now it stalls: thread mode, interrupts on */
    for (;;) {
    }
    return 0;
}
