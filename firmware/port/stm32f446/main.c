/*
 * main.c - STM32F446RE ECU: glue between the drivers (board.h) and the portable core (ecu.h).
 *
 * Boot: valve DAC to 0 V first (still on the 16 MHz reset clock), clock tree, watchdog,
 * time base, core init, CAN with acceptance filters from the core's RX table.
 * Run (thread mode; ISRs only queue frames and count ticks):
 *     drain the CAN RX queue into ecu_receive() with each frame's ISR time stamp;
 *     on a new 1 ms tick: CAN health -> ecu_set_can_health(), ecu_step(), valve DAC,
 *     send tx[0..n-1] in order, refresh the watchdog; then sleep until the next interrupt.
 * If the core rejects its configuration or the clock does not lock, the valve stays at 0 V and
 * no control step runs (ecu.h contract).
 *
 * PORT_LOCKSTEP (make firmware MCU_LOCKSTEP=1, HIL rig only): the plant's RIG_Tick (0x7F0) is
 * accepted too and each RIG_Tick runs one step at virtual time k ms (k = TICK_Index unwrapped);
 * frames are stamped with the virtual time of the last tick. Never for a vehicle.
 */
#include <stdint.h>
#include <stdbool.h>
#include "board.h"
#include "ecu.h"
#include "ctl_config.h"

#ifndef PORT_LOCKSTEP
#define PORT_LOCKSTEP 0
#endif
static ecu_t s_ecu;

static void wait_for_interrupt(void)
{
    /* PRIMASK set around the check-then-sleep: an IRQ pending since the check still wakes WFI */
    __asm volatile ("cpsid i\n wfi\n cpsie i" ::: "memory");
}

static void control_step(uint32_t now_us)
{
    ecu_frame_t tx[ECU_TX_MAX];
    ecu_can_health_t health;
    can_health(&health);
    ecu_set_can_health(&s_ecu, &health);
    const uint8_t n = ecu_step(&s_ecu, now_us, tx, (uint8_t)ECU_TX_MAX);
    valve_dac_set_mv(ecu_valve_mv(&s_ecu));
    for (uint8_t i = 0U; (i < n) && (i < ECU_TX_MAX); i++) {
        (void)can_send(&tx[i]);
    }
    iwdg_refresh();
}

int main(void)
{
    static const ecu_config_t s_cfg = CTL_CONFIG_INIT;
#if PORT_LOCKSTEP
    const uint32_t k_rig_tick_id = 0x7F0UL;   /* RIG_Tick, dbc/suspension.dbc */
#endif
    valve_dac_init();
    const clock_source_t clk = clock_init();
    if (clk == CLOCK_FAILED) {
        fault_safe_state();
    }
    (void)iwdg_caused_reset();
    iwdg_init();
    timebase_init();

    const bool core_ok = (ecu_init(&s_ecu, &s_cfg) == ECU_OK);
    uint8_t rows = 0U;
    const ecu_rx_policy_t *table = ecu_rx_table(&rows);
    uint32_t ids[ECU_RX_ROWS + 1U];
    uint8_t n_ids = 0U;
    for (uint8_t i = 0U; (i < rows) && (i < ECU_RX_ROWS); i++) {
        ids[n_ids] = table[i].id;
        n_ids++;
    }
#if PORT_LOCKSTEP
    ids[n_ids] = k_rig_tick_id;
    n_ids++;
#endif
    (void)can_init(ids, n_ids);   /* no bus yet is fine: the core times out and stays passive */

    uint32_t done = timebase_ticks();
#if PORT_LOCKSTEP
    uint32_t virt_us = 0UL;
    uint16_t last_index = 0U;
#endif
    for (;;) {
        can_rx_item_t it;
        while (can_rx_pop(&it)) {
#if PORT_LOCKSTEP
            if (it.frame.id == k_rig_tick_id) {
                const uint16_t index = (uint16_t)((uint16_t)it.frame.data[0] |
                                                  (uint16_t)((uint16_t)it.frame.data[1] << 8));
                virt_us += 1000UL * (uint32_t)(uint16_t)(index - last_index);
                last_index = index;
                if (core_ok) {
                    control_step(virt_us);
                }
            } else if (core_ok) {
                (void)ecu_receive(&s_ecu, &it.frame, virt_us);
            } else {
                /* core not configured: drop */
            }
#else
            if (core_ok) {
                (void)ecu_receive(&s_ecu, &it.frame, it.t_us);
            }
#endif
        }
        const uint32_t ticks = timebase_ticks();
        if (ticks != done) {
            done = ticks;     /* more than one tick behind: one step; the core flags STEP_LATE */
#if PORT_LOCKSTEP
            iwdg_refresh();   /* lockstep: the plant paces the steps, the timer proves liveness */
#else
            if (core_ok) {
                control_step(timebase_now_us());
            } else {
                iwdg_refresh();   /* passive forever, no reset loop */
            }
#endif
        }
        wait_for_interrupt();
    }
}
