/*
 * main.c - STM32F446RE ECU: glue between the drivers (board.h) and the portable core (ecu.h).
 *
 * Boot: bypass solenoid de-energised (bypass open) and valve DAC to 0 V first (still on the
 * 16 MHz reset clock), clock tree, watchdog, time base, core init, CAN with acceptance filters
 * from the core's RX table.
 * Run (thread mode; ISRs only queue frames and count ticks):
 *     drain the CAN RX queue with each frame's ISR time stamp through the aggregated MAC
 *     (auth_link.h, the same as vecu --auth-key): PLANT_Auth to the verifier, every other frame
 *     to ecu_receive() and, accepted, into the verifier's window;
 *     on a step (see below): ecu_auth_fault() while the verifier is blocked (strut passive,
 *     ramp to 0 V), CAN health -> ecu_set_can_health(), ecu_step(), valve DAC and
 *     bypass solenoid (ecu_strut_active: CMD_StrutActive of this step), send tx[0..n-1] in order,
 *     refresh the watchdog; then, outside the step, the commands into the ECU's window and
 *     ECU_Auth after the step that follows a PLANT_Auth (a third mailbox); report the ticks seen
 *     to the stall check (timebase.c: outputs safe when the loop misses PORT_STALL_TICKS, before
 *     the watchdog fires); sleep until the next interrupt (cpu_sleep). No assembly here:
 *     tests/test_main.c runs this file on the host.
 * The MAC's key is a provisioned constant (s_key, from the generated secoc_key.h: the rig's test
 * key, mk/mcu.mk); a deployment's key is the secure element's job (docs/firmware-core.md).
 * If the core rejects its configuration or the clock does not lock, the valve stays at 0 V, the
 * bypass open, and no control step runs (ecu.h contract).
 *
 * Step timing (PORT_SYNC = 1, default; the same schedule as the virtual ECU's real-time mode):
 * the step runs as soon as both sensor frames of a new sample have been accepted, at most once
 * per PORT_MIN_STEP_US; TIM6 is re-armed at every step and fires PORT_TICK_US after it, so the
 * ECU keeps stepping (and times out its inputs) when data is late or missing. Latency from the
 * sensor frames to the valve command is then the step time (~10 us), not 0..1 ms of phase.
 * PORT_SYNC = 0 (make firmware MCU_SYNC=0): a plain free-running 1 kHz TIM6 tick.
 *
 * PORT_LOCKSTEP (make firmware MCU_LOCKSTEP=1, HIL rig only): the plant's RIG_Tick is
 * accepted too and each RIG_Tick runs one step on the lockstep clock of tick.h (k ms while the
 * ticks run forward; a repeated or backward tick is reported with ecu_clock_fault); frames are
 * stamped with the time of the coming step (as the virtual ECU does). Never for a vehicle.
 */
#include <stdint.h>
#include <stdbool.h>
#include "board.h"
#include "ecu.h"
#include "auth_link.h"
#include "ctl_config.h"
#include "secoc_key.h"
#include "suspension.h"
#include "tick.h"

#ifndef PORT_LOCKSTEP
#define PORT_LOCKSTEP 0
#endif
#define PORT_MIN_STEP_US (ECU_STEP_PERIOD_US / 2UL)   /* never two steps closer (a babbling sender):
                                                       * the core flags closer ones early */
static ecu_t s_ecu;
static auth_link_t s_auth;

static uint8_t control_step(uint32_t now_us, ecu_frame_t tx[ECU_TX_MAX])
{
    ecu_can_health_t health;
    can_health(&health);
    ecu_set_can_health(&s_ecu, &health);
    const uint8_t n = ecu_step(&s_ecu, now_us, tx, (uint8_t)ECU_TX_MAX);
    valve_dac_set_mv(ecu_valve_mv(&s_ecu));
    bypass_set(ecu_strut_active(&s_ecu));     /* CMD_StrutActive: energised only when active */
    can_abort_stale();
    for (uint8_t i = 0U; (i < n) && (i < ECU_TX_MAX); i++) {
        (void)can_send(&tx[i]);
    }
    iwdg_refresh();
    return n;
}

/* One step with the MAC around it: the verifier's verdict into the core before the step, the
 * step's commands into the ECU's window and its ECU_Auth after it (outside control_step). */
static void authenticated_step(uint32_t now_us)
{
    ecu_frame_t tx[ECU_TX_MAX];
    (void)auth_link_before_step(&s_auth, &s_ecu);
    const uint8_t n = control_step(now_us, tx);
    ecu_frame_t af;
    if (auth_link_after_step(&s_auth, tx, n, &af)) {
        (void)can_send(&af);
    }
}

int main(void)
{
    static const ecu_config_t s_cfg = CTL_CONFIG_INIT;
    static const uint8_t s_key[MAC_KEY_BYTES] = SECOC_KEY_INIT;
    const uint32_t k_auth_id = SUSPENSION_PLANT_AUTH_FRAME_ID;       /* generated from the DBC */
#if PORT_LOCKSTEP
    const uint32_t k_rig_tick_id = SUSPENSION_RIG_TICK_FRAME_ID;   /* generated from the DBC */
#endif
    bypass_init();
    valve_dac_init();
    const clock_source_t clk = clock_init();
    if (clk == CLOCK_FAILED) {
        fault_safe_state();
    }
    (void)iwdg_caused_reset();
    iwdg_init();
    timebase_init();

    const bool core_ok = (ecu_init(&s_ecu, &s_cfg) == ECU_OK);
    auth_link_init(&s_auth, s_key);
    uint8_t rows = 0U;
    const ecu_rx_policy_t *table = ecu_rx_table(&rows);
    uint32_t ids[ECU_RX_ROWS + 2U];
    uint8_t n_ids = 0U;
    for (uint8_t i = 0U; (i < rows) && (i < ECU_RX_ROWS); i++) {
        ids[n_ids] = table[i].id;
        n_ids++;
    }
    ids[n_ids] = k_auth_id;       /* PLANT_Auth: not in the core's table, the verifier's frame */
    n_ids++;
#if PORT_LOCKSTEP
    ids[n_ids] = k_rig_tick_id;
    n_ids++;
#endif
    (void)can_init(ids, n_ids);   /* no bus yet is fine: the core times out and stays passive */

    uint32_t done = timebase_ticks();
    timebase_serviced(done);     /* the loop starts: the stall check is armed from here */
#if PORT_LOCKSTEP
    ecu_tick_clock_t tick_clk;
    ecu_tick_clock_init(&tick_clk);
#else
    bool new_chs = false;
    bool new_act = false;
    uint32_t last_step_us = timebase_now_us();
#endif
    for (;;) {
        can_rx_item_t it;
        while (can_rx_pop(&it)) {
#if PORT_LOCKSTEP
            uint16_t index = 0U;
            if (ecu_tick_index(&it.frame, &index)) {
                uint32_t virt_us = 0UL;
                if (ecu_tick_clock(&tick_clk, index, &virt_us) == ECU_TICK_BACK) {
                    ecu_clock_fault(&s_ecu);
                }
                if (core_ok) {
                    authenticated_step(virt_us);
                }
            } else if (it.frame.id == k_rig_tick_id) {
                /* a RIG_Tick of the wrong DLC: not a step */
            } else if (core_ok) {
                /* stamped with the time of the coming step, as the virtual ECU does */
                (void)auth_link_receive(&s_auth, &s_ecu, &it.frame, tick_clk.now_us + ECU_STEP_PERIOD_US, NULL);
            } else {
                /* core not configured: drop */
            }
#else
            ecu_rx_result_t r = ECU_RX_IGNORED;
            if (core_ok) {
                (void)auth_link_receive(&s_auth, &s_ecu, &it.frame, it.t_us, &r);
            }
            if (r == ECU_RX_ACCEPTED) {
                if (it.frame.id == table[ECU_RX_CHASSIS].id) {
                    new_chs = true;
                } else {
                    new_act = true;
                }
            }
#endif
        }
        const uint32_t ticks = timebase_ticks();
#if PORT_LOCKSTEP
        if (ticks != done) {
            done = ticks;
            timebase_serviced(done);
            iwdg_refresh();   /* lockstep: the plant paces the steps, the timer proves liveness */
        }
#else
        const uint32_t now = timebase_now_us();
        const bool fresh = new_chs && new_act && (PORT_SYNC == 1);
        if ((ticks != done) || fresh) {
            done = ticks;
            timebase_serviced(done);
            if ((now - last_step_us) >= PORT_MIN_STEP_US) {
                last_step_us = now;
                new_chs = false;
                new_act = false;
                timebase_rearm();
                if (core_ok) {
                    authenticated_step(now);
                } else {
                    iwdg_refresh();   /* passive forever, no reset loop */
                }
            }
        }
#endif
        cpu_sleep();
    }
}
