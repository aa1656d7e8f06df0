/*
 * test_main.c - main.c's own boot sequence and loop on the host (cmocka): main.c is compiled
 * into this file unchanged and linked against fakes of its drivers (board.h) and the real
 * core with the design's configuration for seed (ctl_config.h), so the loop that runs on the
 * STM32 runs here. The drivers themselves are tested on fake registers (test_drivers.c).
 *
 * The fakes form a small simulator: a microsecond clock, the TIM6 fallback tick (PORT_SYNC = 1:
 * PORT_TICK_US after the last re-arm), a sensor-frame script delivered into the CAN RX queue
 * with the plant's PLANT_Auth after every window's frames (its tag as the rig's node computes
 * it, under the key main.c is built with; forged in the windows the scenario chooses), and
 * cpu_sleep() (the loop's WFI) advancing the clock to the next event. A run ends by longjmp
 * from cpu_sleep at the scenario's end time, or from fault_safe_state (which never returns on
 * the target).
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#define main stm32_main        /* the port's entry point, called by the tests below */
#include "../main.c"
#undef main

#include "fw_test.h"

/* ---- the simulated board -------------------------------------------------------------------- */
#define LOG_MAX 64
typedef enum { EV_BYPASS_INIT, EV_DAC_INIT, EV_CLOCK, EV_IWDG_INIT, EV_TIMEBASE_INIT, EV_CAN_INIT,
               EV_FAULT } event_t;

static struct {
    uint32_t now_us, end_us, next_tick_us, ticks, serviced;
    /* sensor script: pairs of frames every period_us from first_us until stop_us */
    uint32_t first_us, period_us, stop_us, next_frame_us, seq;
    int16_t y[3];              /* body, wheel accel, travel readings (the parts' counts) */
    uint16_t p_a, p_b;         /* chamber pressures (counts) */
    can_rx_item_t rxq[CAN_RXQ_LEN];
    uint32_t rx_head, rx_tail;
    clock_source_t clock;
    bool bypass_energised, dac_enabled;
    int16_t dac_mv;
    uint32_t iwdg_refreshes, steps, last_step_us, min_step_gap_us, fault_calls;
    uint32_t last_refresh_us, max_refresh_gap_us;
    uint32_t active_steps, nonzero_dac_steps, energised_steps, frame_steps;
    uint32_t last_frame_us;
    /* CAN health: the controller goes bus-off at busoff_at_us (0: never) and again every
     * busoff_every_us (0: once); first_step_busoff_us: the first step that saw it */
    uint32_t busoff_at_us, busoff_every_us, first_step_busoff_us;
    bool stepped_after_busoff, energised_after_busoff;
    uint8_t state_after_busoff;
    uint32_t flags_after_busoff;
    /* the aggregated MAC: the plant's running tag and window counter (freshness); windows
     * forge_from .. forge_to - 1 carry a wrong tag; ECU_Auth frames the loop sent */
    mac_state_t mac, ecu_mac;      /* the plant's window; the node's view of the ECU's */
    uint32_t fresh;
    uint32_t forge_from, forge_to;
    uint32_t auth_sent, auth_bad, last_auth_fresh, last_auth_step;
    uint32_t forged_at_us, passive_at_us, zero_at_us;   /* 0: not (yet) */
    uint8_t state_at_passive;
    uint32_t flags_at_passive;
    uint32_t filter_ids[8];
    uint8_t n_filter_ids;
    event_t log[LOG_MAX];
    uint32_t nlog;
    jmp_buf out;
} g;

static const uint8_t k_key[MAC_KEY_BYTES] = SECOC_KEY_INIT;
#define WINDOW (SUSPENSION_PLANT_AUTH_CYCLE_TIME_MS / SUSPENSION_PLANT_CHASSIS_CYCLE_TIME_MS)

static void log_event(event_t e)
{
    if (g.nlog < LOG_MAX) {
        g.log[g.nlog] = e;
        g.nlog++;
    }
}

void bypass_init(void) { log_event(EV_BYPASS_INIT); g.bypass_energised = false; }
void bypass_set(bool energise) { g.bypass_energised = energise; }
void bypass_safe(void) { g.bypass_energised = false; }
void valve_dac_init(void) { log_event(EV_DAC_INIT); g.dac_mv = 0; g.dac_enabled = true; }
void valve_dac_set_mv(int16_t mv) { g.dac_mv = mv; }
void valve_dac_safe(void) { g.dac_mv = 0; }
clock_source_t clock_init(void) { log_event(EV_CLOCK); return g.clock; }
void iwdg_init(void) { log_event(EV_IWDG_INIT); g.last_refresh_us = g.now_us; }
bool iwdg_caused_reset(void) { return false; }
void iwdg_refresh(void)
{
    const uint32_t gap = g.now_us - g.last_refresh_us;
    if ((g.iwdg_refreshes > 0U) && (gap > g.max_refresh_gap_us)) {
        g.max_refresh_gap_us = gap;
    }
    g.last_refresh_us = g.now_us;
    g.iwdg_refreshes++;
}
void timebase_init(void) { log_event(EV_TIMEBASE_INIT); g.next_tick_us = g.now_us + PORT_TICK_US; }
uint32_t timebase_now_us(void) { return g.now_us; }
uint32_t timebase_ticks(void) { return g.ticks; }
void timebase_rearm(void) { g.next_tick_us = g.now_us + PORT_TICK_US; }
void timebase_serviced(uint32_t ticks) { g.serviced = ticks; }
bool can_init(const uint32_t *ids, uint8_t n)
{
    log_event(EV_CAN_INIT);
    for (uint8_t i = 0U; (i < n) && (i < 8U); i++) {
        g.filter_ids[i] = ids[i];
    }
    g.n_filter_ids = n;
    return true;
}
void can_abort_stale(void) { }
uint32_t can_tx_dropped(void) { return 0U; }
void can_stop(void) { }
/* The bus-off count as can_bxcan.c reports it: events since start, counting up to 255. */
void can_health(ecu_can_health_t *health)
{
    memset(health, 0, sizeof(*health));
    if ((g.busoff_at_us != 0U) && (g.now_us >= g.busoff_at_us)) {
        const uint32_t n = 1U + ((g.busoff_every_us != 0U) ? (g.now_us - g.busoff_at_us) / g.busoff_every_us : 0U);
        health->bus_off_count = (uint8_t)((n > 255U) ? 255U : n);
    }
}
bool can_rx_pop(can_rx_item_t *out)
{
    if (g.rx_tail == g.rx_head) {
        return false;
    }
    *out = g.rxq[g.rx_tail % CAN_RXQ_LEN];
    g.rx_tail++;
    return true;
}

/* Every ECU_ValveCmd the loop sends marks one control step: its time, and what the outputs were
 * set to by that step (main.c sets the DAC and the solenoid before it sends). */
bool can_send(const ecu_frame_t *frame)
{
    if (frame->id == SUSPENSION_ECU_AUTH_FRAME_ID) {
        /* the ECU's tag over the commands it sent since its last ECU_Auth, checked as the rig's
         * node checks it (the same layout as PLANT_Auth: tag bytes 0..3, freshness 4..5) */
        struct suspension_ecu_auth_t m;
        assert_int_equal(frame->dlc, SUSPENSION_ECU_AUTH_LENGTH);
        assert_int_equal(suspension_ecu_auth_unpack(&m, frame->data, frame->dlc), 0);
        const ecu_frame_t want = fw_plant_auth(&g.ecu_mac, k_key, m.eau_freshness, 0U);
        g.auth_bad += (memcmp(want.data, frame->data, 4U) != 0) ? 1U : 0U;
        g.auth_sent++;
        g.last_auth_fresh = m.eau_freshness;
        g.last_auth_step = g.steps;
    }
    if (frame->id == SUSPENSION_ECU_VALVE_CMD_FRAME_ID) {
        fw_mac_frame(&g.ecu_mac, frame);
        if (g.steps > 0U) {
            const uint32_t gap = g.now_us - g.last_step_us;
            if (gap < g.min_step_gap_us) {
                g.min_step_gap_us = gap;
            }
        }
        g.last_step_us = g.now_us;
        g.steps++;
        g.frame_steps += (g.now_us == g.last_frame_us) ? 1U : 0U;   /* stepped on fresh data */
        const bool active = ecu_state(&s_ecu) == (uint8_t)ECU_STATE_ACTIVE;
        g.active_steps += active ? 1U : 0U;
        g.nonzero_dac_steps += (g.dac_mv != 0) ? 1U : 0U;
        g.energised_steps += g.bypass_energised ? 1U : 0U;
        if ((g.busoff_at_us != 0U) && (g.now_us >= g.busoff_at_us) && !g.stepped_after_busoff) {
            g.stepped_after_busoff = true;        /* the first step that saw the bus-off */
            g.first_step_busoff_us = g.now_us;
            g.energised_after_busoff = g.bypass_energised;
            g.state_after_busoff = ecu_state(&s_ecu);
            g.flags_after_busoff = ecu_fault_flags(&s_ecu);
        }
        /* the solenoid is energised only in ACTIVE, and it is what the frame says */
        assert_true(!g.bypass_energised || active);
        assert_int_equal(fw_cmd_strut(frame), g.bypass_energised ? 1U : 0U);
        if ((g.forged_at_us != 0U) && (g.now_us >= g.forged_at_us)) {
            if ((g.passive_at_us == 0U) && !g.bypass_energised) {
                g.passive_at_us = g.now_us;
                g.state_at_passive = ecu_state(&s_ecu);
                g.flags_at_passive = ecu_fault_flags(&s_ecu);
            }
            if ((g.zero_at_us == 0U) && (g.dac_mv == 0)) {
                g.zero_at_us = g.now_us;
            }
        }
    }
    return true;
}

void fault_safe_state(void)
{
    log_event(EV_FAULT);
    g.fault_calls++;
    g.bypass_energised = false;
    g.dac_mv = 0;
    longjmp(g.out, 2);
}

static void deliver(can_rx_item_t it)
{
    assert_true(g.rx_head - g.rx_tail < CAN_RXQ_LEN);   /* the loop keeps up: no overflow */
    g.rxq[g.rx_head % CAN_RXQ_LEN] = it;
    g.rx_head++;
}

/* The window's PLANT_Auth (fw_plant_auth: the rig node's tag), forged if the scenario says so. */
static ecu_frame_t plant_auth(void)
{
    const bool forge = (g.fresh >= g.forge_from) && (g.fresh < g.forge_to);
    const ecu_frame_t f = fw_plant_auth(&g.mac, k_key, (uint16_t)g.fresh, forge ? 1U : 0U);
    if (forge && (g.forged_at_us == 0U)) {
        g.forged_at_us = g.now_us;
    }
    g.fresh++;
    return f;
}

/* The loop's WFI: advance the clock to the next event (a sensor pair or the TIM6 tick). */
void cpu_sleep(void)
{
    const bool frames = (g.period_us > 0U) && (g.next_frame_us < g.stop_us);
    const uint32_t t_next = (frames && (g.next_frame_us < g.next_tick_us)) ? g.next_frame_us : g.next_tick_us;
    if (t_next >= g.end_us) {
        longjmp(g.out, 1);
    }
    g.now_us = t_next;
    if (frames && (g.next_frame_us == t_next)) {
        /* the parts' noise: one count up and down every frame (readings that never change are a
         * stuck sensor to the core's monitor, sens.h) */
        const int16_t n = ((g.seq & 1U) != 0U) ? 1 : -1;
        const can_rx_item_t c = { fw_chassis((uint8_t)(g.seq & 15U), (int16_t)(g.y[0] + n), (int16_t)(g.y[1] - n),
                                             (int16_t)(g.y[2] + n), 0U), t_next };
        /* the chamber pressures of a symmetric valve: one count of noise, their sum the supply's */
        const can_rx_item_t a = { fw_actuator((uint8_t)(g.seq & 15U), (uint16_t)(g.p_a + (uint16_t)(g.seq & 1U)),
                                              (uint16_t)(g.p_b - (uint16_t)(g.seq & 1U)), 0U), t_next };
        deliver(c);
        deliver(a);
        fw_mac_frame(&g.mac, &c.frame);
        fw_mac_frame(&g.mac, &a.frame);
        if ((g.seq % WINDOW) == (WINDOW - 1U)) {
            const can_rx_item_t au = { plant_auth(), t_next };
            deliver(au);
        }
        g.last_frame_us = t_next;
        g.seq++;
        g.next_frame_us += g.period_us;
    }
    if (g.next_tick_us == t_next) {
        g.ticks++;
        g.next_tick_us += PORT_TICK_US;
    }
}

static void board_reset(uint32_t period_us, uint32_t stop_us, uint32_t end_us)
{
    memset(&g, 0, sizeof(g));
    memset(&s_ecu, 0, sizeof(s_ecu));
    g.clock = CLOCK_HSE_PLL;
    g.first_us = 300U;
    g.next_frame_us = g.first_us;
    g.period_us = period_us;
    g.stop_us = stop_us;
    g.end_us = end_us;
    g.min_step_gap_us = UINT32_MAX;
    mac_init(&g.mac, k_key);
    mac_init(&g.ecu_mac, k_key);
    g.forge_from = UINT32_MAX;
    /* a car held 2.4 mm off its static height, the strut's force 0: the estimate, and r, != 0 */
    const int16_t y[3] = { 120, 30, -40 };
    memcpy(g.y, y, sizeof(y));
    /* the pressures at F = 0 about half the supply (the sensor monitor's pressure sum, sens.h) */
    static const ecu_config_t cfg = CTL_CONFIG_INIT;
    const int32_t psum = (cfg.sens.psum_lo + cfg.sens.psum_hi) / 2;
    g.p_a = (uint16_t)(psum / 2);
    g.p_b = (uint16_t)(psum - (psum / 2));
}

static int run(void)
{
    const int why = setjmp(g.out);
    if (why == 0) {
        (void)stm32_main();
    }
    return why;
}

/* ---- scenarios ----------------------------------------------------------------------------- */

/* Boot order: the outputs are made safe first (solenoid pin low, DAC at 0 V), on the reset
 * clock, before the clock tree, the watchdog, the time base and CAN. */
static void test_boot_makes_outputs_safe_first(void **state)
{
    (void)state;
    board_reset(1000U, 0U, 5000U);
    assert_int_equal(run(), 1);
    const event_t want[] = { EV_BYPASS_INIT, EV_DAC_INIT, EV_CLOCK, EV_IWDG_INIT, EV_TIMEBASE_INIT, EV_CAN_INIT };
    assert_true(g.nlog >= 6U);
    for (size_t i = 0U; i < sizeof(want) / sizeof(want[0]); i++) {
        assert_int_equal(g.log[i], want[i]);
    }
    assert_false(g.bypass_energised);
    assert_int_equal(g.dac_mv, 0);
}

/* Sensor pairs every 1 ms: one step per pair, right after it (not on the fallback tick) once the
 * first PORT_MIN_STEP_US after boot have passed, the watchdog refreshed by every step, ACTIVE
 * after the qualification with a valve command. */
static void test_steps_follow_the_sensor_frames(void **state)
{
    (void)state;
    board_reset(1000U, UINT32_MAX, 300000U);
    assert_int_equal(run(), 1);
    assert_int_equal(g.fault_calls, 0U);
    assert_in_range(g.steps, 295U, 301U);
    assert_true(g.ticks <= 2U);                           /* only while the schedule locks on */
    assert_true(g.frame_steps >= g.steps - 2U);          /* then every step on fresh data */
    assert_true(g.min_step_gap_us >= PORT_MIN_STEP_US);
    assert_int_equal(g.iwdg_refreshes, g.steps);
    assert_true(g.max_refresh_gap_us <= PORT_TICK_US);   /* < the IWDG's 3.4 ms at its fastest */
    assert_true(g.active_steps >= g.steps - 30U);          /* qualification 20 ms, then ACTIVE */
    /* the first sched_settle active periods ride the passive path at 0 V (the estimate settling
     * after the start, ctl.c), then a valve command */
    const ecu_config_t cfg = CTL_CONFIG_INIT;
    assert_true((g.nonzero_dac_steps + cfg.sched.sched_settle) >= (g.active_steps - 10U));
    assert_true(g.nonzero_dac_steps > 0U);
    assert_true(g.energised_steps > 0U);
}

/* The sensor frames stop: the loop keeps stepping on the TIM6 fallback tick (every
 * PORT_TICK_US), the core times its inputs out, and the outputs end safe: valve at 0 V, the
 * solenoid de-energised (bypass open), with the watchdog still refreshed (no reset loop). */
static void test_lost_data_ends_in_the_safe_state(void **state)
{
    (void)state;
    board_reset(1000U, 200000U, 500000U);
    assert_int_equal(run(), 1);
    assert_int_equal(g.fault_calls, 0U);
    assert_true(g.active_steps > 150U);                   /* it was active while the data came */
    const uint32_t tick_steps = (500000U - 200000U) / PORT_TICK_US;
    assert_in_range(g.ticks, tick_steps - 2U, tick_steps + 1U);
    assert_in_range(g.steps, 199U + g.ticks - 1U, 201U + g.ticks);
    assert_true(ecu_state(&s_ecu) != (uint8_t)ECU_STATE_ACTIVE);
    assert_int_equal(g.dac_mv, 0);
    assert_false(g.bypass_energised);
    assert_true(g.max_refresh_gap_us <= PORT_TICK_US);
}

/* A babbling sender (sensor pairs every 200 us): never two steps closer than PORT_MIN_STEP_US. */
static void test_steps_are_rate_limited(void **state)
{
    (void)state;
    board_reset(200U, UINT32_MAX, 100000U);
    assert_int_equal(run(), 1);
    assert_true(g.steps > 50U);
    assert_true(g.min_step_gap_us >= PORT_MIN_STEP_US);
    assert_true(g.steps <= 100000U / PORT_MIN_STEP_US + 1U);
}

/* The clock tree does not lock: the safe state before the watchdog, the core never steps. */
static void test_clock_failure_is_the_safe_state(void **state)
{
    (void)state;
    board_reset(1000U, UINT32_MAX, 100000U);
    g.clock = CLOCK_FAILED;
    assert_int_equal(run(), 2);
    assert_int_equal(g.fault_calls, 1U);
    assert_int_equal(g.steps, 0U);
    assert_int_equal(g.log[g.nlog - 1U], EV_FAULT);
    assert_int_equal(g.log[g.nlog - 2U], EV_CLOCK);
    assert_false(g.bypass_energised);
    assert_int_equal(g.dac_mv, 0);
}

/* The loop reports every tick it sees to the stall check (timebase.c), so a running loop is
 * never taken for a stalled one: after each pass, at most one tick is unreported. */
static void test_loop_reports_ticks_to_the_stall_check(void **state)
{
    (void)state;
    board_reset(1000U, 100000U, 400000U);
    assert_int_equal(run(), 1);
    assert_true(g.ticks > 200U);
    assert_true(g.ticks - g.serviced < PORT_STALL_TICKS);
}

/* main.c's CAN health -> supervisor link (ecu_set_can_health before each step): a bus-off
 * reported by the driver, while the sensor frames keep coming, opens the bypass on the first step
 * that sees it (DEGRADED, ST_FltBusOff: every row forgotten); with the frames still arriving the
 * ECU qualifies again and returns to ACTIVE. */
static void test_bus_off_opens_the_bypass_at_once(void **state)
{
    (void)state;
    board_reset(1000U, UINT32_MAX, 250000U);
    g.busoff_at_us = 200000U;
    assert_int_equal(run(), 1);
    assert_true(g.active_steps > 150U);
    assert_true(g.stepped_after_busoff);
    assert_true(g.first_step_busoff_us - g.busoff_at_us <= PORT_TICK_US);
    assert_false(g.energised_after_busoff);                /* bypass open on that very step */
    assert_int_equal(g.state_after_busoff, (uint8_t)ECU_STATE_DEGRADED);
    assert_true((g.flags_after_busoff & ECU_FAULT_BUS_OFF) != 0U);
    assert_int_equal(ecu_state(&s_ecu), (uint8_t)ECU_STATE_ACTIVE);   /* requalified on fresh frames */
}

/* A controller that goes bus-off again and again (every 2 ms), the sensor frames arriving in
 * between: each new bus-off restarts the qualification, so the valve ramps to 0 V (at most
 * 10 V / 0.2 V per step = 50 steps) and stays there with the bypass open, FAILSAFE. */
static void test_repeated_bus_off_ends_at_0v_with_the_bypass_open(void **state)
{
    (void)state;
    board_reset(1000U, UINT32_MAX, 300000U);
    g.busoff_at_us = 200000U;
    g.busoff_every_us = 2000U;
    assert_int_equal(run(), 1);
    assert_int_equal(g.fault_calls, 0U);
    assert_true(g.active_steps > 150U);
    assert_false(g.energised_after_busoff);
    assert_int_equal(g.state_after_busoff, (uint8_t)ECU_STATE_DEGRADED);
    assert_int_equal(ecu_state(&s_ecu), (uint8_t)ECU_STATE_FAILSAFE);
    assert_int_equal(g.dac_mv, 0);
    assert_false(g.bypass_energised);
    assert_true((ecu_fault_flags(&s_ecu) & ECU_FAULT_BUS_OFF) != 0U);
    assert_true(g.frame_steps >= g.steps - 40U);           /* the data never stopped */
}

/* The aggregated MAC on the port: PLANT_Auth is in the acceptance filter list (its ID from the
 * generated header), every window of genuine frames verifies (never blocked: ACTIVE throughout
 * as without the MAC), and each PLANT_Auth is answered by an ECU_Auth with its freshness after
 * the next step, through the CAN mailboxes. */
static void test_genuine_windows_verify_and_ecu_auth_is_sent(void **state)
{
    (void)state;
    board_reset(1000U, UINT32_MAX, 300000U);
    assert_int_equal(run(), 1);
    bool filtered = false;
    for (uint8_t i = 0U; i < g.n_filter_ids; i++) {
        filtered = filtered || (g.filter_ids[i] == SUSPENSION_PLANT_AUTH_FRAME_ID);
    }
    assert_true(filtered);
    assert_int_equal(g.n_filter_ids, ECU_RX_ROWS + 1U);
    assert_false(auth_rx_blocked(&s_auth.rx));
    assert_true(s_auth.rx.fresh_known);
    assert_int_equal(s_auth.rx.fresh, (uint16_t)(g.fresh - 1U));          /* the newest verified */
    assert_in_range(g.auth_sent, g.fresh - 1U, g.fresh);                  /* one per PLANT_Auth */
    assert_true(g.auth_sent >= 14U);
    assert_in_range(g.last_auth_fresh, g.fresh - 2U, g.fresh - 1U);
    assert_int_equal(g.auth_bad, 0U);                                     /* each tag the node's */
    assert_true((ecu_fault_flags(&s_ecu) & ECU_FAULT_AUTH) == 0U);
    assert_int_equal(ecu_state(&s_ecu), (uint8_t)ECU_STATE_ACTIVE);
    assert_true(g.active_steps >= g.steps - 30U);
}

/* A forged PLANT_Auth (wrong tag over a window of frames the ECU received in full): the strut
 * passive on the step after it (BOUND_AUTH: <= window + 2 steps after the forged window began),
 * ST_FltAuth, the valve ramped to 0 V within the E2E ramp (vecu's bound: 72 ms from the
 * window's start); genuine windows after it: ACTIVE again. */
static void test_forged_plant_auth_takes_the_strut_passive_and_0v(void **state)
{
    (void)state;
    board_reset(1000U, UINT32_MAX, 400000U);
    g.forge_from = 10U;          /* the 11th window (200-220 ms), ACTIVE with a valve command */
    g.forge_to = 11U;
    assert_int_equal(run(), 1);
    assert_true(g.forged_at_us != 0U);
    const uint32_t window_start = g.forged_at_us - ((WINDOW - 1U) * 1000U);
    assert_true(g.passive_at_us != 0U);
    assert_true(g.passive_at_us - window_start <= (WINDOW + 2U) * 1000U);
    assert_true(g.passive_at_us - g.forged_at_us <= 2U * 1000U);          /* after the fact: that step */
    assert_int_equal(g.state_at_passive, (uint8_t)ECU_STATE_DEGRADED);    /* left ACTIVE for the MAC */
    assert_true((g.flags_at_passive & ECU_FAULT_AUTH) != 0U);
    assert_true(g.zero_at_us != 0U);
    assert_true(g.zero_at_us - window_start <= 72000U);
    print_message("forged PLANT_Auth: strut passive %u us, 0 V %u us after it (the window began %u us before it)\n",
                  (unsigned)(g.passive_at_us - g.forged_at_us), (unsigned)(g.zero_at_us - g.forged_at_us),
                  (unsigned)(g.forged_at_us - window_start));
    assert_true((ecu_fault_flags(&s_ecu) & ECU_FAULT_AUTH) == 0U);        /* verified again */
    assert_int_equal(ecu_state(&s_ecu), (uint8_t)ECU_STATE_ACTIVE);
    assert_false(auth_rx_blocked(&s_auth.rx));
}

/* A forger from 200 ms on: every window fails, the ECU never goes ACTIVE again, FAILSAFE at 0 V
 * with the bypass open, ST_FltAuth set. */
static void test_forged_windows_keep_the_strut_passive(void **state)
{
    (void)state;
    board_reset(1000U, UINT32_MAX, 400000U);
    g.forge_from = 10U;
    g.forge_to = UINT32_MAX;
    assert_int_equal(run(), 1);
    assert_true(auth_rx_blocked(&s_auth.rx));
    assert_int_equal(ecu_state(&s_ecu), (uint8_t)ECU_STATE_FAILSAFE);
    assert_true((ecu_fault_flags(&s_ecu) & ECU_FAULT_AUTH) != 0U);
    assert_int_equal(g.dac_mv, 0);
    assert_false(g.bypass_energised);
    assert_true(g.zero_at_us - g.forged_at_us <= 72000U);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_boot_makes_outputs_safe_first),
        cmocka_unit_test(test_steps_follow_the_sensor_frames),
        cmocka_unit_test(test_lost_data_ends_in_the_safe_state),
        cmocka_unit_test(test_steps_are_rate_limited),
        cmocka_unit_test(test_clock_failure_is_the_safe_state),
        cmocka_unit_test(test_loop_reports_ticks_to_the_stall_check),
        cmocka_unit_test(test_bus_off_opens_the_bypass_at_once),
        cmocka_unit_test(test_repeated_bus_off_ends_at_0v_with_the_bypass_open),
        cmocka_unit_test(test_genuine_windows_verify_and_ecu_auth_is_sent),
        cmocka_unit_test(test_forged_plant_auth_takes_the_strut_passive_and_0v),
        cmocka_unit_test(test_forged_windows_keep_the_strut_passive),
    };
    return cmocka_run_group_tests_name("stm32f446 main.c loop (host, driver fakes)", tests, NULL, NULL);
}
