/* test_sup.c - every supervisor transition, the bounded fail-safe ramp, qualification. */
#include "fw_test.h"

static ecu_config_t cfg;
static ecu_t ecu;
static uint32_t k;                      /* step index; step k runs at t = k ms + 100 us */
static const int16_t x_push[4] = { -2000, 0, 0, 0 };   /* r = +236 N: TDC drives u positive */

static int setup(void **state)
{
    (void)state;
    cfg = fw_cfg();
    k = 0U;
    return (ecu_init(&ecu, &cfg) == ECU_OK) ? 0 : -1;
}

/* Steps without any received frame (bypass invariant checked on each, fw_step_checked). */
static void run_silent(uint32_t steps)
{
    for (uint32_t i = 0U; i < steps; i++) {
        (void)fw_step_checked(&ecu, k * 1000U + 100U);
        k++;
    }
}

/* The strut of the last step, from the accessor and from the frame on the bus alike (a macro, so
 * that a failure names the caller's line). */
#define assert_strut(active) do { \
        assert_int_equal(ecu_strut_active(&ecu), (active)); \
        assert_int_equal(fw_cmd_strut(&fw_last_cmd), (active) ? 1U : 0U); \
    } while (0)

static void go_active(void)
{
    (void)fw_run(&ecu, &k, 20U, x_push, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_INIT);     /* 19.x ms < qual 20 ms */
    (void)fw_run(&ecu, &k, 1U, x_push, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
}

static void test_init_passive_until_qualified(void **state)
{
    (void)state;
    run_silent(50U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_INIT);
    assert_int_equal(ecu_valve_mv(&ecu), 0);
    assert_strut(false);                                  /* INIT: bypass open */
    (void)fw_run(&ecu, &k, 20U, x_push, 0);               /* qualifying: still open */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_INIT);
    assert_strut(false);
    (void)fw_run(&ecu, &k, 1U, x_push, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_strut(true);                                   /* closed with the loop's first step */
    assert_true(ecu_valve_mv(&ecu) > 0);
    assert_true(ecu_force_ref_q16_n(&ecu) > 0);
}

static void test_active_to_degraded_to_failsafe_bounded(void **state)
{
    (void)state;
    go_active();
    (void)fw_run(&ecu, &k, 100U, x_push, 0);              /* actuator never responds: u saturates */
    assert_int_equal(ecu_valve_mv(&ecu), 10000);
    const uint32_t t_last_data = (k - 1U) * 1000U;
    /* data stops: 3 silent steps within the 3.5 ms timeout keep ACTIVE on the last sample */
    run_silent(3U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_strut(true);
    run_silent(1U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_DEGRADED);
    assert_strut(false);                                   /* bypass open with the ramp's first step */
    assert_int_equal(ecu_valve_mv(&ecu), 10000 - 200);     /* ramp started this step */
    assert_int_equal(ecu_force_ref_q16_n(&ecu), 0);
    assert_int_equal(ecu.fault_count, 1);
    uint32_t steps = 1U;
    while ((ecu_state(&ecu) == ECU_STATE_DEGRADED) && (steps < 1000U)) {
        run_silent(1U);
        steps++;
    }
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    assert_int_equal(ecu_valve_mv(&ecu), 0);
    assert_int_equal(steps, 10000 / 200);                  /* v_max / ramp steps */
    /* bound: last data -> 0 V within timeout + 1 period + v_max/ramp periods */
    const uint32_t t_zero = (k - 1U) * 1000U + 100U;
    assert_true((t_zero - t_last_data) <= (3500U + 1000U + 50U * 1000U));
    assert_int_equal(ecu.fault_count, 2);
    run_silent(100U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    assert_int_equal(ecu_valve_mv(&ecu), 0);
    assert_strut(false);
}

static void test_failsafe_to_active_after_qualification(void **state)
{
    (void)state;
    go_active();
    run_silent(100U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    /* valid data, but interrupted before 20 ms: stays FAILSAFE */
    (void)fw_run(&ecu, &k, 15U, x_push, 0);
    run_silent(5U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    /* 20 ms without interruption: ACTIVE, loop restarted from 0 V */
    (void)fw_run(&ecu, &k, 20U, x_push, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    assert_strut(false);
    (void)fw_run(&ecu, &k, 1U, x_push, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_strut(true);
    assert_int_equal(ecu.tdc.ua_mv, ecu.u_mv);
}

static void test_degraded_to_active_bumpless(void **state)
{
    (void)state;
    go_active();
    (void)fw_run(&ecu, &k, 100U, x_push, 0);
    /* a sensor-fault frame pair: DEGRADED at once (no timeout wait) */
    ecu_frame_t c = fw_chassis((uint8_t)(k & 15U), 0, 0, 0, 1U);
    ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
    (void)ecu_receive(&ecu, &c, k * 1000U);
    (void)ecu_receive(&ecu, &a, k * 1000U);
    (void)fw_step_checked(&ecu, k * 1000U + 100U);
    k++;
    assert_int_equal(ecu_state(&ecu), ECU_STATE_DEGRADED);
    assert_strut(false);                                   /* sensor fault: bypass open at once */
    /* valid again: ramp continues during qualification, then ACTIVE from the ramped value */
    (void)fw_run(&ecu, &k, 20U, x_push, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_DEGRADED);
    assert_strut(false);                                   /* open while qualifying */
    const q16_16_t ramped = ecu.u_mv;
    assert_int_equal(fxp_q16_to_i16(ramped), 10000 - 21 * 200);
    (void)fw_run(&ecu, &k, 1U, x_push, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_strut(true);
    /* the first active step starts from u_a = ramped value, not from 0 */
    assert_true(ecu.u_mv > ramped);
}

static void test_single_bad_frame_tolerated(void **state)
{
    (void)state;
    go_active();
    ecu_frame_t c = fw_chassis((uint8_t)(k & 15U), 0, 0, 0, 0U);
    c.data[3] ^= 1U;                                      /* CRC error */
    (void)ecu_receive(&ecu, &c, k * 1000U);
    (void)fw_step_checked(&ecu, k * 1000U + 100U);
    k++;
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_strut(true);                                   /* one bad frame: strut stays active */
    (void)fw_run(&ecu, &k, 5U, x_push, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_int_equal(ecu.reject_count, 1);
}

static void test_negative_ramp_and_degraded_at_zero(void **state)
{
    (void)state;
    const int16_t x_pull[4] = { 2000, 0, 0, 0 };
    go_active();
    (void)fw_run(&ecu, &k, 100U, x_pull, 0);
    assert_int_equal(ecu_valve_mv(&ecu), -10000);
    run_silent(4U);
    assert_int_equal(ecu_valve_mv(&ecu), -9800);
    run_silent(49U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    /* ACTIVE at exactly 0 V when data stops: DEGRADED and FAILSAFE in the same step */
    const int16_t zero[4] = { 0, 0, 0, 0 };
    (void)fw_run(&ecu, &k, 21U, zero, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_int_equal(ecu_valve_mv(&ecu), 0);
    run_silent(4U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    assert_strut(false);
    assert_int_equal(ecu.fault_count, 4);
}

static void test_active_saturation_flags(void **state)
{
    (void)state;
    const int16_t x_big[4] = { -9000, 0, 0, 0 };          /* r = +1064 N > 684 N limit */
    go_active();
    (void)fw_run(&ecu, &k, 29U, x_big, 0);            /* ends before the step-50 status clears flags */
    assert_int_equal(ecu_force_ref_q16_n(&ecu), cfg.lqr.force_limit_n);
    assert_true((ecu_fault_flags(&ecu) & (ECU_FAULT_FORCE_SAT | ECU_FAULT_VALVE_SAT)) ==
                (ECU_FAULT_FORCE_SAT | ECU_FAULT_VALVE_SAT));
}

/* The fault word as an ECU_Status frame carries it (its ST_Flt* signals, unpacked). */
static uint32_t status_flags(const ecu_frame_t *f)
{
    struct suspension_ecu_status_t m;
    assert_int_equal(suspension_ecu_status_unpack(&m, f->data, f->dlc), 0);
    return suspension_ecu_status_flags_get(&m);
}

/* `steps` periods on a memoryless actuator F = gamma * u (one period late, as the plant);
 * returns the fault word of the last ECU_Status sent. */
static uint32_t run_on_actuator(double gamma, uint32_t steps)
{
    ecu_frame_t tx[ECU_TX_MAX];
    uint32_t flags = 0U;
    for (uint32_t i = 0U; i < steps; i++) {
        const double f = gamma * (double)ecu_valve_mv(&ecu) / 1000.0;
        const int16_t fc = (int16_t)((f > 32767.0) ? 32767.0 : ((f < -32768.0) ? -32768.0 : f));
        fw_feed(&ecu, k, k * 1000U, x_push, fc);
        if (ecu_step(&ecu, k * 1000U + 100U, tx, (uint8_t)ECU_TX_MAX) == 2U) {
            flags = status_flags(&tx[1]);
        }
        fw_last_cmd = tx[0];
        assert_int_equal(fw_cmd_strut(&tx[0]), ecu_strut_active(&ecu) ? 1U : 0U);
        k++;
    }
    return flags;
}

/* An actuator three times stronger than the design's (kappa = 3, memoryless): the force loop
 * oscillates, the monitor halves its feedback, the ECU stays ACTIVE and every ECU_Status from
 * then on carries DETUNED; a FAILSAFE episode and re-activation keep the level. */
static void test_oscillation_detuned_and_reported(void **state)
{
    (void)state;
    const double gamma = 3.0 * 65536.0 * 1000.0 / (double)cfg.tdc.g_mv_per_n;   /* N/V */
    go_active();
    assert_int_equal(run_on_actuator(gamma / 3.0, 30U) & ECU_FAULT_DETUNED, 0U);  /* kappa = 1 */
    assert_int_not_equal(run_on_actuator(gamma, 500U) & ECU_FAULT_DETUNED, 0U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_int_equal(ecu.tdc.detune, 1U);
    run_silent(100U);                                   /* inputs lost: ramp, FAILSAFE */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    (void)fw_run(&ecu, &k, 21U, x_push, 0);             /* qualified again */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_int_equal(ecu.tdc.detune, 1U);
    assert_int_not_equal(run_on_actuator(gamma, 30U) & ECU_FAULT_DETUNED, 0U);
}

/* The monitor allowed one halving only (osc_max_level = 1) on an actuator six times too strong:
 * kappa 3 after the halving still oscillates, so the ECU ramps the valve to passive within the
 * fail-safe bound, stays there although its inputs are valid, and reports OSC_PERSISTS; only
 * ecu_init clears it. */
static void test_oscillation_that_persists_goes_passive_and_latches(void **state)
{
    (void)state;
    cfg.monitor.osc_max_level = 1U;
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    const double gamma = 6.0 * 65536.0 * 1000.0 / (double)cfg.tdc.g_mv_per_n;   /* kappa = 6 */
    go_active();
    uint32_t steps = 0U;
    while ((ecu_state(&ecu) == ECU_STATE_ACTIVE) && (steps < 1000U)) {
        (void)run_on_actuator(gamma, 1U);
        steps++;
    }
    assert_int_equal(ecu_state(&ecu), ECU_STATE_DEGRADED);
    assert_strut(false);                                  /* the latch opens the bypass at once */
    assert_int_equal(ecu.tdc.detune, 1U);
    assert_true(ecu.tdc.osc_persists);
    assert_int_equal(ecu.fault_count, 1);
    /* bounded: |u| <= 10 V falls by 200 mV a step, so 0 V within 50 steps */
    (void)run_on_actuator(gamma, 50U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    assert_int_equal(ecu_valve_mv(&ecu), 0);
    const uint32_t flags = run_on_actuator(gamma, 200U);   /* valid inputs, qualified long since */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    assert_int_equal(ecu_valve_mv(&ecu), 0);
    assert_int_not_equal(flags & ECU_FAULT_OSC_PERSISTS, 0U);
    assert_int_not_equal(flags & ECU_FAULT_DETUNED, 0U);
    assert_strut(false);                                  /* latched passive, inputs valid */
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);       /* restart: qualifies and runs again */
    go_active();
    assert_false(ecu.tdc.osc_persists);
}

/* Every input fault the RX table knows, held from step k on: the strut goes passive no later
 * than the row timeout after the last valid frame (plus the step that sees it) and stays
 * passive through the ramp and FAILSAFE; the bypass never closes again while the fault lasts. */
typedef enum { F_SILENT, F_CRC, F_FROZEN, F_RANGE, F_DLC, F_CHS_SENSOR, F_ACT_SENSOR, F_KINDS } fault_t;

static void feed_faulty(fault_t f, uint32_t seq)
{
    const uint32_t t = k * 1000U;
    ecu_frame_t c = fw_chassis_x((uint8_t)(seq & 15U), x_push, (f == F_CHS_SENSOR) ? 1U : 0U);
    ecu_frame_t a = fw_actuator_f((uint8_t)(seq & 15U), 0, (f == F_ACT_SENSOR) ? 1U : 0U);
    if (f == F_CRC) {
        c.data[0] ^= 0x5AU;
    } else if (f == F_RANGE) {
        c = fw_chassis((uint8_t)(seq & 15U), 32767, 0, 0, 0U);   /* CHS_BodyAccel beyond 3 g */
    } else if (f == F_DLC) {
        a.dlc = 5U;
    } else {
        /* F_FROZEN repeats the counter (seq held by the caller), sensor faults set the bit */
    }
    if (f != F_SILENT) {
        (void)ecu_receive(&ecu, &c, t);
        (void)ecu_receive(&ecu, &a, t);
    }
}

static void test_every_input_fault_ends_with_strut_passive(void **state)
{
    (void)state;
    for (uint8_t f = 0U; f < (uint8_t)F_KINDS; f++) {
        assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
        k = 0U;
        go_active();
        (void)fw_run(&ecu, &k, 30U, x_push, 0);
        assert_strut(true);
        const uint32_t seq_frozen = k - 1U;
        uint32_t passive_at = 0U;
        for (uint32_t i = 1U; i <= 200U; i++) {
            feed_faulty((fault_t)f, (f == (uint8_t)F_FROZEN) ? seq_frozen : k);
            (void)fw_step_checked(&ecu, k * 1000U + 100U);
            k++;
            if ((passive_at == 0U) && !ecu_strut_active(&ecu)) {
                passive_at = i;
            }
            if (passive_at != 0U) {
                assert_strut(false);                      /* never closes again during the fault */
                assert_int_not_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
            }
        }
        /* sensor bit: at once; the others: the 3.5 ms timeout after the last valid frame */
        const uint32_t bound = ((f == (uint8_t)F_CHS_SENSOR) || (f == (uint8_t)F_ACT_SENSOR)) ? 1U : 4U;
        assert_true((passive_at >= 1U) && (passive_at <= bound));
        assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
        assert_int_equal(ecu_valve_mv(&ecu), 0);
    }
}

/* The ride scheduler's passive-path request, from the real scheduler (fw_sched_cfg): a piston
 * flow demand beyond 1.6x the valve's capacity opens the bypass at once while the supervisor stays
 * ACTIVE and the valve follows the piston's flow; after the dwell on gentle inputs the bypass closes again;
 * a fault during the request leaves it open, and re-entry restarts the scheduler active. */
static void test_ride_request_opens_bypass_in_active(void **state)
{
    (void)state;
    static const int16_t x_rough[4] = { -2000, 0, 0, -5000 };   /* vrel 1.0 m/s, r at +684 N */
    cfg = fw_sched_cfg();
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    go_active();
    assert_strut(true);
    (void)fw_run(&ecu, &k, 1U, x_rough, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_strut(false);
    assert_int_equal(ecu_valve_mv(&ecu), cfg.valve.v_max_mv);  /* following 1.0 m/s: 17 V, clipped */
    (void)fw_run(&ecu, &k, 5U, x_push, 0);                /* within the dwell: still passive */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_strut(false);
    (void)fw_run(&ecu, &k, cfg.sched.sched_dwell, x_push, 0);   /* dwell over, share low: active */
    assert_strut(true);
    (void)fw_run(&ecu, &k, 1U, x_rough, 0);
    assert_strut(false);
    run_silent(100U);                                     /* fault while passive by request */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    assert_strut(false);
    assert_int_equal(ecu_valve_mv(&ecu), 0);              /* the safe state: 0 V, not the follow */
    (void)fw_run(&ecu, &k, 21U, x_push, 0);               /* re-entry restarts the scheduler */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_strut(true);
}

static void test_fault_count_saturates(void **state)
{
    (void)state;
    ecu.fault_count = 254U;
    go_active();
    run_silent(100U);
    assert_int_equal(ecu.fault_count, 255);
}

/* Valid frames and a step per period on a clock that starts at t0_us (step i at t0 + i ms + 100 us,
 * frames at t0 + i ms); sequence numbers continue from k. Returns the steps run until ACTIVE
 * (0 = not within n). */
static uint32_t run_on_clock(uint32_t t0_us, uint32_t n)
{
    for (uint32_t i = 0U; i < n; i++) {
        fw_feed(&ecu, k, t0_us + (i * 1000U), x_push, 0);
        (void)fw_step_checked(&ecu, t0_us + (i * 1000U) + 100U);
        k++;
        if (ecu_state(&ecu) == (uint8_t)ECU_STATE_ACTIVE) {
            return i + 1U;
        }
    }
    return 0U;
}

/* Issue 14: "clock back during the 20 ms qualification: ACTIVE after 2 ms" (now - qual_start
 * wrapped to a huge age). The step back is a clock fault and qualification restarts: ACTIVE
 * only after 20 ms of valid data on the new clock. */
static void test_clock_back_during_qualification_restarts_it(void **state)
{
    (void)state;
    assert_int_equal(run_on_clock(100000U, 11U), 0U);       /* 11 ms into the qualification */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_INIT);
    assert_int_equal(run_on_clock(95000U, 1U), 0U);          /* the clock 5 ms back */
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_CLOCK_BACK) != 0U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_INIT);
    /* the next step starts the qualification, 20 ms later the ECU is ACTIVE */
    assert_int_equal(run_on_clock(96000U, 100U), 21U);
}

/* Issue 14: "core: clock 5 s back: ACTIVE for 5,003 ms without data". The step back forgets
 * every row: DEGRADED on that step, 0 V within the ramp's bound, no data since. */
static void test_clock_back_while_active_goes_safe(void **state)
{
    (void)state;
    go_active();
    (void)fw_run(&ecu, &k, 50U, x_push, 0);
    const uint32_t back = (k * 1000U) - 5000000U;
    (void)fw_step_checked(&ecu, back);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_DEGRADED);
    assert_strut(false);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_CLOCK_BACK) != 0U);
    uint32_t steps = 1U;
    while ((ecu_state(&ecu) != (uint8_t)ECU_STATE_FAILSAFE) && (steps < 5000U)) {
        (void)fw_step_checked(&ecu, back + (steps * 1000U));
        assert_int_not_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
        steps++;
    }
    assert_true(steps <= 51U);                               /* 1 + v_max/ramp steps */
    assert_int_equal(ecu_valve_mv(&ecu), 0);
    /* a step at the same time as the previous one is a clock fault too */
    (void)fw_step_checked(&ecu, back + ((steps - 1U) * 1000U));
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_CLOCK_BACK) != 0U);
    /* data on the new clock: back to ACTIVE after a full qualification only */
    assert_int_equal(run_on_clock(back + (steps * 1000U), 100U), 21U);
}

/* Issue 14: "one frame stamped 600 s in the future: ACTIVE for 600 s without data". */
static void test_future_frame_while_active_goes_safe(void **state)
{
    (void)state;
    go_active();
    ecu_frame_t c = fw_chassis((uint8_t)(k & 15U), 0, 0, 0, 0U);
    ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
    assert_int_equal(ecu_receive(&ecu, &c, (k * 1000U) + 600000000U), ECU_RX_ACCEPTED);
    assert_int_equal(ecu_receive(&ecu, &a, k * 1000U), ECU_RX_ACCEPTED);
    (void)fw_step_checked(&ecu, (k * 1000U) + 100U);
    k++;
    assert_int_equal(ecu_state(&ecu), ECU_STATE_DEGRADED);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_STAMP_AHEAD) != 0U);
    assert_strut(false);
    /* the genuine stream goes on: never ACTIVE before a fresh qualification */
    const uint32_t steps = run_on_clock(k * 1000U, 100U);
    assert_int_equal(steps, 21U);
}

/* Issue 14, table row "a masquerading sender": ACTIVE on the attacker's data commanding -10 V.
 * The conflict trips the chassis row's E2E state: DEGRADED on that step, ST_FltChsE2e. */
static void test_masquerade_leaves_active(void **state)
{
    (void)state;
    go_active();
    static const int16_t x_fake[4] = { 10000, 0, 0, 0 };
    ecu_frame_t fake = fw_chassis_x((uint8_t)(k & 15U), x_fake, 0U);
    ecu_frame_t real = fw_chassis_x((uint8_t)(k & 15U), x_push, 0U);
    ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
    (void)ecu_receive(&ecu, &fake, k * 1000U);
    (void)ecu_receive(&ecu, &real, k * 1000U);
    (void)ecu_receive(&ecu, &a, k * 1000U);
    (void)fw_step_checked(&ecu, (k * 1000U) + 100U);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_DEGRADED);
    assert_int_equal(ecu_fault_flags(&ecu) & (ECU_FAULT_CHS_E2E | ECU_FAULT_ACT_E2E), ECU_FAULT_CHS_E2E);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_SEQ_CONFLICT) != 0U);
}

/* The HIL campaign's frozen counter (scenarios.py: actuator, 50 ms, the values still changing):
 * now a sequence conflict. Its bounds (tests/hil/test_faults.py): flag within 15.5 ms, 0 V within
 * 55.5 ms of the start, ACTIVE again within 32 ms of the end. */
static void test_frozen_counter_within_the_campaign_bounds(void **state)
{
    (void)state;
    go_active();
    (void)fw_run(&ecu, &k, 100U, x_push, 0);              /* u saturated at +10 V */
    const uint32_t k0 = k;
    const uint8_t frozen = (uint8_t)(k0 & 15U);
    uint32_t detect = 0U;
    uint32_t zero = 0U;
    for (; k < k0 + 50U; k++) {
        {
            ecu_frame_t c = fw_chassis_x((uint8_t)(k & 15U), x_push, 0U);
            ecu_frame_t a = fw_actuator(frozen, (uint16_t)(FW_P_MID + k), (uint16_t)(FW_P_MID + (k & 7U)), 0U);
            (void)ecu_receive(&ecu, &c, k * 1000U);
            (void)ecu_receive(&ecu, &a, k * 1000U);
        }
        (void)fw_step_checked(&ecu, (k * 1000U) + 100U);
        if ((detect == 0U) && ((ecu_fault_flags(&ecu) & ECU_FAULT_COUNTER) != 0U)) {
            detect = k - k0 + 1U;
        }
        if ((zero == 0U) && (ecu_valve_mv(&ecu) == 0)) {
            zero = k - k0 + 1U;
        }
    }
    uint32_t steps = 0U;
    while ((ecu_state(&ecu) != (uint8_t)ECU_STATE_ACTIVE) && (steps < 100U)) {
        (void)fw_run(&ecu, &k, 1U, x_push, 0);
        steps++;
        if ((zero == 0U) && (ecu_valve_mv(&ecu) == 0)) {
            zero = k - k0;
        }
    }
    print_message("frozen counter: flag %u ms, 0 V %u ms after the start, ACTIVE %u ms after the end\n",
                  detect, zero, steps);
    assert_true((detect >= 1U) && (detect <= 2U));
    assert_true((zero > 0U) && (zero <= 55U));
    assert_true(steps <= 32U);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_init_passive_until_qualified, setup),
        cmocka_unit_test_setup(test_active_to_degraded_to_failsafe_bounded, setup),
        cmocka_unit_test_setup(test_failsafe_to_active_after_qualification, setup),
        cmocka_unit_test_setup(test_degraded_to_active_bumpless, setup),
        cmocka_unit_test_setup(test_single_bad_frame_tolerated, setup),
        cmocka_unit_test_setup(test_negative_ramp_and_degraded_at_zero, setup),
        cmocka_unit_test_setup(test_active_saturation_flags, setup),
        cmocka_unit_test_setup(test_oscillation_detuned_and_reported, setup),
        cmocka_unit_test_setup(test_oscillation_that_persists_goes_passive_and_latches, setup),
        cmocka_unit_test_setup(test_every_input_fault_ends_with_strut_passive, setup),
        cmocka_unit_test_setup(test_ride_request_opens_bypass_in_active, setup),
        cmocka_unit_test_setup(test_fault_count_saturates, setup),
        cmocka_unit_test_setup(test_clock_back_during_qualification_restarts_it, setup),
        cmocka_unit_test_setup(test_clock_back_while_active_goes_safe, setup),
        cmocka_unit_test_setup(test_future_frame_while_active_goes_safe, setup),
        cmocka_unit_test_setup(test_masquerade_leaves_active, setup),
        cmocka_unit_test_setup(test_frozen_counter_within_the_campaign_bounds, setup),
    };
    return cmocka_run_group_tests_name("sup", tests, NULL, NULL);
}
