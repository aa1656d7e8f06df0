/* test_ctl.c - LQR, reference model, TDC force loop, open loop, anti-windup, stability. */
#include <math.h>
#include "fw_test.h"
#include "ctl.h"

#define Q16F(x) ((double)(x) / 65536.0)

static void test_vrel(void **state)
{
    (void)state;
    assert_int_equal(ctl_vrel(100, 10), 80);          /* 0.01 m/s - 0.002 m/s = 0.008 m/s */
    assert_int_equal(ctl_vrel(INT16_MAX, INT16_MIN), 32767 + 65536);
    assert_int_equal(ctl_vrel(INT16_MIN, INT16_MAX), -32768 - 65534);
}

static void test_lqr_value_and_sign(void **state)
{
    (void)state;
    const ecu_config_t c = fw_cfg();
    bool sat = true;
    const int16_t zero[4] = { 0, 0, 0, 0 };
    assert_int_equal(ctl_lqr(&c, zero, &sat), 0);
    assert_false(sat);
    /* x1 = 1000 counts = 10 mm: r = -K1 * 0.01 = -118.198 N */
    const int16_t x[4] = { 1000, 0, 0, 0 };
    const double r = Q16F(ctl_lqr(&c, x, &sat));
    assert_false(sat);
    assert_true(fabs(r - (-11819.805153394593 * 0.01)) < 1e-3);
    /* all four terms: compare with the float sum */
    const int16_t y[4] = { -250, 300, 700, -123 };
    const double want = -(11819.805153394593 * -250e-5 + 2424.8093464084204 * 300e-4 +
                          -47242.87451289036 * 700e-6 + 724.9428982199304 * -123 * 2e-4);
    assert_true(fabs(Q16F(ctl_lqr(&c, y, &sat)) - want) < 1e-3);
}

static void test_lqr_saturation(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    bool sat = false;
    const int16_t big[4] = { 10000, 0, 0, 0 };        /* 0.1 m -> -1182 N, beyond 684 N */
    assert_int_equal(ctl_lqr(&c, big, &sat), -c.force_limit_n);
    assert_true(sat);
    const int16_t neg[4] = { -10000, 0, 0, 0 };
    assert_int_equal(ctl_lqr(&c, neg, &sat), c.force_limit_n);
    assert_true(sat);
    /* MAXPOS/MAXNEG gains and counts at the coarsest k_frac: no overflow, clean saturation */
    c.k_frac = 16U;
    c.force_limit_n = 32767 * FXP_Q16_ONE;
    for (uint8_t i = 0U; i < 4U; i++) {
        c.k_n_per_count[i] = INT32_MIN;
    }
    const int16_t maxneg[4] = { INT16_MIN, INT16_MIN, INT16_MIN, INT16_MIN };
    assert_int_equal(ctl_lqr(&c, maxneg, &sat), -c.force_limit_n);
    assert_true(sat);
    const int16_t maxpos[4] = { INT16_MAX, INT16_MAX, INT16_MAX, INT16_MAX };
    assert_int_equal(ctl_lqr(&c, maxpos, &sat), c.force_limit_n);
}

static void test_reset_initial_state(void **state)
{
    (void)state;
    ecu_tdc_state_t s;
    ctl_reset(&s, -321, 77, 5 * FXP_Q16_ONE);
    assert_int_equal(s.xm_n, -321 * FXP_Q16_ONE);
    assert_int_equal(s.f_prev_n, -321 * FXP_Q16_ONE);
    assert_int_equal(s.vrel_prev, 77);
    assert_int_equal(s.ua_mv, 5 * FXP_Q16_ONE);
}

static void test_tdc_one_step(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.t_over_tau_m = FXP_Q30_ONE / 4;                  /* tau_m = 4 T */
    ecu_tdc_state_t s;
    bool sat = true;
    ctl_reset(&s, 100, 0, 0);
    /* F(k) = 110 (moved +10 since F(k-1) = 100), r = 300, vrel 0 -> 50:
     *  dxm = 0.25 (300 - 100) = 50, e = 100 - 110 = -10, dF = 10, cT dv = 0.32318 * 50
     *  u = g (-10 + 50 - 10 + 16.159) = 5.27108 mV/N * 46.159 N */
    const q16_16_t u = ctl_force_loop(&c, &s, 300 * FXP_Q16_ONE, 110, 50, &sat);
    const double g = 345446.0 / 65536.0, ct = 21180.0 / 65536.0;
    const double want = g * (-10.0 + 50.0 - 10.0 + ct * 50.0);
    assert_false(sat);
    assert_true(fabs(Q16F(u) - want) < 1e-3);
    assert_int_equal(s.xm_n, 150 * FXP_Q16_ONE);
    assert_int_equal(s.f_prev_n, 110 * FXP_Q16_ONE);
    assert_int_equal(s.vrel_prev, 50);
    assert_int_equal(s.ua_mv, u);
    /* next step builds on u_a(k-1) */
    const q16_16_t u2 = ctl_force_loop(&c, &s, 300 * FXP_Q16_ONE, 110, 50, &sat);
    const double want2 = Q16F(u) + g * (0.25 * 150.0 + 40.0);
    assert_true(fabs(Q16F(u2) - want2) < 1e-3);
}

static void test_tdc_anti_windup(void **state)
{
    (void)state;
    const ecu_config_t c = fw_cfg();
    ecu_tdc_state_t s;
    bool sat = false;
    ctl_reset(&s, 0, 0, 0);
    /* a large persistent error: u clips at +v_max and the stored u_a is the clipped value */
    for (int i = 0; i < 5; i++) {
        (void)ctl_force_loop(&c, &s, c.force_limit_n, 0, 0, &sat);
    }
    assert_true(sat);
    assert_int_equal(s.ua_mv, c.v_max_mv * FXP_Q16_ONE);
    /* error reverses: the command leaves saturation immediately (no wound-up integrator) */
    const q16_16_t u = ctl_force_loop(&c, &s, -c.force_limit_n, 2000, 0, &sat);
    assert_true(u < c.v_max_mv * FXP_Q16_ONE);
    /* extreme inputs: MAXNEG/MAXPOS force jumps never overflow */
    ctl_reset(&s, INT16_MAX, 98303, c.v_max_mv * FXP_Q16_ONE);
    const q16_16_t ul = ctl_force_loop(&c, &s, -c.force_limit_n, INT16_MIN, -98304, &sat);
    assert_int_equal(ul, c.v_max_mv * FXP_Q16_ONE);   /* bracket = +34079 N */
    assert_true(sat);
}

static void test_tdc_bracket_clamp(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.ct_n_per_vcount = 1 << 20;       /* largest compensation ecu_init allows */
    c.g_mv_per_n = 1 << 24;            /* largest gain */
    ecu_tdc_state_t s;
    bool sat = false;
    ctl_reset(&s, 0, -98304, 0);
    assert_int_equal(ctl_force_loop(&c, &s, 0, 0, 98303, &sat), c.v_max_mv * FXP_Q16_ONE);
    ctl_reset(&s, 0, 98303, 0);
    assert_int_equal(ctl_force_loop(&c, &s, 0, 0, -98304, &sat), -c.v_max_mv * FXP_Q16_ONE);
}

static void test_open_loop(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.mode = (uint8_t)ECU_MODE_OPEN_LOOP;
    ecu_tdc_state_t s;
    bool sat = true;
    ctl_reset(&s, 0, 0, 0);
    const q16_16_t u = ctl_force_loop(&c, &s, 100 * FXP_Q16_ONE, 0, 1000, &sat);
    const double want = (957660.0 / 65536.0) * 100.0 + (111641.0 / 65536.0) * 1000.0;
    assert_false(sat);
    assert_true(fabs(Q16F(u) - want) < 1e-3);
    /* reference model still advances (shared state update, step 6) */
    assert_int_equal(s.xm_n, 100 * FXP_Q16_ONE);
    (void)ctl_force_loop(&c, &s, c.force_limit_n, 0, 30000, &sat);
    assert_true(sat);
}

/* Closed loop against the fast-actuator worst case F(k+1) = phi F(k) + gamma u(k). */
static double run_loop(const ecu_config_t *c, double gamma, double *last_du_sign_changes)
{
    ecu_tdc_state_t s;
    bool sat = false;
    double f = 0.0;
    double prev_u = 0.0;
    int changes = 0;
    ctl_reset(&s, 0, 0, 0);
    for (int k = 0; k < 200; k++) {
        const int16_t fc = (int16_t)lround(f);
        const double u = Q16F(ctl_force_loop(c, &s, 200 * FXP_Q16_ONE, fc, 0, &sat)) / 1000.0;
        if ((k > 150) && ((u - 0.0) * (prev_u - 0.0) < 0.0)) {
            changes++;
        }
        prev_u = u;
        f = gamma * u;
    }
    *last_du_sign_changes = (double)changes;
    return f;
}

static void test_stability_bound(void **state)
{
    (void)state;
    const double gamma = 68.0;                   /* seed one-period gain, N/V */
    ecu_config_t c = fw_cfg();
    c.ct_n_per_vcount = 0;
    double changes = 0.0;
    /* B_hat = 2 gamma / T: kappa = 0.5, tau_e = T -> roots +/-0.707, converges */
    c.g_mv_per_n = (q16_16_t)lround(1000.0 / (2.0 * gamma) * 65536.0);
    const double f_ok = run_loop(&c, gamma, &changes);
    assert_true(fabs(f_ok - 200.0) < 2.0);
    /* B_hat = gamma / T: kappa = 1, roots -1.618, 0.618 -> Nyquist-rate oscillation */
    c.g_mv_per_n = (q16_16_t)lround(1000.0 / gamma * 65536.0);
    (void)run_loop(&c, gamma, &changes);
    assert_true(changes > 40.0);                  /* sign flips nearly every step */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_vrel), cmocka_unit_test(test_lqr_value_and_sign),
        cmocka_unit_test(test_lqr_saturation), cmocka_unit_test(test_reset_initial_state),
        cmocka_unit_test(test_tdc_one_step), cmocka_unit_test(test_tdc_anti_windup),
        cmocka_unit_test(test_tdc_bracket_clamp), cmocka_unit_test(test_open_loop),
        cmocka_unit_test(test_stability_bound),
    };
    return cmocka_run_group_tests_name("ctl", tests, NULL, NULL);
}
