/* test_sens.c - the sensor-health monitor (firmware/core/sens.c) with the generated thresholds of
 * the PARAMS set (firmware/generated/sens_config.h, seed by default): no verdict on noisy readings
 * or on a bias at its limit, stuck / saturated / drift exactly at their thresholds, latched, a
 * dropout to 0 caught as stuck, the counters' saturation, the chamber pressures (stuck, both
 * rails, the pressure sum's drift at its limit), the configuration checks and the NULL guards.
 * The thresholds' derivation is tested in tests/python/test_sens_monitor.py. */
#include "fw_test.h"
#include "sens.h"
#include "sens_config.h"

static const sens_config_t base_cfg = SENS_CONFIG_INIT;

/* A reading that never repeats: healthy noise at its most lively (+-1 count around v). */
static int16_t wiggle(int16_t v, int k)
{
    return (int16_t)(v + (((k % 2) == 0) ? 1 : -1));
}

/* Healthy chamber pressures of a symmetric valve: about half the supply each, moving every period
 * (noise), their sum in the middle of psum_lo..psum_hi (the supply's). */
static int s_pk;
static uint16_t psum_counts(void)
{
    return (uint16_t)((base_cfg.psum_lo + base_cfg.psum_hi) / 2);
}

static void healthy_press(uint16_t *p_a, uint16_t *p_b)
{
    const uint16_t sum = psum_counts();
    *p_a = (uint16_t)((sum / 2U) + (((s_pk % 2) == 0) ? 1U : 0U));
    *p_b = (uint16_t)(sum - *p_a);
    s_pk++;
}

/* One period with healthy pressures. */
static sens_status_t mon(sens_state_t *s, const est_meas_t *y, const est_state_t *est, uint8_t *mask)
{
    uint16_t p_a = 0U;
    uint16_t p_b = 0U;
    healthy_press(&p_a, &p_b);
    const sens_press_t p = { p_a, p_b, true };
    return sens_step(&base_cfg, s, y, &p, est, mask);
}

static void start(sens_state_t *s, est_state_t *est)
{
    assert_int_equal(sens_init(&base_cfg, s), SENS_OK);
    for (unsigned i = 0U; i < EST_NZ; i++) {
        est->post[i] = 0;
    }
}

/* Periods of y until the first SENS_FAULT (0 when none within n). */
static int steps_to_fault(sens_state_t *s, const est_state_t *est, const est_meas_t *y, int n, uint8_t *mask)
{
    for (int k = 1; k <= n; k++) {
        if (mon(s, y, est, mask) == SENS_FAULT) {
            return k;
        }
    }
    return 0;
}

/* n periods of y; the last status */
static sens_status_t run_n(sens_state_t *s, const est_state_t *est, const est_meas_t *y, int n, uint8_t *mask)
{
    sens_status_t st = SENS_OK;
    for (int k = 0; k < n; k++) {
        st = mon(s, y, est, mask);
    }
    return st;
}

static void test_noisy_readings_pass(void **state)
{
    (void)state;
    sens_state_t s;
    est_state_t est;
    start(&s, &est);
    uint8_t mask = 0xFFU;
    for (int k = 0; k < 100000; k++) {
        const est_meas_t y = { wiggle(135, k), wiggle(21, k), wiggle(8, k) };
        assert_int_equal(mon(&s, &y, &est, &mask), SENS_OK);
        assert_int_equal(mask, 0U);
    }
}

/* stuck after exactly stuck_repeats repeats: stuck_repeats + 1 identical readings */
static void test_stuck_each_channel(void **state)
{
    (void)state;
    for (unsigned ch = 0U; ch < EST_NY; ch++) {
        sens_state_t s;
        est_state_t est;
        start(&s, &est);
        uint8_t mask = 0U;
        for (int k = 0; k < 100; k++) {
            const est_meas_t y = { wiggle(5, k), wiggle(-7, k), wiggle(3, k) };
            assert_int_equal(mon(&s, &y, &est, &mask), SENS_OK);
        }
        est_meas_t y = { wiggle(5, 100), wiggle(-7, 100), wiggle(3, 100) };
        int16_t *v = (ch == SENS_CH_BODY) ? &y.body_accel : ((ch == SENS_CH_WHEEL) ? &y.wheel_accel : &y.travel);
        *v = 1234;
        int k = 0;
        int found = 0;
        while ((found == 0) && (k < 1000)) {
            if (ch != SENS_CH_BODY) {
                y.body_accel = wiggle(5, k);
            }
            if (ch != SENS_CH_WHEEL) {
                y.wheel_accel = wiggle(-7, k);
            }
            if (ch != SENS_CH_TRAVEL) {
                y.travel = wiggle(3, k);
            }
            k++;
            found = (mon(&s, &y, &est, &mask) == SENS_FAULT) ? k : 0;
        }
        assert_int_equal(found, (int)base_cfg.stuck_repeats[ch] + 1);
        assert_int_equal(mask, 1U << ch);
        assert_int_equal(s.why[ch], SENS_WHY_STUCK);
        /* latched: the reading moving again does not clear it */
        y.body_accel = 1;
        y.wheel_accel = 2;
        y.travel = 3;
        assert_int_equal(mon(&s, &y, &est, &mask), SENS_FAULT);
        assert_int_equal(mask, 1U << ch);
    }
}

/* a digital part's dropout reads 0: caught as stuck */
static void test_dropout_zero_is_stuck(void **state)
{
    (void)state;
    sens_state_t s;
    est_state_t est;
    start(&s, &est);
    uint8_t mask = 0U;
    const est_meas_t y = { 0, 0, 0 };
    const int n = steps_to_fault(&s, &est, &y, 1000, &mask);
    assert_int_equal(n, (int)base_cfg.stuck_repeats[SENS_CH_WHEEL] + 1);   /* the smallest of the three */
    assert_true((mask & (1U << SENS_CH_WHEEL)) != 0U);
    assert_int_equal(run_n(&s, &est, &y, (int)base_cfg.stuck_repeats[SENS_CH_BODY], &mask), SENS_FAULT);
    assert_int_equal(mask, 7U);
    for (unsigned ch = 0U; ch < EST_NY; ch++) {
        assert_int_equal(s.why[ch], SENS_WHY_STUCK);
    }
}

/* at the rail: saturated after sat_repeats repeats (sat_repeats + 1 readings), never stuck; both
 * rails, and beyond them */
static void test_saturated_not_stuck(void **state)
{
    (void)state;
    const int16_t sign[3] = { 1, -1, -1 };
    for (unsigned r = 0U; r < 3U; r++) {
        sens_state_t s;
        est_state_t est;
        start(&s, &est);
        uint8_t mask = 0U;
        est_meas_t y = { (int16_t)(sign[r] * base_cfg.rail[0]), (int16_t)(sign[r] * base_cfg.rail[1]),
                         (int16_t)(sign[r] * base_cfg.rail[2]) };
        if (r == 2U) {
            y.body_accel = INT16_MIN;   /* beyond the rail: |INT16_MIN| computed wide */
        }
        const int n = steps_to_fault(&s, &est, &y, 1000, &mask);
        assert_int_equal(n, (int)base_cfg.sat_repeats[0] + 1);
        for (unsigned ch = 0U; ch < EST_NY; ch++) {
            assert_int_equal(s.why[ch], (base_cfg.sat_repeats[ch] <= base_cfg.sat_repeats[0]) ? SENS_WHY_SATURATED : 0U);
        }
        assert_int_equal(s.why[SENS_CH_PRESS_A] | s.why[SENS_CH_PRESS_B], 0U);   /* healthy */
    }
    /* one LSB inside the rail is not at the rail: a constant there is stuck instead */
    sens_state_t s;
    est_state_t est;
    start(&s, &est);
    uint8_t mask = 0U;
    const est_meas_t y = { (int16_t)(base_cfg.rail[0] - 1), 0, 0 };
    assert_int_equal(run_n(&s, &est, &y, (int)base_cfg.stuck_repeats[SENS_CH_BODY] + 1, &mask), SENS_FAULT);
    assert_int_equal(s.why[SENS_CH_BODY], SENS_WHY_STUCK);
}

/* a rail contact shorter than the saturation hold (a pothole's wheel hop) leaves no verdict */
static void test_short_rail_contact_passes(void **state)
{
    (void)state;
    sens_state_t s;
    est_state_t est;
    start(&s, &est);
    uint8_t mask = 0U;
    for (int k = 0; k < 1000; k++) {
        const bool hit = ((k % 100) < (int)base_cfg.sat_repeats[SENS_CH_WHEEL]);
        const est_meas_t y = { wiggle(0, k), hit ? base_cfg.rail[SENS_CH_WHEEL] : wiggle(0, k), wiggle(0, k) };
        assert_int_equal(mon(&s, &y, &est, &mask), SENS_OK);
    }
}

/* a bias estimate at its limit never trips; one raw LSB beyond it for drift_periods does */
static void test_drift_at_limit(void **state)
{
    (void)state;
    for (unsigned b = 0U; b < SENS_NBIAS; b++) {
        for (int sg = -1; sg <= 1; sg += 2) {
            sens_state_t s;
            est_state_t est;
            start(&s, &est);
            uint8_t mask = 0U;
            est.post[EST_Z_BS + b] = sg * base_cfg.bias_limit_q16[b];
            for (int k = 0; k < 10000; k++) {
                const est_meas_t y = { wiggle(0, k), wiggle(0, k), wiggle(0, k) };
                assert_int_equal(mon(&s, &y, &est, &mask), SENS_OK);
            }
            est.post[EST_Z_BS + b] = sg * (base_cfg.bias_limit_q16[b] + 1);
            int n = 0;
            for (int k = 1; (k <= 4 * (int)base_cfg.drift_periods) && (n == 0); k++) {
                /* an interruption one period before the verdict restarts the count */
                if (k == (int)base_cfg.drift_periods) {
                    est.post[EST_Z_BS + b] = 0;
                } else if (k == (int)base_cfg.drift_periods + 1) {
                    est.post[EST_Z_BS + b] = sg * (base_cfg.bias_limit_q16[b] + 1);
                } else {
                    /* beyond */
                }
                const est_meas_t y = { wiggle(0, k), wiggle(0, k), wiggle(0, k) };
                n = (mon(&s, &y, &est, &mask) == SENS_FAULT) ? k : 0;
            }
            assert_int_equal(n, 2 * (int)base_cfg.drift_periods);
            assert_int_equal(mask, 1U << b);
            assert_int_equal(s.why[b], SENS_WHY_DRIFT);
        }
    }
    /* INT32_MIN is beyond -limit */
    sens_state_t s;
    est_state_t est;
    start(&s, &est);
    uint8_t mask = 0U;
    est.post[EST_Z_BS] = INT32_MIN;
    est_meas_t y = { 1, 2, 3 };
    for (unsigned k = 0U; k < base_cfg.drift_periods; k++) {
        y.body_accel = wiggle(0, (int)k);
        y.wheel_accel = wiggle(0, (int)k);
        y.travel = wiggle(0, (int)k);
        (void)mon(&s, &y, &est, &mask);
    }
    assert_int_equal(s.why[SENS_CH_BODY], SENS_WHY_DRIFT);
    /* the travel channel has no bias state: the estimator's other states are not read */
    assert_int_equal(s.why[SENS_CH_TRAVEL], 0U);
}

/* the counters stop at UINT16_MAX (no wrap back below a threshold) */
static void test_counters_saturate(void **state)
{
    (void)state;
    sens_state_t s;
    est_state_t est;
    start(&s, &est);
    uint8_t mask = 0U;
    est.post[EST_Z_BS] = INT32_MAX;
    const est_meas_t y = { 77, base_cfg.rail[SENS_CH_WHEEL], 77 };
    for (long k = 0; k < 70000L; k++) {
        (void)mon(&s, &y, &est, &mask);
    }
    assert_int_equal(s.repeats[SENS_CH_BODY], UINT16_MAX);
    assert_int_equal(s.repeats[SENS_CH_WHEEL], UINT16_MAX);
    assert_int_equal(s.beyond[0], UINT16_MAX);
    assert_int_equal(s.why[SENS_CH_BODY], SENS_WHY_STUCK | SENS_WHY_DRIFT);
    assert_int_equal(s.why[SENS_CH_WHEEL], SENS_WHY_SATURATED);
    assert_int_equal(mask, 7U);
}

/* Readings of the three est_meas_t channels that never repeat. */
static est_meas_t lively(int k)
{
    const est_meas_t y = { wiggle(5, k), wiggle(-7, k), wiggle(3, k) };
    return y;
}

/* Periods until the first verdict with pressure channel ch held at `held` from a fresh start; the
 * other transducer moves, completing the supply's sum where it can (its noise keeps the sum
 * within its limit). */
static int held_to_fault(unsigned ch, uint16_t held, sens_state_t *s, est_state_t *est, uint8_t *mask)
{
    start(s, est);
    const int32_t rest = (int32_t)psum_counts() - (int32_t)held;
    const int32_t other0 = ((rest > 1) && (rest < 4000)) ? rest : 1000;
    int found = 0;
    for (int k = 0; (k < 1000) && (found == 0); k++) {
        const est_meas_t y = lively(k);
        const uint16_t other = (uint16_t)(other0 - (k % 2));
        const uint16_t p_a = (ch == SENS_CH_PRESS_A) ? held : other;
        const uint16_t p_b = (ch == SENS_CH_PRESS_A) ? other : held;
        const sens_press_t p = { p_a, p_b, true };
        found = (sens_step(&base_cfg, s, &y, &p, est, mask) == SENS_FAULT) ? (k + 1) : 0;
    }
    return found;
}

/* a pressure transducer frozen off its rails: stuck after exactly stuck_repeats repeats, on its own
 * channel (ACT side), latched */
static void test_pressure_stuck(void **state)
{
    (void)state;
    for (unsigned ch = SENS_CH_PRESS_A; ch <= SENS_CH_PRESS_B; ch++) {
        sens_state_t s;
        est_state_t est;
        uint8_t mask = 0U;
        const uint16_t sum = psum_counts();
        assert_int_equal(held_to_fault(ch, (uint16_t)(sum - (sum / 2U)), &s, &est, &mask),
                         (int)base_cfg.stuck_repeats[ch] + 1);
        assert_int_equal(mask, 1U << ch);
        assert_int_equal(s.why[ch], SENS_WHY_STUCK);
        const est_meas_t y = lively(1001);
        assert_int_equal(mon(&s, &y, &est, &mask), SENS_FAULT);
        assert_int_equal(mask, 1U << ch);
    }
}

/* a dropped-out transducer reads 0, its low rail: saturated after sat_repeats repeats (not
 * stuck); the high rail and beyond it too; one count above 0 is off the rail: stuck instead */
static void test_pressure_rails(void **state)
{
    (void)state;
    const uint16_t rail_reading[3] = { 0U, (uint16_t)base_cfg.rail[SENS_CH_PRESS_A], UINT16_MAX };
    for (unsigned r = 0U; r < 3U; r++) {
        for (unsigned ch = SENS_CH_PRESS_A; ch <= SENS_CH_PRESS_B; ch++) {
            sens_state_t s;
            est_state_t est;
            uint8_t mask = 0U;
            assert_int_equal(held_to_fault(ch, rail_reading[r], &s, &est, &mask), (int)base_cfg.sat_repeats[ch] + 1);
            assert_int_equal(mask, 1U << ch);
            assert_int_equal(s.why[ch], SENS_WHY_SATURATED);
        }
    }
    assert_int_equal(base_cfg.rail_lo[SENS_CH_PRESS_A], 0);
    sens_state_t s;
    est_state_t est;
    uint8_t mask = 0U;
    assert_int_equal(held_to_fault(SENS_CH_PRESS_A, 1U, &s, &est, &mask), (int)base_cfg.stuck_repeats[SENS_CH_PRESS_A] + 1);
    assert_int_equal(s.why[SENS_CH_PRESS_A], SENS_WHY_STUCK);
}

/* n periods of the pair p_a + w, p_b - w + d (w alternating: the pair moves, its sum is
 * p_a + p_b + d); the last status. */
static sens_status_t press_run(const sens_config_t *c, sens_state_t *s, const est_state_t *est, uint16_t p_a,
                               uint16_t p_b, int32_t d, int n, uint8_t *mask)
{
    sens_status_t st = SENS_OK;
    for (int k = 0; k < n; k++) {
        const est_meas_t y = lively(k);
        const uint16_t w = (uint16_t)(k % 2);
        const sens_press_t p = { (uint16_t)(p_a + w), (uint16_t)((int32_t)p_b - (int32_t)w + d), true };
        st = sens_step(c, s, &y, &p, est, mask);
    }
    return st;
}

/* the sum's reference is learned over its first 2^psum_learn_log2 fresh sums (nothing judged
 * then); a sum at psum_dev_q from it never trips, one count beyond for drift_periods does, on both
 * pressure channels; a period back inside restarts the count */
static void test_pressure_sum_drift_at_limit(void **state)
{
    (void)state;
    const uint16_t p_a = 1200U;
    const uint16_t p_b = 1250U;
    const int32_t window = (int32_t)(1U << base_cfg.psum_learn_log2);
    for (int sg = -1; sg <= 1; sg += 2) {
        sens_state_t s;
        est_state_t est;
        sens_config_t c = base_cfg;
        c.psum_lo = 0;
        c.psum_hi = INT32_MAX;
        c.psum_dev_q = 3 * window;            /* exactly 3 counts */
        assert_int_equal(sens_init(&c, &s), SENS_OK);
        for (unsigned i = 0U; i < EST_NZ; i++) {
            est.post[i] = 0;
        }
        uint8_t mask = 0U;
        /* learning: a sum far off is no verdict, it is the reference */
        assert_int_equal(press_run(&c, &s, &est, p_a, p_b, 0, (int)window, &mask), SENS_OK);
        assert_int_equal(s.psum_acc, window * (int32_t)(p_a + p_b));
        assert_int_equal(press_run(&c, &s, &est, p_a, p_b, 3 * sg, 5000, &mask), SENS_OK);   /* at the limit */
        assert_int_equal(press_run(&c, &s, &est, p_a, p_b, 4 * sg, (int)c.drift_periods - 1, &mask), SENS_OK);
        assert_int_equal(press_run(&c, &s, &est, p_a, p_b, 0, 1, &mask), SENS_OK);     /* back inside: restart */
        assert_int_equal(press_run(&c, &s, &est, p_a, p_b, 4 * sg, (int)c.drift_periods - 1, &mask), SENS_OK);
        assert_int_equal(press_run(&c, &s, &est, p_a, p_b, 4 * sg, 1, &mask), SENS_FAULT);
        assert_int_equal(mask, (1U << SENS_CH_PRESS_A) | (1U << SENS_CH_PRESS_B));
        assert_int_equal(s.why[SENS_CH_PRESS_A], SENS_WHY_DRIFT);
        assert_int_equal(s.why[SENS_CH_PRESS_B], SENS_WHY_DRIFT);
        assert_int_equal(s.why[SENS_CH_BODY] | s.why[SENS_CH_WHEEL] | s.why[SENS_CH_TRAVEL], 0U);
    }
}

/* a reference outside psum_lo..psum_hi (an offset beyond the supply's band from the start) is
 * drift after the learning window and drift_periods, with the sum itself steady on it; the
 * generated band holds the nominal supply's sum and any supply of the band */
static void test_pressure_reference_outside_the_band(void **state)
{
    (void)state;
    const int32_t window = (int32_t)(1U << base_cfg.psum_learn_log2);
    for (int side = 0; side < 2; side++) {
        sens_state_t s;
        est_state_t est;
        sens_config_t c = base_cfg;
        const uint16_t p_a = 1200U;
        const uint16_t p_b = 1250U;
        c.psum_lo = (side == 0) ? (int32_t)(p_a + p_b) + 1 : 0;
        c.psum_hi = (side == 0) ? INT32_MAX : (int32_t)(p_a + p_b) - 1;
        assert_int_equal(sens_init(&c, &s), SENS_OK);
        for (unsigned i = 0U; i < EST_NZ; i++) {
            est.post[i] = 0;
        }
        uint8_t mask = 0U;
        assert_int_equal(press_run(&c, &s, &est, p_a, p_b, 0, (int)window + (int)c.drift_periods - 1, &mask), SENS_OK);
        assert_int_equal(press_run(&c, &s, &est, p_a, p_b, 0, 1, &mask), SENS_FAULT);
        assert_int_equal(mask, (1U << SENS_CH_PRESS_A) | (1U << SENS_CH_PRESS_B));
    }
    assert_true(base_cfg.psum_lo < (int32_t)psum_counts());
    assert_true((int32_t)psum_counts() < base_cfg.psum_hi);
}

/* pressures not from a fresh frame are not read: no repeats counted, no sum checked; a latched
 * verdict stays in the mask */
static void test_pressure_stale_not_read(void **state)
{
    (void)state;
    sens_state_t s;
    est_state_t est;
    start(&s, &est);
    uint8_t mask = 0U;
    const sens_press_t stale = { 0U, 0U, false };     /* at the rail and far off the sum */
    for (int k = 0; k < 5000; k++) {
        const est_meas_t y = lively(k);
        assert_int_equal(sens_step(&base_cfg, &s, &y, &stale, &est, &mask), SENS_OK);
    }
    assert_int_equal(s.repeats[SENS_CH_PRESS_A] | s.beyond[SENS_DRIFT_PSUM] | s.psum_n, 0U);   /* nor learned */
    uint8_t m2 = 0U;
    sens_state_t s2;
    est_state_t est2;
    assert_int_equal(held_to_fault(SENS_CH_PRESS_B, 0U, &s2, &est2, &m2), (int)base_cfg.sat_repeats[SENS_CH_PRESS_B] + 1);
    const est_meas_t y = lively(7);
    assert_int_equal(sens_step(&base_cfg, &s2, &y, &stale, &est2, &m2), SENS_FAULT);
    assert_int_equal(m2, 1U << SENS_CH_PRESS_B);
}

static void test_config_checks(void **state)
{
    (void)state;
    sens_state_t s;
    for (unsigned f = 0U; f < 5U; f++) {
        for (unsigned ch = 0U; ch < SENS_NCH; ch++) {
            sens_config_t c = base_cfg;
            switch (f) {
            case 0U: c.rail[ch] = 0; break;
            case 1U: c.stuck_repeats[ch] = 0U; break;
            case 2U: c.sat_repeats[ch] = 0U; break;
            case 3U: c.bias_limit_q16[ch % SENS_NBIAS] = 0; break;
            default: c.drift_periods = 0U; break;
            }
            assert_int_equal(sens_init(&c, &s), SENS_ERR_CONFIG);
        }
    }
    sens_config_t c = base_cfg;
    c.rail[0] = -1;
    assert_int_equal(sens_init(&c, &s), SENS_ERR_CONFIG);
    for (unsigned ch = 0U; ch < SENS_NCH; ch++) {
        c = base_cfg;
        c.rail_lo[ch] = c.rail[ch];          /* the low rail must be below the high one */
        assert_int_equal(sens_init(&c, &s), SENS_ERR_CONFIG);
        c.rail_lo[ch] = (int16_t)(c.rail[ch] - 1);
        assert_int_equal(sens_init(&c, &s), SENS_OK);
    }
    c = base_cfg;
    c.psum_lo = -1;
    assert_int_equal(sens_init(&c, &s), SENS_ERR_CONFIG);
    c.psum_lo = 0;
    assert_int_equal(sens_init(&c, &s), SENS_OK);
    c.psum_lo = c.psum_hi;
    assert_int_equal(sens_init(&c, &s), SENS_OK);
    c.psum_lo = c.psum_hi + 1;
    assert_int_equal(sens_init(&c, &s), SENS_ERR_CONFIG);
    c = base_cfg;
    c.psum_dev_q = -1;
    assert_int_equal(sens_init(&c, &s), SENS_ERR_CONFIG);
    c.psum_dev_q = 0;
    assert_int_equal(sens_init(&c, &s), SENS_OK);
    c.psum_learn_log2 = (uint8_t)(SENS_PSUM_LEARN_LOG2_MAX + 1U);
    assert_int_equal(sens_init(&c, &s), SENS_ERR_CONFIG);
    c.psum_learn_log2 = (uint8_t)SENS_PSUM_LEARN_LOG2_MAX;
    assert_int_equal(sens_init(&c, &s), SENS_OK);
    assert_int_equal(sens_init(&base_cfg, &s), SENS_OK);
}

static void test_null_guards(void **state)
{
    (void)state;
    sens_state_t s;
    est_state_t est;
    start(&s, &est);
    uint8_t mask = 0xAAU;
    const est_meas_t y = { 0, 0, 0 };
    assert_int_equal(sens_init(NULL, &s), SENS_ERR_NULL);
    assert_int_equal(sens_init(&base_cfg, NULL), SENS_ERR_NULL);
    const sens_press_t p = { 1U, 2U, true };
    assert_int_equal(sens_step(NULL, &s, &y, &p, &est, &mask), SENS_ERR_NULL);
    assert_int_equal(sens_step(&base_cfg, NULL, &y, &p, &est, &mask), SENS_ERR_NULL);
    assert_int_equal(sens_step(&base_cfg, &s, NULL, &p, &est, &mask), SENS_ERR_NULL);
    assert_int_equal(sens_step(&base_cfg, &s, &y, NULL, &est, &mask), SENS_ERR_NULL);
    assert_int_equal(sens_step(&base_cfg, &s, &y, &p, NULL, &mask), SENS_ERR_NULL);
    assert_int_equal(sens_step(&base_cfg, &s, &y, &p, &est, NULL), SENS_ERR_NULL);
    assert_int_equal(mask, 0xAAU);
    assert_false(s.started);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_noisy_readings_pass), cmocka_unit_test(test_stuck_each_channel),
        cmocka_unit_test(test_dropout_zero_is_stuck), cmocka_unit_test(test_saturated_not_stuck),
        cmocka_unit_test(test_short_rail_contact_passes), cmocka_unit_test(test_drift_at_limit),
        cmocka_unit_test(test_counters_saturate), cmocka_unit_test(test_pressure_stuck),
        cmocka_unit_test(test_pressure_rails), cmocka_unit_test(test_pressure_sum_drift_at_limit),
        cmocka_unit_test(test_pressure_reference_outside_the_band),
        cmocka_unit_test(test_pressure_stale_not_read),
        cmocka_unit_test(test_config_checks),
        cmocka_unit_test(test_null_guards),
    };
    return cmocka_run_group_tests_name("sens", tests, NULL, NULL);
}
