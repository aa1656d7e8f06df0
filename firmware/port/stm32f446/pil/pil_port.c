/*
 * pil_port.c - instruction count of one whole control period of the STM32F446 image on the
 * emulated Cortex-M4 (qemu mps2-an386, -icount shift=0, SysTick = 40 instructions per tick):
 * the port's real driver sources (can_bxcan.c, timebase.c, valve_dac.c, iwdg.c) and the core
 * objects of the flash image, with the peripheral registers remapped into SRAM by the build
 * (REG32/REG8 = address & 0xFFFFF | 0x20200000), so the code path is the image's, one constant
 * OR per access aside. Per period: two CAN RX interrupts (one frame each), the TIM6 interrupt,
 * the thread's queue drain into ecu_receive(), CAN health, ecu_step(), DAC write, stale-mailbox
 * check, the mailbox writes and the watchdog refresh - main.c's control_step(), repeated here
 * because main.c owns main(). Exception entry/exit (12 + 12 cycles per interrupt on a
 * Cortex-M4 with the FPU off) is added by the report, not counted here.
 */
#include <stdint.h>
#include <stdio.h>
#include "board.h"
#include "regs.h"
#include "ecu.h"
#include "ctl_config.h"
#include "vector_runner.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010UL)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014UL)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018UL)
#define STEPS (4000U)

int main(void);
void CAN1_RX0_IRQHandler(void);
void TIM6_DAC_IRQHandler(void);

static ecu_t s_ecu;

/* timebase.c's stall check ends in the image's fault path (startup.c); this harness never arms
 * it (no timebase_serviced), so reaching it is a harness failure. */
void fault_safe_state(void);
void fault_safe_state(void)
{
    printf("# pil-port: fault_safe_state reached\n");
    for (;;) {
    }
}

static void fifo_put(const ecu_frame_t *f)
{
    uint32_t lo = 0U;
    uint32_t hi = 0U;
    for (uint32_t i = 0U; i < 4U; i++) {
        lo |= (uint32_t)f->data[i] << (8U * i);
        hi |= (uint32_t)f->data[i + 4U] << (8U * i);
    }
    CAN_RI0R = f->id << CAN_ID_STID_POS;
    CAN_RDT0R = f->dlc;
    CAN_RDL0R = lo;
    CAN_RDH0R = hi;
    CAN_RF0R = 1U;                              /* FMP0 = 1: the ISR's write of RFOM0 clears it */
}

typedef struct {
    uint64_t sum;
    uint32_t max;
} stat_t;

static void add(stat_t *s, uint32_t a, uint32_t b)
{
    const uint32_t d = (a - b) & 0xFFFFFFU;
    s->sum += d;
    if (d > s->max) {
        s->max = d;
    }
}

int main(void)
{
    static const ecu_config_t cfg = CTL_CONFIG_INIT;
    SYST_RVR = 0xFFFFFFUL;
    SYST_CVR = 0UL;
    SYST_CSR = 5UL;
    if (ecu_init(&s_ecu, &cfg) != ECU_OK) {
        printf("# pil-port: ecu_init failed\n");
        return 1;
    }
    stat_t isr = { 0U, 0U };
    stat_t thread = { 0U, 0U };
    stat_t period = { 0U, 0U };
    uint32_t sent = 0U;
    for (uint32_t k = 0U; k < STEPS; k++) {
        ecu_frame_t chs;
        ecu_frame_t act;
        const int send_act = vr_synthetic_frames(k, &chs, &act);
        TIM_CNT(TIM2_BASE) = 1000U * k;         /* the ISR's time stamp source */
        CAN_TSR = CAN_TSR_TME_MSK;              /* previous frames went out */
        const uint32_t t0 = SYST_CVR;
        fifo_put(&chs);
        CAN1_RX0_IRQHandler();
        if (send_act != 0) {
            fifo_put(&act);
            CAN1_RX0_IRQHandler();
        }
        TIM_SR(TIM6_BASE) = TIM_SR_UIF;
        TIM6_DAC_IRQHandler();
        const uint32_t t1 = SYST_CVR;
        /* thread side: main.c's loop body and control_step() */
        can_rx_item_t it;
        while (can_rx_pop(&it)) {
            (void)ecu_receive(&s_ecu, &it.frame, it.t_us);
        }
        ecu_frame_t tx[ECU_TX_MAX];
        ecu_can_health_t health;
        can_health(&health);
        ecu_set_can_health(&s_ecu, &health);
        timebase_rearm();
        const uint8_t n = ecu_step(&s_ecu, 1000U * k, tx, (uint8_t)ECU_TX_MAX);
        valve_dac_set_mv(ecu_valve_mv(&s_ecu));
        bypass_set(ecu_strut_active(&s_ecu));
        can_abort_stale();
        for (uint8_t i = 0U; (i < n) && (i < ECU_TX_MAX); i++) {
            if (can_send(&tx[i])) {
                sent++;
            }
        }
        iwdg_refresh();
        const uint32_t t2 = SYST_CVR;
        add(&isr, t0, t1);
        add(&thread, t1, t2);
        add(&period, t0, t2);
    }
    printf("#t port isr_sum=%llu isr_max=%lu thread_sum=%llu thread_max=%lu period_sum=%llu period_max=%lu"
           " steps=%u sent=%lu state=%u\n",
           (unsigned long long)isr.sum, (unsigned long)isr.max, (unsigned long long)thread.sum,
           (unsigned long)thread.max, (unsigned long long)period.sum, (unsigned long)period.max,
           STEPS, (unsigned long)sent, (unsigned)ecu_state(&s_ecu));
    return (sent >= STEPS) ? 0 : 1;
}
