/* test_sens.c - the sensor-health monitor (firmware/core/sens.c) with the generated thresholds of
 * the PARAMS set (firmware/generated/sens_config.h, seed by default): no verdict on noisy readings
 * or on a bias at its limit, stuck / saturated / drift exactly at their thresholds, latched, a
 * dropout to 0 caught as stuck, the counters' saturation, the configuration checks and the NULL
 * guards. The thresholds' derivation is tested in tests/python/test_sens_monitor.py. */
#include "fw_test.h"
#include "sens.h"
#include "sens_config.h"

static const sens_config_t base_cfg = SENS_CONFIG_INIT;

/* A reading that never repeats: healthy noise at its most lively (+-1 count around v). */
static int16_t wiggle(int16_t v, int k)
{
    return (int16_t)(v + (((k % 2) == 0) ? 1 : -1));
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
        if (sens_step(&base_cfg, s, y, est, mask) == SENS_FAULT) {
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
        st = sens_step(&base_cfg, s, y, est, mask);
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
        assert_int_equal(sens_step(&base_cfg, &s, &y, &est, &mask), SENS_OK);
        assert_int_equal(mask, 0U);
    }
}

/* stuck after exactly stuck_repeats repeats: stuck_repeats + 1 identical readings */
static void test_stuck_each_channel(void **state)
{
    (void)state;
    for (unsigned ch = 0U; ch < SENS_NCH; ch++) {
        sens_state_t s;
        est_state_t est;
        start(&s, &est);
        uint8_t mask = 0U;
        for (int k = 0; k < 100; k++) {
            const est_meas_t y = { wiggle(5, k), wiggle(-7, k), wiggle(3, k) };
            assert_int_equal(sens_step(&base_cfg, &s, &y, &est, &mask), SENS_OK);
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
            found = (sens_step(&base_cfg, &s, &y, &est, &mask) == SENS_FAULT) ? k : 0;
        }
        assert_int_equal(found, (int)base_cfg.stuck_repeats[ch] + 1);
        assert_int_equal(mask, 1U << ch);
        assert_int_equal(s.why[ch], SENS_WHY_STUCK);
        /* latched: the reading moving again does not clear it */
        y.body_accel = 1;
        y.wheel_accel = 2;
        y.travel = 3;
        assert_int_equal(sens_step(&base_cfg, &s, &y, &est, &mask), SENS_FAULT);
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
    for (unsigned ch = 0U; ch < SENS_NCH; ch++) {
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
        for (unsigned ch = 0U; ch < SENS_NCH; ch++) {
            assert_int_equal(s.why[ch], (base_cfg.sat_repeats[ch] <= base_cfg.sat_repeats[0]) ? SENS_WHY_SATURATED : 0U);
        }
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
        assert_int_equal(sens_step(&base_cfg, &s, &y, &est, &mask), SENS_OK);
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
                assert_int_equal(sens_step(&base_cfg, &s, &y, &est, &mask), SENS_OK);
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
                n = (sens_step(&base_cfg, &s, &y, &est, &mask) == SENS_FAULT) ? k : 0;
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
        (void)sens_step(&base_cfg, &s, &y, &est, &mask);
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
        (void)sens_step(&base_cfg, &s, &y, &est, &mask);
    }
    assert_int_equal(s.repeats[SENS_CH_BODY], UINT16_MAX);
    assert_int_equal(s.repeats[SENS_CH_WHEEL], UINT16_MAX);
    assert_int_equal(s.beyond[0], UINT16_MAX);
    assert_int_equal(s.why[SENS_CH_BODY], SENS_WHY_STUCK | SENS_WHY_DRIFT);
    assert_int_equal(s.why[SENS_CH_WHEEL], SENS_WHY_SATURATED);
    assert_int_equal(mask, 7U);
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
    assert_int_equal(sens_step(NULL, &s, &y, &est, &mask), SENS_ERR_NULL);
    assert_int_equal(sens_step(&base_cfg, NULL, &y, &est, &mask), SENS_ERR_NULL);
    assert_int_equal(sens_step(&base_cfg, &s, NULL, &est, &mask), SENS_ERR_NULL);
    assert_int_equal(sens_step(&base_cfg, &s, &y, NULL, &mask), SENS_ERR_NULL);
    assert_int_equal(sens_step(&base_cfg, &s, &y, &est, NULL), SENS_ERR_NULL);
    assert_int_equal(mask, 0xAAU);
    assert_false(s.started);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_noisy_readings_pass), cmocka_unit_test(test_stuck_each_channel),
        cmocka_unit_test(test_dropout_zero_is_stuck), cmocka_unit_test(test_saturated_not_stuck),
        cmocka_unit_test(test_short_rail_contact_passes), cmocka_unit_test(test_drift_at_limit),
        cmocka_unit_test(test_counters_saturate), cmocka_unit_test(test_config_checks),
        cmocka_unit_test(test_null_guards),
    };
    return cmocka_run_group_tests_name("sens", tests, NULL, NULL);
}
