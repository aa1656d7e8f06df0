/*
 * timebase.c - time for the core and the 1 kHz control tick (RM0390 ch. 17 TIM2, ch. 19 TIM6).
 *
 *   TIM2 (32 bit): PSC = 90 - 1 -> 1 MHz from the 90 MHz APB1 timer clock, ARR = 0xFFFFFFFF:
 *                  free-running microseconds, wraps every 71.6 min (the core only uses
 *                  differences, ecu_port.h).
 *   TIM6 (basic):  PSC = 90 - 1 -> 1 MHz, IRQ TIM6_DAC (position 54). PORT_SYNC = 0:
 *                  ARR = 1000 - 1 -> update every 1.000 ms (free-running control tick).
 *                  PORT_SYNC = 1: ARR = PORT_TICK_US - 1 and timebase_rearm() zeroes the counter
 *                  at every step, so the update is the fallback "no fresh data" tick.
 * The TIM6 ISR counts; the control step runs in thread mode (main.c), so a long step can never
 * nest and a missed tick shows up as ECU_FAULT_STEP_LATE in the core.
 * Stall check (the valve safe before the watchdog resets): main.c reports every tick it has
 * seen (timebase_serviced); when PORT_STALL_TICKS ticks pass unseen, the ISR takes the outputs
 * to the safe state (fault_safe_state: bypass open, valve 0 V, then the IWDG resets the part).
 * Bound: the last step refreshed the IWDG and re-armed TIM6, so the safe state comes at most
 * PORT_STALL_TICKS tick periods after it (PORT_SYNC: 2 x 1.2 = 2.4 ms; free-running: 2 ms),
 * before the IWDG's shortest timeout (3.4 ms at 47 kHz LSI, iwdg.c). Armed by the first report,
 * so the initialisation (CAN waiting for the bus) is not a stall. TIM6 runs above CAN RX, so a
 * CAN ISR that never returns is caught too; the two share no data.
 */
#include "board.h"
#include "regs.h"

#define TIM_PSC_1MHZ   ((BOARD_TIMCLK1_HZ / 1000000UL) - 1UL)
#if (PORT_SYNC == 1)
#define TICK_ARR       (PORT_TICK_US - 1UL)   /* fallback: fires 1.2 ms after the last step */
#else
#define TICK_ARR       (1000UL - 1UL)         /* free-running 1 kHz */
#endif
#define IRQ_PRIO_TICK_REG (0x20U)  /* level 2, above CAN RX (4): the stall check preempts it */

static volatile uint32_t s_ticks;
static volatile uint32_t s_serviced;   /* the last tick count main.c reported */
static volatile bool s_armed;          /* main.c has reported once: its loop runs */

void timebase_init(void)
{
    RCC_APB1ENR |= RCC_APB1ENR_TIM2EN | RCC_APB1ENR_TIM6EN;
    (void)RCC_APB1ENR;                         /* read back: F4 errata "delay after an RCC peripheral clock enabling" */

    TIM_PSC(TIM2_BASE) = TIM_PSC_1MHZ;
    TIM_ARR(TIM2_BASE) = 0xFFFFFFFFUL;
    TIM_EGR(TIM2_BASE) = TIM_EGR_UG;           /* load PSC now */
    TIM_CR1(TIM2_BASE) = TIM_CR1_CEN;

    TIM_PSC(TIM6_BASE) = TIM_PSC_1MHZ;
    TIM_ARR(TIM6_BASE) = TICK_ARR;
    TIM_CR1(TIM6_BASE) = TIM_CR1_URS;          /* UG below must not raise the IRQ */
    TIM_EGR(TIM6_BASE) = TIM_EGR_UG;
    TIM_SR(TIM6_BASE) = 0UL;
    TIM_DIER(TIM6_BASE) = TIM_DIER_UIE;
    NVIC_IPR_BYTE(IRQ_TIM6_DAC) = (uint8_t)IRQ_PRIO_TICK_REG;
    NVIC_ISER(IRQ_TIM6_DAC / 32U) = 1UL << (IRQ_TIM6_DAC % 32U);
    TIM_CR1(TIM6_BASE) = TIM_CR1_URS | TIM_CR1_CEN;
}

uint32_t timebase_now_us(void)
{
    return TIM_CNT(TIM2_BASE);
}

void timebase_rearm(void)
{
    TIM_CNT(TIM6_BASE) = 0UL;
}

uint32_t timebase_ticks(void)
{
    return s_ticks;
}

void timebase_serviced(uint32_t ticks)
{
    s_serviced = ticks;
    s_armed = true;
}

/* Vector table entry (startup.c). */
void TIM6_DAC_IRQHandler(void);
void TIM6_DAC_IRQHandler(void)
{
    if ((TIM_SR(TIM6_BASE) & TIM_SR_UIF) != 0UL) {
        TIM_SR(TIM6_BASE) = 0UL;               /* rc_w0; UIF is the only flag of TIM6_SR */
        s_ticks = s_ticks + 1UL;
        if (s_armed && ((s_ticks - s_serviced) >= PORT_STALL_TICKS)) {
            fault_safe_state();               /* the loop is stalled: outputs safe, then reset */
        }
    }
}
