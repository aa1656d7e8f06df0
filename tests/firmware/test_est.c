/* test_est.c - the fixed-point state estimator (firmware/core/est.c) with the generated gains of
 * the PARAMS set (firmware/generated/est_config.h, seed by default): constant accelerometer bias
 * at the rated worst value for 60 s without drift of the velocities, the tyre lift-off term,
 * saturation at the Q-format limits, the configuration checks and the NULL guards. */
#include <math.h>
#include <stdlib.h>
#include "fw_test.h"
#include "est.h"
#include "est_config.h"

static const est_config_t base_cfg = EST_CONFIG_INIT;

#define Q16 (65536.0)
#define STEPS_PER_S (1000)

/* Rated worst biases of [strut_sensors] (plant_sim/params/seed.toml) in the parts' counts:
 * body 0.49 m/s^2 / 3.63e-3 = 135, wheel 4.9 m/s^2 / 0.239 = 20.5 -> 21, height 0.5 mm / 0.061 mm
 * = 8, pressures +-0.1 bar / 0.0855 bar = +-1 around pA = pB = Ps/2 = 1229 counts at rest. */
#define BIAS_BODY   (135)
#define BIAS_WHEEL  (21)
#define BIAS_TRAVEL (8)
#define P_REST      (1229U)

typedef struct {
    double mean_x2_first;   /* 10..20 s, counts of 1e-4 m/s */
    double mean_x2_last;    /* 50..60 s */
    double mean_x4_first;   /* counts of 2e-4 m/s */
    double mean_x4_last;
    double b_s;             /* bias estimates at 60 s, accelerometer counts */
    double b_u;
} drift_t;

static drift_t run_at_rest(int sign)
{
    est_state_t s;
    drift_t r = { 0 };
    assert_int_equal(est_init(&base_cfg, &s), EST_OK);
    const est_meas_t y = { (int16_t)(sign * BIAS_BODY), (int16_t)(sign * BIAS_WHEEL), (int16_t)(sign * BIAS_TRAVEL) };
    const q16_16_t f = est_force_n(&base_cfg, (uint16_t)((int)P_REST + sign), (uint16_t)((int)P_REST - sign));
    for (int k = 0; k < 60 * STEPS_PER_S; k++) {
        int16_t x[EST_NX];
        assert_int_equal(est_step(&base_cfg, &s, &y, f, f, x), EST_OK);
        if ((k >= 10 * STEPS_PER_S) && (k < 20 * STEPS_PER_S)) {
            r.mean_x2_first += (double)s.post[1] / Q16 / (10.0 * STEPS_PER_S);
            r.mean_x4_first += (double)s.post[3] / Q16 / (10.0 * STEPS_PER_S);
        }
        if (k >= 50 * STEPS_PER_S) {
            r.mean_x2_last += (double)s.post[1] / Q16 / (10.0 * STEPS_PER_S);
            r.mean_x4_last += (double)s.post[3] / Q16 / (10.0 * STEPS_PER_S);
        }
    }
    r.b_s = (double)s.post[4] / Q16;
    r.b_u = (double)s.post[5] / Q16;
    return r;
}

/* issue 17: estimated velocities do not drift with a constant accelerometer bias at the rated
 * worst value over 60 s. Limits (as tests/python/test_lqg.py for the float filter): the last
 * 10 s mean below 1 mm/s (10 counts of x2, 5 of x4), the slope between 10-20 s and 50-60 s
 * below 0.01 mm/s per s (0.4 mm/s over the 40 s); the bias states take the biases. */
static void test_constant_bias_no_drift(void **state)
{
    (void)state;
    for (int sign = -1; sign <= 1; sign += 2) {
        const drift_t r = run_at_rest(sign);
        print_message("bias %+d: x2 mean %.4f -> %.4f counts, x4 %.4f -> %.4f counts, b_s %.3f, b_u %.3f\n",
                      sign, r.mean_x2_first, r.mean_x2_last, r.mean_x4_first, r.mean_x4_last, r.b_s, r.b_u);
        assert_true(fabs(r.mean_x2_last) < 10.0);
        assert_true(fabs(r.mean_x4_last) < 5.0);
        assert_true(fabs(r.mean_x2_last - r.mean_x2_first) < 4.0);
        assert_true(fabs(r.mean_x4_last - r.mean_x4_first) < 2.0);
        assert_true(fabs(r.b_s - (double)(sign * BIAS_BODY)) < 1.0);
        assert_true(fabs(r.b_u - (double)(sign * BIAS_WHEEL)) < 1.0);
    }
}

/* The prediction alone (M = 0: the update leaves z- as it is) from z- = x3 only. */
static void predict_from_x3(const est_config_t *cfg, int32_t x3_counts, q16_16_t dz[EST_NZ])
{
    est_state_t s;
    assert_int_equal(est_init(cfg, &s), EST_OK);
    s.z[EST_Z_X3] = x3_counts * 65536;
    const est_meas_t y = { 0, 0, 0 };
    int16_t x[EST_NX];
    assert_int_equal(est_step(cfg, &s, &y, 0, 0, x), EST_OK);
    assert_int_equal(x[EST_Z_X3], x3_counts);
    for (uint8_t i = 0U; i < EST_NZ; i++) {
        dz[i] = s.z[i] - s.post[i];
    }
}

/* A lifted tyre pulls nothing: beyond the lift-off deflection F0/kt (2.2 mm) the prediction no
 * longer depends on x3 (the x3 column of Phi - I is -kt times E); on the road (below it) and with
 * lift_off off it does, linearly. */
static void test_lift_off(void **state)
{
    (void)state;
    est_config_t cfg = base_cfg;
    memset(cfg.m_q26, 0, sizeof cfg.m_q26);
    assert_true(cfg.lift_off);
    q16_16_t a[EST_NZ], b[EST_NZ], c[EST_NZ], d[EST_NZ];
    predict_from_x3(&cfg, 10000, a);      /* 10 mm: lifted */
    predict_from_x3(&cfg, 20000, b);      /* 20 mm: lifted */
    for (uint8_t i = 0U; i < EST_NX; i++) {
        assert_true(abs(a[i] - b[i]) <= 4);        /* equal up to the roundings, raw Q16.16 */
    }
    assert_true(a[EST_Z_X4] < -65536);             /* F0 still pulls the wheel down */
    predict_from_x3(&cfg, 1000, c);       /* 1 mm: on the road, linear */
    predict_from_x3(&cfg, 2000, d);
    assert_true(abs(d[EST_Z_X4] - c[EST_Z_X4]) > 100 * 65536);   /* ~ -185 counts of x4 per mm */
    cfg.lift_off = false;                 /* linear tyre throughout */
    predict_from_x3(&cfg, 10000, a);
    predict_from_x3(&cfg, 20000, b);
    assert_true(abs(2 * a[EST_Z_X4] - b[EST_Z_X4]) <= 4);
    assert_true(abs(a[EST_Z_X4] - b[EST_Z_X4]) > 100 * 65536);
}

/* Readings at the int16 rails, a state at the Q16.16 limit: every clip saturates (no wrap, no UB
 * under UBSan), is reported as EST_SATURATED, and x_hat rails at the int16 counts. */
static void test_saturation_at_q_limits(void **state)
{
    (void)state;
    est_state_t s;
    int16_t x[EST_NX];
    assert_int_equal(est_init(&base_cfg, &s), EST_OK);
    const est_meas_t lo = { INT16_MIN, INT16_MIN, INT16_MIN };
    const est_meas_t hi = { INT16_MAX, INT16_MAX, INT16_MAX };
    assert_int_equal(est_step(&base_cfg, &s, &lo, INT32_MIN, INT32_MIN, x), EST_SATURATED);
    for (int k = 0; k < 50; k++) {
        const est_status_t st = est_step(&base_cfg, &s, ((k % 2) == 0) ? &hi : &lo, INT32_MAX, INT32_MAX, x);
        assert_int_equal(st, EST_SATURATED);
        for (uint8_t i = 0U; i < EST_NZ; i++) {
            assert_true((s.post[i] >= INT32_MIN) && (s.post[i] <= INT32_MAX));
        }
    }
    /* a state at the Q16.16 rail (M = 0: the update keeps it there): x_hat at the int16 rail */
    est_config_t cfg = base_cfg;
    memset(cfg.m_q26, 0, sizeof cfg.m_q26);
    assert_int_equal(est_init(&cfg, &s), EST_OK);
    s.z[0] = INT32_MAX;
    s.z[1] = INT32_MIN;
    const est_meas_t zero = { 0, 0, 0 };
    assert_int_equal(est_step(&cfg, &s, &zero, 0, 0, x), EST_SATURATED);
    assert_int_equal(x[0], INT16_MAX);
    assert_int_equal(x[1], INT16_MIN);
    /* the lift-off term at its Q20.12 rail: kt at its bound, x3 at the Q16.16 rail */
    cfg = base_cfg;
    cfg.kt_q24 = (1 << 30) - 1 - (2 * cfg.bt_q24);
    assert_int_equal(est_init(&cfg, &s), EST_OK);
    s.z[EST_Z_X3] = INT32_MAX;
    assert_int_equal(est_step(&cfg, &s, &zero, 0, 0, x), EST_SATURATED);
}

/* At rest, all readings 0, no force: the estimate stays exactly 0, nothing clips. */
static void test_rest_is_zero(void **state)
{
    (void)state;
    est_state_t s;
    int16_t x[EST_NX];
    const est_meas_t zero = { 0, 0, 0 };
    assert_int_equal(est_init(&base_cfg, &s), EST_OK);
    for (int k = 0; k < 100; k++) {
        assert_int_equal(est_step(&base_cfg, &s, &zero, 0, 0, x), EST_OK);
    }
    for (uint8_t i = 0U; i < EST_NZ; i++) {
        assert_int_equal(s.post[i], 0);
    }
    assert_int_equal(x[0] | x[1] | x[2] | x[3], 0);
}

static void test_force_from_pressures(void **state)
{
    (void)state;
    assert_int_equal(est_force_n(&base_cfg, 2000U, 0U), 2000 * base_cfg.ap_lsb_q16);
    assert_int_equal(est_force_n(&base_cfg, 100U, 100U), 0);
    assert_int_equal(est_force_n(&base_cfg, 0U, 2000U), -2000 * base_cfg.ap_lsb_q16);
    /* the transducers' full scale difference (350 bar x Ap, 47 kN for seed) is beyond Q16.16's
     * 32768 N (the 210 bar supply limits the real force to 28 kN): saturated, not wrapped */
    assert_int_equal(est_force_n(&base_cfg, 4095U, 0U), INT32_MAX);
    assert_int_equal(est_force_n(NULL, 4095U, 0U), 0);
    est_config_t cfg = base_cfg;
    cfg.ap_lsb_q16 = INT32_MAX;
    assert_int_equal(est_force_n(&cfg, 65535U, 0U), INT32_MAX);
    assert_int_equal(est_force_n(&cfg, 0U, 65535U), INT32_MIN);
}

/* Every row bound est_init checks refuses a coefficient set that could overflow. */
static void test_config_checks(void **state)
{
    (void)state;
    est_state_t s;
    assert_int_equal(est_init(&base_cfg, &s), EST_OK);
    est_config_t c = base_cfg;
    c.c_q28[0][0] = INT32_MAX;
    c.c_q28[0][1] = INT32_MAX;
    assert_int_equal(est_init(&c, &s), EST_ERR_CONFIG);
    c = base_cfg;
    c.d_q28[2] = INT32_MAX;
    c.c_q28[2][0] = 1 << 28;
    assert_int_equal(est_init(&c, &s), EST_ERR_CONFIG);
    c = base_cfg;
    c.delag_q28[1] = -1;
    assert_int_equal(est_init(&c, &s), EST_ERR_CONFIG);
    c = base_cfg;
    c.m_q26[7][0] = INT32_MAX;
    assert_int_equal(est_init(&c, &s), EST_ERR_CONFIG);
    c = base_cfg;
    c.phi_q30[3][3] = INT32_MIN;
    assert_int_equal(est_init(&c, &s), EST_ERR_CONFIG);
    c = base_cfg;
    c.gam_q30[0] = INT32_MAX;
    c.phi_q30[0][1] = 2;
    assert_int_equal(est_init(&c, &s), EST_ERR_CONFIG);
    c = base_cfg;
    c.bt_q24 = 1 << 29;
    assert_int_equal(est_init(&c, &s), EST_ERR_CONFIG);
    c = base_cfg;
    c.f0_static_n = -1;
    assert_int_equal(est_init(&c, &s), EST_ERR_CONFIG);
}

static void test_null_guards(void **state)
{
    (void)state;
    est_state_t s;
    int16_t x[EST_NX] = { 7, 7, 7, 7 };
    const est_meas_t y = { 1, 2, 3 };
    assert_int_equal(est_init(NULL, &s), EST_ERR_NULL);
    assert_int_equal(est_init(&base_cfg, NULL), EST_ERR_NULL);
    assert_int_equal(est_init(&base_cfg, &s), EST_OK);
    assert_int_equal(est_step(NULL, &s, &y, 0, 0, x), EST_ERR_NULL);
    assert_int_equal(est_step(&base_cfg, NULL, &y, 0, 0, x), EST_ERR_NULL);
    assert_int_equal(est_step(&base_cfg, &s, NULL, 0, 0, x), EST_ERR_NULL);
    assert_int_equal(est_step(&base_cfg, &s, &y, 0, 0, NULL), EST_ERR_NULL);
    assert_false(s.started);
    assert_int_equal(x[0], 7);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_constant_bias_no_drift), cmocka_unit_test(test_lift_off),
        cmocka_unit_test(test_saturation_at_q_limits), cmocka_unit_test(test_rest_is_zero),
        cmocka_unit_test(test_force_from_pressures), cmocka_unit_test(test_config_checks),
        cmocka_unit_test(test_null_guards),
    };
    return cmocka_run_group_tests_name("est", tests, NULL, NULL);
}
