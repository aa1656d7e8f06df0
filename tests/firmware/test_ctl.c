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
    assert_int_equal(ctl_lqr(&c, big, &sat), -c.lqr.force_limit_n);
    assert_true(sat);
    const int16_t neg[4] = { -10000, 0, 0, 0 };
    assert_int_equal(ctl_lqr(&c, neg, &sat), c.lqr.force_limit_n);
    assert_true(sat);
    /* MAXPOS/MAXNEG gains and counts at the coarsest k_frac: no overflow, clean saturation */
    c.lqr.k_frac = 16U;
    c.lqr.force_limit_n = 32767 * FXP_Q16_ONE;
    for (uint8_t i = 0U; i < 4U; i++) {
        c.lqr.k_n_per_count[i] = INT32_MIN;
    }
    const int16_t maxneg[4] = { INT16_MIN, INT16_MIN, INT16_MIN, INT16_MIN };
    assert_int_equal(ctl_lqr(&c, maxneg, &sat), -c.lqr.force_limit_n);
    assert_true(sat);
    const int16_t maxpos[4] = { INT16_MAX, INT16_MAX, INT16_MAX, INT16_MAX };
    assert_int_equal(ctl_lqr(&c, maxpos, &sat), c.lqr.force_limit_n);
}

static void test_reset_initial_state(void **state)
{
    (void)state;
    ecu_tdc_state_t s;
    ctl_init(&s, -321, 77, 5 * FXP_Q16_ONE);
    assert_int_equal(s.xm_n, -321 * FXP_Q16_ONE);
    assert_int_equal(s.f_prev_n, -321 * FXP_Q16_ONE);
    assert_int_equal(s.vrel_prev, 77);
    assert_int_equal(s.ua_mv, 5 * FXP_Q16_ONE);
}

static void test_tdc_one_step(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.t_over_tau_m = FXP_Q30_ONE / 4;                  /* tau_m = 4 T */
    c.tdc.phi_hat = FXP_Q30_ONE;                           /* the integrating-actuator law */
    c.tdc.g_mv_per_n = 345446;
    c.tdc.ct_n_per_vcount = 21180;
    ecu_tdc_state_t s;
    bool sat = true;
    ctl_init(&s, 100, 0, 0);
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

/* The backward difference weighted by phi_hat: same step with phi_hat = 0.6, 0 (seed) and the
 * rounding of the Q2.30 product (nearest, ties toward +inf, on the Q16.16 bracket). */
static void test_tdc_one_step_phi_hat(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.t_over_tau_m = FXP_Q30_ONE / 4;
    const double g = (double)c.tdc.g_mv_per_n / 65536.0, ct = (double)c.tdc.ct_n_per_vcount / 65536.0;
    const q2_30_t ph[3] = { 644245094, 0, FXP_Q30_ONE / 3 };   /* 0.6, 0, 1/3 (rounded down) */
    for (int i = 0; i < 3; i++) {
        ecu_tdc_state_t s;
        bool sat = true;
        c.tdc.phi_hat = ph[i];
        ctl_init(&s, 100, 0, 0);
        const q16_16_t u = ctl_force_loop(&c, &s, 300 * FXP_Q16_ONE, 110, 50, &sat);
        const double phi = (double)ph[i] / 1073741824.0;
        const double want = g * (-phi * 10.0 + 50.0 - 10.0 + ct * 50.0);
        assert_false(sat);
        assert_true(fabs(Q16F(u) - want) < 1e-3);
        /* a falling force: -phi_hat * (-7) */
        const q16_16_t u2 = ctl_force_loop(&c, &s, 300 * FXP_Q16_ONE, 103, 50, &sat);
        const double want2 = Q16F(u) + g * (phi * 7.0 + 0.25 * 150.0 + (150.0 - 103.0));
        assert_true(fabs(Q16F(u2) - want2) < 1e-3);
    }
    /* the term alone, exactly: dxm = e = dv = 0, dF = +1 N, phi_hat = 1/3 - 2^-30/3:
     * 2^16 * (2^30/3 rounded down) / 2^30 = 21845.33.. -> rounds to 21845 (Q16.16 N) */
    c.tdc.phi_hat = FXP_Q30_ONE / 3;
    c.tdc.g_mv_per_n = FXP_Q16_ONE;                    /* 1 mV/N: u = -bracket */
    c.tdc.t_over_tau_e = FXP_Q30_ONE;
    ecu_tdc_state_t s;
    bool sat = true;
    ctl_init(&s, 0, 0, 0);
    s.xm_n = FXP_Q16_ONE;                            /* e = xm - F = 0 with F = 1 */
    const q16_16_t u = ctl_force_loop(&c, &s, FXP_Q16_ONE, 1, 0, &sat);
    assert_int_equal(u, -21845);
    /* a tie rounds toward +inf: dF = +1 N, phi_hat = 2^-17 * ... choose phi_hat = 2^13 + 2^13:
     * 2^16 * 2^14 / 2^30 = 1 exactly; phi_hat = 2^13: 0.5 -> 1 (tie up); dF = -1: -0.5 -> 0 */
    c.tdc.phi_hat = 1 << 13;
    ctl_init(&s, 0, 0, 0);
    s.xm_n = FXP_Q16_ONE;
    assert_int_equal(ctl_force_loop(&c, &s, FXP_Q16_ONE, 1, 0, &sat), -1);
    ctl_init(&s, 1, 0, 0);
    s.xm_n = 0;
    assert_int_equal(ctl_force_loop(&c, &s, 0, 0, 0, &sat), 0);
}

static void test_tdc_anti_windup(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    ecu_tdc_state_t s;
    bool sat = false;
    ctl_init(&s, 0, 0, 0);
    /* a large persistent error: u clips at +v_max and the stored u_a is the clipped value */
    for (int i = 0; i < 5; i++) {
        (void)ctl_force_loop(&c, &s, c.lqr.force_limit_n, 0, 0, &sat);
    }
    assert_true(sat);
    assert_int_equal(s.ua_mv, c.valve.v_max_mv * FXP_Q16_ONE);
    /* error reverses: the command leaves saturation immediately (no wound-up integrator) */
    const q16_16_t u = ctl_force_loop(&c, &s, -c.lqr.force_limit_n, 2000, 0, &sat);
    assert_true(u < c.valve.v_max_mv * FXP_Q16_ONE);
    /* extreme inputs: MAXNEG/MAXPOS force jumps never overflow, with either end of phi_hat:
     * bracket = -33451 + 65535 - 0.1077 * 196607 (+ 65535 with phi_hat = 1) = +10904 / +76439 N */
    for (int i = 0; i < 2; i++) {
        c.tdc.phi_hat = (i == 0) ? 0 : FXP_Q30_ONE;
        ctl_init(&s, INT16_MAX, 98303, c.valve.v_max_mv * FXP_Q16_ONE);
        const q16_16_t ul = ctl_force_loop(&c, &s, -c.lqr.force_limit_n, INT16_MIN, -98304, &sat);
        assert_int_equal(ul, c.valve.v_max_mv * FXP_Q16_ONE);
        assert_true(sat);
        /* and the mirror image clips at -v_max */
        ctl_init(&s, INT16_MIN, -98304, -c.valve.v_max_mv * FXP_Q16_ONE);
        const q16_16_t ur = ctl_force_loop(&c, &s, c.lqr.force_limit_n, INT16_MAX, 98303, &sat);
        assert_int_equal(ur, -c.valve.v_max_mv * FXP_Q16_ONE);
        assert_true(sat);
    }
}

static void test_tdc_bracket_clamp(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.ct_n_per_vcount = 1 << 20;       /* largest compensation ecu_init allows */
    c.tdc.g_mv_per_n = 1 << 24;            /* largest gain */
    ecu_tdc_state_t s;
    bool sat = false;
    ctl_init(&s, 0, -98304, 0);
    assert_int_equal(ctl_force_loop(&c, &s, 0, 0, 98303, &sat), c.valve.v_max_mv * FXP_Q16_ONE);
    ctl_init(&s, 0, 98303, 0);
    assert_int_equal(ctl_force_loop(&c, &s, 0, 0, -98304, &sat), -c.valve.v_max_mv * FXP_Q16_ONE);
}

/* The piston term follows the predicted velocity vrel + lead*dv: only vrel moves here (r = F = 0),
 * so u accumulates g*cT*(dv + lead*(dv - dv_prev)); against a double reference, exactly at the
 * ends, and without overflow at the extremes. */
static void test_tdc_piston_lead(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.piston_lead = 375809638;                          /* 0.35 in Q2.30 */
    const double g = Q16F(c.tdc.g_mv_per_n), ct = Q16F(c.tdc.ct_n_per_vcount);
    const double lead = (double)c.tdc.piston_lead / (double)FXP_Q30_ONE;
    const int32_t vrel[8] = { 0, 50, 120, 80, -200, -200, 3000, -3000 };
    ecu_tdc_state_t s;
    bool sat = true;
    ctl_init(&s, 0, vrel[0], 0);
    double u_ref = 0.0;
    double dv_prev = 0.0;
    for (int k = 1; k < 8; k++) {
        const double dv = (double)vrel[k] - (double)vrel[k - 1];
        u_ref += g * ct * (dv + lead * (dv - dv_prev));
        dv_prev = dv;
        const q16_16_t u = ctl_force_loop(&c, &s, 0, 0, vrel[k], &sat);
        assert_false(sat);
        assert_true(fabs(Q16F(u) - u_ref) < 1e-3 * (double)k);
        assert_int_equal(s.dv_prev, vrel[k] - vrel[k - 1]);
    }
    /* lead = 1 from rest: a step of 100 counts acts as a plain step of 200 */
    ecu_tdc_state_t a;
    ecu_tdc_state_t b;
    ctl_init(&a, 0, 0, 0);
    ctl_init(&b, 0, 0, 0);
    c.tdc.piston_lead = FXP_Q30_ONE;
    const q16_16_t ua = ctl_force_loop(&c, &a, 0, 0, 100, &sat);
    c.tdc.piston_lead = 0;
    assert_int_equal(ua, ctl_force_loop(&c, &b, 0, 0, 200, &sat));
    /* extremes: largest cT, gain and lead, vrel swinging rail to rail: clean saturation */
    c.tdc.piston_lead = FXP_Q30_ONE;
    c.tdc.ct_n_per_vcount = 1 << 20;
    c.tdc.g_mv_per_n = 1 << 24;
    ctl_init(&a, 0, -98304, 0);
    assert_int_equal(ctl_force_loop(&c, &a, 0, 0, 98303, &sat), c.valve.v_max_mv * FXP_Q16_ONE);
    assert_true(sat);
    assert_int_equal(ctl_force_loop(&c, &a, 0, 0, -98304, &sat), -c.valve.v_max_mv * FXP_Q16_ONE);
    assert_int_equal(ctl_force_loop(&c, &a, 0, 0, 98303, &sat), c.valve.v_max_mv * FXP_Q16_ONE);
}

static void test_open_loop(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.valve.mode = (uint8_t)ECU_MODE_OPEN_LOOP;
    ecu_tdc_state_t s;
    bool sat = true;
    ctl_init(&s, 0, 0, 0);
    const q16_16_t u = ctl_force_loop(&c, &s, 100 * FXP_Q16_ONE, 0, 1000, &sat);
    const double want = (957660.0 / 65536.0) * 100.0 + (111641.0 / 65536.0) * 1000.0;
    assert_false(sat);
    assert_true(fabs(Q16F(u) - want) < 1e-3);
    /* reference model still advances (shared state update, step 6) */
    assert_int_equal(s.xm_n, 100 * FXP_Q16_ONE);
    (void)ctl_force_loop(&c, &s, c.lqr.force_limit_n, 0, 30000, &sat);
    assert_true(sat);
}

/* Closed loop against the first-order plant F(k+1) = phi F(k) + gamma u(k). */
static double run_loop_phi(const ecu_config_t *c, double phi, double gamma, int n, double *sign_changes,
                           double *f_trace)
{
    ecu_tdc_state_t s;
    bool sat = false;
    double f = 0.0;
    double prev_u = 0.0;
    int changes = 0;
    ctl_init(&s, 0, 0, 0);
    for (int k = 0; k < n; k++) {
        const int16_t fc = (int16_t)lround(f);
        const double u = Q16F(ctl_force_loop(c, &s, 200 * FXP_Q16_ONE, fc, 0, &sat)) / 1000.0;
        if ((k > n - 50) && ((u - 0.0) * (prev_u - 0.0) < 0.0)) {
            changes++;
        }
        prev_u = u;
        f = phi * f + gamma * u;
        if (f_trace != NULL) {
            f_trace[k] = f;
        }
    }
    *sign_changes = (double)changes;
    return f;
}

static double run_loop(const ecu_config_t *c, double gamma, double *last_du_sign_changes)
{
    return run_loop_phi(c, 0.0, gamma, 200, last_du_sign_changes, NULL);
}

static void test_stability_bound(void **state)
{
    (void)state;
    const double gamma = 68.0;                   /* seed one-period gain, N/V */
    ecu_config_t c = fw_cfg();
    c.tdc.ct_n_per_vcount = 0;
    c.monitor.osc_max_level = 0U;                        /* the bare law (the monitor: tests below) */
    c.tdc.phi_hat = FXP_Q30_ONE;                     /* the integrating-actuator law */
    double changes = 0.0;
    /* B_hat = 2 gamma / T: kappa = 0.5, tau_e = T -> roots +/-0.707, converges */
    c.tdc.g_mv_per_n = (q16_16_t)lround(1000.0 / (2.0 * gamma) * 65536.0);
    const double f_ok = run_loop(&c, gamma, &changes);
    assert_true(fabs(f_ok - 200.0) < 2.0);
    /* B_hat = gamma / T: kappa = 1, roots -1.618, 0.618 -> Nyquist-rate oscillation */
    c.tdc.g_mv_per_n = (q16_16_t)lround(1000.0 / gamma * 65536.0);
    (void)run_loop(&c, gamma, &changes);
    assert_true(changes > 40.0);                  /* sign flips nearly every step */
}

/* phi_hat law: z^2 - (1 + phi - kappa phi_hat - kappa T/tau_e) z + (phi - kappa phi_hat).
 * phi_hat = phi and kappa = 1 with tau_e = tau_m = T is deadbeat (double root at 0) for any phi;
 * phi_hat = 0 on the memoryless plant: root 1 - kappa, stable for kappa < 2 only. */
static void test_stability_bound_phi_hat(void **state)
{
    (void)state;
    const double gamma = 68.0;
    ecu_config_t c = fw_cfg();
    c.tdc.ct_n_per_vcount = 0;
    c.monitor.osc_max_level = 0U;                        /* the bare law (the monitor: tests below) */
    double changes = 0.0;
    double tr[200];
    const double phis[3] = { 0.0, 0.6, 0.85 };
    for (int i = 0; i < 3; i++) {
        c.tdc.phi_hat = (q2_30_t)lround(phis[i] * 1073741824.0);
        c.tdc.g_mv_per_n = (q16_16_t)lround(1000.0 / gamma * 65536.0);           /* kappa = 1 */
        (void)run_loop_phi(&c, phis[i], gamma, 200, &changes, tr);
        /* r = 200 from k = 0, F(0) = xm(0) = 0: u(0) = g * dxm(0) = 200 g, so F(1) = r(0) and it
         * stays there (tr[k] = F(k+1); 1 N for the rounding of F to whole counts) */
        for (int k = 0; k < 200; k++) {
            assert_true(fabs(tr[k] - 200.0) < 1.0);
        }
        assert_true(changes < 1.0);
        /* the same gain with the integrating-actuator law phi_hat = 1 oscillates on this plant
         * whenever kappa (2 + 1) >= 2 (1 + phi): 3 >= 2 (1 + phi) for phi <= 0.5 */
        if (phis[i] <= 0.5) {
            c.tdc.phi_hat = FXP_Q30_ONE;
            (void)run_loop_phi(&c, phis[i], gamma, 200, &changes, NULL);
            assert_true(changes > 40.0);
        }
    }
    /* phi_hat = 0, phi = 0: kappa = 1.9 converges (root -0.9), kappa = 2.2 (root -1.2) does not */
    c.tdc.phi_hat = 0;
    c.tdc.g_mv_per_n = (q16_16_t)lround(1.9 * 1000.0 / gamma * 65536.0);
    const double f_ok = run_loop_phi(&c, 0.0, gamma, 400, &changes, NULL);
    assert_true(fabs(f_ok - 200.0) < 2.0);
    c.tdc.g_mv_per_n = (q16_16_t)lround(2.2 * 1000.0 / gamma * 65536.0);
    (void)run_loop_phi(&c, 0.0, gamma, 200, &changes, NULL);
    assert_true(changes > 40.0);
}

/* Closed loop on F(k+1) = gamma u(k - delay) (memoryless actuator, seed-like), reference
 * r(k) = 300 N sin(2 pi 12 Hz t) + a pseudo-random +/-5 N (road-like: the LQR reference moves
 * smoothly, sensor noise adds a few N of white content); returns the final de-tune level and,
 * over the last 200 steps, the largest |u(k) - u(k-1)| in V. */
static uint8_t run_monitored(const ecu_config_t *c, double gamma, int delay, int n, double *du_tail)
{
    ecu_tdc_state_t s;
    bool sat = false;
    double u_hist[2] = { 0.0, 0.0 };
    double f = 0.0;
    double prev_u = 0.0;
    uint32_t lcg = 12345U;
    *du_tail = 0.0;
    ctl_init(&s, 0, 0, 0);
    for (int k = 0; k < n; k++) {
        lcg = (lcg * 1103515245U) + 12345U;
        const int32_t r = (int32_t)lround(300.0 * sin(2.0 * 3.14159265358979 * 12.0 * 1e-3 * (double)k))
                          + (int32_t)((lcg >> 16) % 11U) - 5;
        const int16_t fc = (int16_t)lround(fmax(-32768.0, fmin(32767.0, f)));
        const double u = Q16F(ctl_force_loop(c, &s, r * FXP_Q16_ONE, fc, 0, &sat)) / 1000.0;
        if (k >= n - 200) {
            *du_tail = fmax(*du_tail, fabs(u - prev_u));
        }
        prev_u = u;
        const double u_applied = (delay == 0) ? u : u_hist[0];
        u_hist[0] = u;
        f = gamma * u_applied;
    }
    return s.detune;
}

/* The monitor leaves a stable loop alone: kappa = 1 (deadbeat), a moving reference, 5 s. */
static void test_monitor_quiet_on_a_stable_loop(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.ct_n_per_vcount = 0;
    const double gamma = 1000.0 / (Q16F(c.tdc.g_mv_per_n));   /* kappa = 1 */
    double du = 0.0;
    assert_int_equal(run_monitored(&c, gamma, 0, 5000, &du), 0);
}

/* kappa = 3 without extra delay: the bare law oscillates at Nyquist (root 1 - kappa = -2); the
 * monitor halves the feedback once (kappa 1.5, root -0.5) and the loop settles. */
static void test_monitor_detunes_a_nyquist_oscillation(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.ct_n_per_vcount = 0;
    const double gamma = 3.0 * 1000.0 / (Q16F(c.tdc.g_mv_per_n));
    double du = 0.0;
    assert_int_equal(run_monitored(&c, gamma, 0, 3000, &du), 1);
    assert_true(du < 0.5);            /* the reference's own steps: <= 33 N / (1.5 gamma) V */
    c.monitor.osc_max_level = 0U;             /* monitor off: still oscillating, bang-bang */
    assert_int_equal(run_monitored(&c, gamma, 0, 3000, &du), 0);
    assert_true(du > 19.0);
}

/* One extra sample of delay: z^2 - z + kappa, unstable above kappa = 1 at a sixth of the sample
 * rate, so du does not alternate every step; the valve swings limit to limit within the window.
 * kappa = 1.5 needs one halving (0.75: |z| = 0.87); kappa = 6 needs three (0.75 again). */
static void test_monitor_detunes_a_delayed_oscillation(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.ct_n_per_vcount = 0;
    const double g1 = 1000.0 / (Q16F(c.tdc.g_mv_per_n));
    double du = 0.0;
    assert_int_equal(run_monitored(&c, 1.5 * g1, 1, 4000, &du), 1);
    assert_true(du < 0.5);
    assert_int_equal(run_monitored(&c, 6.0 * g1, 1, 4000, &du), 3);
    assert_true(du < 0.5);
    c.monitor.osc_max_level = 2U;             /* capped: kappa 1.5 after two halvings still oscillates */
    assert_int_equal(run_monitored(&c, 6.0 * g1, 1, 4000, &du), 2);
    assert_true(du > 1.0);
}

/* The swing event needs the valve beyond +/-osc_swing_mv, not at its limits: the slowly growing
 * delayed oscillation (kappa 1.01, one extra sample: |z| = 1.005 per period at a sixth of the
 * sample rate) is de-tuned before the valve first saturates with the level at 0.8 v_max; with the
 * level at v_max (events only while saturated) it saturates first. */
static uint32_t first_trip(const ecu_config_t *c, double *umax_before)
{
    ecu_tdc_state_t s;
    bool sat = false;
    double u_prev = 0.0;
    double f = 0.0;
    *umax_before = 0.0;
    ctl_init(&s, 0, 0, 0);
    const double gamma = 1.01 * 1000.0 / Q16F(c->tdc.g_mv_per_n);
    for (uint32_t k = 0U; k < 2000U; k++) {
        const int32_t r = (k < 5U) ? 200 : 0;              /* a 200 N kick, then regulation */
        const int16_t fc = (int16_t)lround(fmax(-32768.0, fmin(32767.0, f)));
        const double u = Q16F(ctl_force_loop(c, &s, r * FXP_Q16_ONE, fc, 0, &sat)) / 1000.0;
        if (s.detune > 0U) {
            return k;
        }
        *umax_before = fmax(*umax_before, fabs(u));
        f = gamma * u_prev;
        u_prev = u;
    }
    return UINT32_MAX;
}

static void test_monitor_sees_a_swing_below_the_limits(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.ct_n_per_vcount = 0;
    double umax = 0.0;
    assert_true(first_trip(&c, &umax) < 2000U);
    assert_true(umax < 9.9);                  /* never at the 10 V limit before the trip */
    assert_true(umax >= 8.0);                 /* it had swung beyond the level */
    c.monitor.osc_swing_mv = c.valve.v_max_mv * FXP_Q16_ONE;
    assert_true(first_trip(&c, &umax) < 2000U);
    assert_true(umax > 9.999);                /* saturated first */
}

/* The loop of run_monitored without delay (gamma u(k) is F(k+1)), an input fault reported
 * (ctl_input_fault) on every period before fault_end; the state after n periods in *s and,
 * in first_kept, the first period with a kept (actuator) level (UINT32_MAX: none). */
static void run_faulty(const ecu_config_t *c, double gamma, uint32_t n, uint32_t fault_end,
                       ecu_tdc_state_t *s, uint32_t *first_kept)
{
    bool sat = false;
    double f = 0.0;
    *first_kept = UINT32_MAX;
    ctl_init(s, 0, 0, 0);
    for (uint32_t k = 0U; k < n; k++) {
        if (k < fault_end) {
            ctl_input_fault(s);
        }
        const int32_t r = (int32_t)lround(300.0 * sin(2.0 * 3.14159265358979 * 12.0 * 1e-3 * (double)k));
        const int16_t fc = (int16_t)lround(fmax(-32768.0, fmin(32767.0, f)));
        f = gamma * Q16F(ctl_force_loop(c, s, r * FXP_Q16_ONE, fc, 0, &sat)) / 1000.0;
        if ((s->detune_kept > 0U) && (*first_kept == UINT32_MAX)) {
            *first_kept = k;
        }
    }
}

/* Issue 14: a level learnt on faulty inputs is provisional. kappa = 3 (the Nyquist oscillation
 * above) with an input fault every period for 300 periods: one halving settles it, but it is not
 * the actuator's (detune_kept 0, the status's DETUNED) and it is dropped 4 * 2^osc_shift clean
 * periods after the last fault; the oscillation then returns on clean inputs and the verdict
 * latches. At the last level faulty inputs never set osc_persists; clean ones do. */
static void test_monitor_level_on_faulty_inputs_is_provisional(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.ct_n_per_vcount = 0;
    const double g1 = 1000.0 / (Q16F(c.tdc.g_mv_per_n));
    const uint32_t memory = 4U << c.monitor.osc_shift;
    ecu_tdc_state_t s;
    uint32_t kept = 0U;
    run_faulty(&c, 3.0 * g1, 300U, 300U, &s, &kept);
    assert_int_equal(s.detune, 1U);
    assert_int_equal(s.detune_kept, 0U);
    run_faulty(&c, 3.0 * g1, 300U + memory - 1U, 300U, &s, &kept);
    assert_int_equal(s.detune, 1U);              /* one clean period short of the memory */
    run_faulty(&c, 3.0 * g1, 300U + memory, 300U, &s, &kept);
    assert_int_equal(s.detune, 0U);              /* dropped: full gain again */
    run_faulty(&c, 3.0 * g1, 1500U, 300U, &s, &kept);
    assert_int_equal(s.detune, 1U);              /* oscillating again on clean inputs: kept */
    assert_int_equal(s.detune_kept, 1U);
    assert_true((kept > 300U + memory) && (kept < 1500U));
    /* a clean run latches at once (the first trip) */
    run_faulty(&c, 3.0 * g1, 300U, 0U, &s, &kept);
    assert_int_equal(s.detune_kept, 1U);
    assert_true(kept < 300U);
    /* kappa = 6 with one level allowed: 3 after it, still oscillating at the last level */
    c.monitor.osc_max_level = 1U;
    run_faulty(&c, 6.0 * g1, 2000U, 2000U, &s, &kept);
    assert_int_equal(s.detune, 1U);
    assert_false(s.osc_persists);               /* faulty inputs: the input's checks escalate */
    run_faulty(&c, 6.0 * g1, 1000U, 0U, &s, &kept);
    assert_int_equal(s.detune_kept, 1U);
    assert_true(s.osc_persists);                /* clean: the actuator is given up */
}

/* De-tuned, the feedback part of the bracket is divided by 2^detune (rounded), the piston term
 * is not: it is a feed-forward in volts that does not depend on the plant gain being wrong. */
static void test_detune_scales_the_feedback_only(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.monitor.osc_max_level = 0U;             /* the level is set by hand here */
    bool sat = false;
    ecu_tdc_state_t a;
    ecu_tdc_state_t b;
    ctl_init(&a, 0, 0, 0);
    ctl_init(&b, 0, 0, 0);
    b.detune = 2U;
    /* feedback only: r = 100 N, F = 0 -> bracket 100 N (dxm) + 0 (e at k = 0) */
    const q16_16_t ua = ctl_force_loop(&c, &a, 100 * FXP_Q16_ONE, 0, 0, &sat);
    const q16_16_t ub = ctl_force_loop(&c, &b, 100 * FXP_Q16_ONE, 0, 0, &sat);
    assert_true(fabs(Q16F(ub) - Q16F(ua) / 4.0) < 1e-3);
    /* piston term only: vrel steps by 1000 counts, nothing else moves */
    ecu_tdc_state_t p;
    ecu_tdc_state_t q;
    ctl_init(&p, 0, 0, 0);
    ctl_init(&q, 0, 0, 0);
    q.detune = 3U;
    assert_int_equal(ctl_force_loop(&c, &p, 0, 0, 1000, &sat), ctl_force_loop(&c, &q, 0, 0, 1000, &sat));
    /* ctl_reset keeps the level (it is the actuator's, not the episode's); ctl_init clears it */
    ctl_reset(&q, 0, 0, 0);
    assert_int_equal(q.detune, 3U);
    ctl_init(&q, 0, 0, 0);
    assert_int_equal(q.detune, 0U);
    /* open loop: no monitor, whatever the configuration */
    c.valve.mode = (uint8_t)ECU_MODE_OPEN_LOOP;
    c.monitor.osc_max_level = 6U;
    ecu_tdc_state_t o;
    ctl_init(&o, 0, 0, 0);
    for (int k = 0; k < 200; k++) {
        (void)ctl_force_loop(&c, &o, ((k & 1) != 0) ? c.lqr.force_limit_n : -c.lqr.force_limit_n, 0, 0, &sat);
    }
    assert_int_equal(o.detune, 0U);
}


/* ---- mode scheduler (docs/control-law.md, "Mode scheduler") --------------------------------- */


/* Double reference of the scheduler (the golden model's _schedule). */
typedef struct {
    bool active;
    double share;
    unsigned age;
    bool x3_valid;
    double x3_prev;
    bool window;                    /* a road step's window: the valve at 0 V */
} sched_ref_t;

static bool sched_ref_step(const ecu_config_t *c, sched_ref_t *s, double r_n, double vrel, double x3)
{
    const bool step = s->x3_valid && (fabs(x3 - s->x3_prev) > (double)c->sched.sched_step_tc);
    s->x3_valid = true;
    s->x3_prev = x3;
    const double d = fabs(vrel + (c->sched.sched_leak_vc_per_n / 65536.0) * r_n);
    const double alpha = ldexp(1.0, -(int)c->sched.sched_shift);
    s->share += alpha * (((d > (double)c->sched.sched_slow_vc) ? 1.0 : 0.0) - s->share);
    if (s->age < 65535U) {
        s->age++;
    }
    const bool dwelt = s->age >= c->sched.sched_dwell;
    bool to_active = false;
    if (s->active) {
        if (step || (d > (double)c->sched.sched_fast_vc) || (dwelt && (s->share > c->sched.sched_off_share / 1073741824.0))) {
            s->active = false;
            s->age = 0U;
            s->window = step;
        }
    } else if (step) {
        s->age = 0U;
    } else if (dwelt && (s->share < c->sched.sched_on_share / 1073741824.0)) {
        s->active = true;
        s->age = 0U;
        s->window = false;
        to_active = true;
    }
    if (s->age >= c->sched.sched_step_zero_age) {
        s->window = false;
    }
    return to_active;
}

static uint32_t lcg(uint32_t *x)
{
    *x = (*x * 1664525U) + 1013904223U;
    return *x >> 8U;
}

static void test_sched_disabled_is_always_active(void **state)
{
    (void)state;
    const ecu_config_t c = fw_cfg();
    ecu_tdc_state_t s;
    bool sat = false;
    ctl_init(&s, 0, 0, 0);
    assert_int_equal(ecu_config_check(&c), ECU_CFG_OK);
    for (int k = 0; k < 100; k++) {
        (void)ctl_force_loop(&c, &s, 500 * FXP_Q16_ONE, 0, 30000, &sat);   /* 3 m/s: far above */
        assert_true(ctl_strut_active(&s));
    }
}

static void test_sched_config_ranges(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    ecu_t e;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_OK);
    assert_int_equal(ecu_init(&e, &c), ECU_OK);
    c.sched.sched_on_share = c.sched.sched_off_share;               /* no hysteresis */
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_ON_SHARE);
    assert_int_equal(ecu_init(&e, &c), ECU_ERR_CONFIG);
    c = fw_sched_cfg();
    c.sched.sched_shift = 13U;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_SHIFT);
    c = fw_sched_cfg();
    c.sched.sched_slow_vc = 0;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_SLOW_VC);
    c = fw_sched_cfg();
    c.sched.sched_leak_vc_per_n = -1;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_LEAK_VC_PER_N);
    c = fw_sched_cfg();
    c.sched.sched_step_tc = 0;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_STEP_TC);
    c = fw_sched_cfg();
    c.sched.sched_wheel_innov = -1;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_WHEEL_INNOV);
    c.sched.sched_wheel_innov = FXP_Q30_ONE + 1;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_WHEEL_INNOV);
    c = fw_sched_cfg();
    c.sched.sched_zero_shift = 13U;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_ZERO_SHIFT);
    c = fw_sched_cfg();
    c.sched.sched_cue_rough = -1;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_CUE_ROUGH);
    c.sched.sched_cue_rough = FXP_Q30_ONE + 1;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_CUE_ROUGH);
    c = fw_sched_cfg();
    c.sched.sched_cue_shift = 0U;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_CUE_SHIFT);
    c.sched.sched_cue_shift = 11U;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_CUE_SHIFT);
    c = fw_sched_cfg();
    c.sched.sched_contact_innov = -1;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_CONTACT_INNOV);
    c.sched.sched_contact_innov = FXP_Q30_ONE + 1;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_CONTACT_INNOV);
    c = fw_sched_cfg();
    c.sched.sched_contact_age = (uint16_t)(c.sched.sched_dwell + 1U);
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_CONTACT_AGE);
    c = fw_sched_cfg();
    c.sched.sched_step_zero_age = (uint16_t)(c.sched.sched_dwell + 1U);   /* beyond the dwell */
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_STEP_ZERO_AGE);
    c.sched.sched_step_zero_age = c.sched.sched_dwell;
    c.sched.sched_step_age = (uint16_t)(c.sched.sched_dwell - 10U);
    assert_int_equal(ecu_config_check(&c), ECU_CFG_OK);
    c.sched.sched_step_zero_age = (uint16_t)(c.sched.sched_step_age - 1U);   /* before the step */
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_STEP_ZERO_AGE);
    c = fw_sched_cfg();
    c.sched.sched_step_age = (uint16_t)(c.sched.sched_dwell + 1U);   /* beyond the dwell */
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_STEP_AGE);
    c.sched.sched_step_age = c.sched.sched_dwell;
    c.sched.sched_step_zero_age = c.sched.sched_dwell;              /* no window: at the step age */
    assert_int_equal(ecu_config_check(&c), ECU_CFG_OK);
    c = fw_sched_cfg();
    c.sched.sched_off_share = FXP_Q30_ONE;
    assert_int_equal(ecu_config_check(&c), ECU_CFG_SCHED_OFF_SHARE);
    c.sched.sched_enabled = false;                            /* unused fields are not checked */
    assert_int_equal(ecu_config_check(&c), ECU_CFG_OK);
}

/* A fast trip goes passive at once (the valve following the piston's flow, clipped at v_max
 * without a saturation flag; memory following the inputs), the dwell holds it, and back to active
 * the loop restarts from the last flow-follow voltage exactly as ctl_reset from that voltage. */
static void test_sched_fast_trip_dwell_and_restart(void **state)
{
    (void)state;
    const ecu_config_t c = fw_sched_cfg();
    ecu_tdc_state_t s;
    ecu_tdc_state_t fresh;
    bool sat = true;
    ctl_init(&s, 0, 0, 0);
    (void)ctl_force_loop(&c, &s, 100 * FXP_Q16_ONE, 0, 100, &sat);
    assert_true(ctl_strut_active(&s));
    const q16_16_t u = ctl_force_loop(&c, &s, 0, 40, 9393, &sat);   /* just above 1.6 v_cap */
    assert_false(ctl_strut_active(&s));
    assert_int_equal(u, c.valve.v_max_mv * FXP_Q16_ONE);     /* (c/b) vrel = 16.0 V, clipped */
    assert_false(sat);
    assert_int_equal(s.xm_n, 40 * FXP_Q16_ONE);
    assert_int_equal(s.vrel_prev, 9393);
    /* passive for the dwell, the valve following vrel: the share decays long before it ends */
    const int32_t v_follow = 1000;                    /* 0.1 m/s: (c/b) vrel = 1.70 V */
    const q16_16_t u_follow = c.open_loop.ol_piston_mv_per_vcount * v_follow;
    for (uint32_t k = 1U; k < (uint32_t)c.sched.sched_dwell; k++) {
        assert_int_equal(ctl_force_loop(&c, &s, 0, 40, v_follow, &sat), u_follow);
        assert_false(ctl_strut_active(&s));
        assert_false(sat);
    }
    /* the switching step runs the law from the last flow-follow voltage, as a fresh state does
     * with the same inputs */
    const q16_16_t ua = ctl_force_loop(&c, &s, 200 * FXP_Q16_ONE, 41, 10, &sat);
    assert_true(ctl_strut_active(&s));
    ecu_config_t c_off = c;
    c_off.sched.sched_enabled = false;
    ctl_init(&fresh, 41, 10, u_follow);
    const q16_16_t ub = ctl_force_loop(&c_off, &fresh, 200 * FXP_Q16_ONE, 41, 10, &sat);
    assert_true(ua != 0);
    assert_int_equal(ua, ub);
    assert_int_equal(s.xm_n, fresh.xm_n);
    assert_int_equal(s.ua_mv, fresh.ua_mv);
}

/* A road step (|dx3| > sched_step_tc) goes passive at once whatever the demand; each further
 * step restarts the dwell; the first observation after ctl_reset is never a step; a step of
 * exactly the threshold is none. */
static void test_sched_road_step(void **state)
{
    (void)state;
    const ecu_config_t c = fw_sched_cfg();
    ecu_tdc_state_t s;
    bool sat = false;
    ctl_init(&s, 0, 0, 0);
    ctl_observe_tyre(&c, &s, 20000);                   /* first observation: no history */
    assert_false(s.road_step);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_true(ctl_strut_active(&s));
    ctl_observe_tyre(&c, &s, (int16_t)(20000 - c.sched.sched_step_tc));   /* exactly the threshold */
    assert_false(s.road_step);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_true(ctl_strut_active(&s));
    ctl_observe_tyre(&c, &s, (int16_t)(20000 - (2 * c.sched.sched_step_tc) - 1));   /* one count more */
    assert_true(s.road_step);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);      /* calm demand, yet passive */
    assert_false(ctl_strut_active(&s));
    /* half a dwell later another step: the dwell restarts from it */
    for (uint32_t k = 1U; k < ((uint32_t)c.sched.sched_dwell / 2U); k++) {
        ctl_observe_tyre(&c, &s, 0);
        (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    }
    ctl_observe_tyre(&c, &s, 9000);
    assert_true(s.road_step);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    for (uint32_t k = 1U; k < (uint32_t)c.sched.sched_dwell; k++) {
        ctl_observe_tyre(&c, &s, 9000);
        (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
        assert_false(ctl_strut_active(&s));
    }
    ctl_observe_tyre(&c, &s, 9000);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_true(ctl_strut_active(&s));
    /* ctl_reset forgets the last observation */
    ctl_reset(&s, 0, 0, 0);
    ctl_observe_tyre(&c, &s, -20000);
    assert_false(s.road_step);
}

/* A road step's trip holds the valve at 0 V, not the follow of a vrel the edge has upset, until
 * the dwell's age reaches sched_step_zero_age (here the whole dwell; then the follow, the strut
 * still passive on its share); a road step while passive opens no such window; a shorter window
 * ends at its own age; sched_step_zero_age = sched_step_age (fw_sched_cfg's 0) is none. */
static void test_sched_step_window_at_zero_volts(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    c.sched.sched_step_zero_age = c.sched.sched_dwell;
    ecu_tdc_state_t s;
    bool sat = true;
    const int32_t v_slow = 6000;                       /* above slow, below fast: the share rises */
    const q16_16_t u_follow = c.valve.v_max_mv * FXP_Q16_ONE;   /* (c/b) vrel = 10.2 V, clipped */
    const int16_t x3_step = (int16_t)(20000 - (2 * c.sched.sched_step_tc) - 1);
    ctl_init(&s, 0, 0, 0);
    ctl_observe_tyre(&c, &s, 20000);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_true(ctl_strut_active(&s));
    ctl_observe_tyre(&c, &s, x3_step);
    assert_int_equal(ctl_force_loop(&c, &s, 0, 0, v_slow, &sat), 0);
    assert_false(ctl_strut_active(&s));
    assert_true(s.step_window);
    assert_false(sat);
    for (uint32_t k = 1U; k < (uint32_t)c.sched.sched_dwell; k++) {
        ctl_observe_tyre(&c, &s, x3_step);
        assert_int_equal(ctl_force_loop(&c, &s, 0, 0, v_slow, &sat), 0);
        assert_false(ctl_strut_active(&s));
    }
    ctl_observe_tyre(&c, &s, x3_step);                  /* the dwell's end */
    assert_int_equal(ctl_force_loop(&c, &s, 0, 0, v_slow, &sat), u_follow);   /* clipped: 10 V */
    assert_false(ctl_strut_active(&s));
    assert_false(s.step_window);
    ctl_observe_tyre(&c, &s, (int16_t)(x3_step - (2 * c.sched.sched_step_tc) - 1));   /* passive */
    assert_true(s.road_step);
    assert_int_equal(ctl_force_loop(&c, &s, 0, 0, v_slow, &sat), u_follow);
    assert_false(s.step_window);
    for (uint16_t window = 0U; window <= 20U; window += 20U) {
        c.sched.sched_step_zero_age = window;
        ctl_init(&s, 0, 0, 0);
        ctl_observe_tyre(&c, &s, 20000);
        (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
        for (uint32_t k = 0U; k < (uint32_t)window; k++) {
            ctl_observe_tyre(&c, &s, x3_step);
            assert_int_equal(ctl_force_loop(&c, &s, 0, 0, v_slow, &sat), 0);
        }
        ctl_observe_tyre(&c, &s, x3_step);
        assert_int_equal(ctl_force_loop(&c, &s, 0, 0, v_slow, &sat), u_follow);
        assert_false(ctl_strut_active(&s));
    }
}

/* The wheel cue: an innovation below -sched_wheel_innov is a road step (exactly the threshold is
 * none); 0 switches the cue off; it only adds to the x3 detector of the same period. */
static void test_sched_wheel_cue(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    c.sched.sched_wheel_innov = 310 * FXP_Q16_ONE;        /* ~74 m/s^2 in 0.239 m/s^2 counts */
    ecu_tdc_state_t s;
    bool sat = false;
    ctl_init(&s, 0, 0, 0);
    ctl_observe_tyre(&c, &s, 0);
    ctl_observe_wheel(&c, &s, -c.sched.sched_wheel_innov);     /* exactly the threshold */
    assert_false(s.road_step);
    ctl_observe_wheel(&c, &s, c.sched.sched_wheel_innov + 1);  /* the other sign: no free fall */
    assert_false(s.road_step);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_true(ctl_strut_active(&s));
    ctl_observe_tyre(&c, &s, 0);
    ctl_observe_wheel(&c, &s, -c.sched.sched_wheel_innov - 1);  /* one LSB beyond */
    assert_true(s.road_step);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);      /* calm demand, yet passive */
    assert_false(ctl_strut_active(&s));
    ctl_observe_tyre(&c, &s, 0);                        /* the next period starts from x3 alone */
    assert_false(s.road_step);
    c.sched.sched_wheel_innov = 0;                      /* off */
    ctl_observe_wheel(&c, &s, INT32_MIN);
    assert_false(s.road_step);
}

/* The roughness gate: the cue fires only while the filtered |innovation| of the periods before is
 * below sched_cue_rough (a lone edge on a smooth road); the filter r <- r - r/2^sh + |e|/2^sh
 * follows |e| of either sign, INT32_MIN included, and ctl_reset empties it. */
static void test_sched_wheel_cue_gate(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    c.sched.sched_wheel_innov = 310 * FXP_Q16_ONE;
    c.sched.sched_cue_rough = 34 * FXP_Q16_ONE;           /* ~8 m/s^2 */
    c.sched.sched_cue_shift = 5U;
    ecu_tdc_state_t s;
    ctl_init(&s, 0, 0, 0);
    ctl_observe_tyre(&c, &s, 0);
    ctl_observe_wheel(&c, &s, -311 * FXP_Q16_ONE);       /* smooth road before: a step */
    assert_true(s.road_step);
    assert_int_equal(s.cue_rough, (uint32_t)(311 * FXP_Q16_ONE) >> 5U);
    for (uint32_t k = 0U; k < 64U; k++) {                 /* a rough road: |e| ~ 100 counts */
        ctl_observe_tyre(&c, &s, 0);
        ctl_observe_wheel(&c, &s, ((k & 1U) != 0U) ? (100 * FXP_Q16_ONE) : (-100 * FXP_Q16_ONE));
    }
    assert_true(s.cue_rough > (uint32_t)c.sched.sched_cue_rough);
    ctl_observe_tyre(&c, &s, 0);
    ctl_observe_wheel(&c, &s, -311 * FXP_Q16_ONE);       /* the same edge on it: no step */
    assert_false(s.road_step);
    c.sched.sched_cue_rough = 0;                          /* no gate */
    ctl_observe_tyre(&c, &s, 0);
    ctl_observe_wheel(&c, &s, -311 * FXP_Q16_ONE);
    assert_true(s.road_step);
    const uint32_t kept = s.cue_rough;
    ctl_observe_wheel(&c, &s, -100 * FXP_Q16_ONE);       /* no gate: no filter either */
    assert_int_equal(s.cue_rough, kept);
    c.sched.sched_cue_rough = 34 * FXP_Q16_ONE;
    ctl_reset(&s, 0, 0, 0);
    assert_int_equal(s.cue_rough, 0U);
    ctl_observe_wheel(&c, &s, INT32_MIN);                 /* |e| = 2^31: no overflow */
    assert_int_equal(s.cue_rough, (uint32_t)1U << 26U);
}

/* The tyre's re-contact (innovation above +sched_contact_innov) while passive after a road step's
 * trip ends the window: the dwell's age at least sched_contact_age, once per trip; not after a
 * demand trip, not while active, not with sched_contact_innov = 0. */
static void test_sched_contact(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    c.sched.sched_step_age = 10U;                         /* of a 50-period dwell */
    c.sched.sched_contact_innov = 400 * FXP_Q16_ONE;
    c.sched.sched_contact_age = 45U;                      /* then 5 periods at most */
    ecu_tdc_state_t s;
    bool sat = false;
    ctl_init(&s, 0, 0, 0);
    ctl_observe_tyre(&c, &s, 0);
    ctl_observe_wheel(&c, &s, 401 * FXP_Q16_ONE);         /* active: no window to end */
    assert_true(s.contact);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_true(ctl_strut_active(&s));
    assert_false(s.step_armed);
    ctl_observe_tyre(&c, &s, 9000);                       /* a road step: armed */
    ctl_observe_wheel(&c, &s, 0);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_false(ctl_strut_active(&s));
    assert_true(s.step_armed);
    ctl_observe_tyre(&c, &s, 9000);
    ctl_observe_wheel(&c, &s, 400 * FXP_Q16_ONE);         /* exactly the threshold: no contact */
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_int_equal(s.sched_age, 11U);
    ctl_observe_tyre(&c, &s, 9000);
    ctl_observe_wheel(&c, &s, 401 * FXP_Q16_ONE);         /* re-contact: age 45, disarmed */
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_int_equal(s.sched_age, 45U);
    assert_false(s.step_armed);
    s.sched_age = 20U;                                    /* a second contact: no effect */
    ctl_observe_tyre(&c, &s, 9000);
    ctl_observe_wheel(&c, &s, 401 * FXP_Q16_ONE);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_int_equal(s.sched_age, 21U);
    ctl_init(&s, 0, 0, 0);                                /* a demand trip: not armed */
    ctl_observe_tyre(&c, &s, 0);
    ctl_observe_wheel(&c, &s, 0);
    (void)ctl_force_loop(&c, &s, 0, 0, 30000, &sat);
    assert_false(ctl_strut_active(&s));
    assert_false(s.step_armed);
    ctl_observe_tyre(&c, &s, 0);
    ctl_observe_wheel(&c, &s, 401 * FXP_Q16_ONE);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_int_equal(s.sched_age, 1U);
    c.sched.sched_contact_innov = 0;                      /* off */
    ctl_observe_wheel(&c, &s, INT32_MAX);
    assert_false(s.contact);
}

/* sched_step_age: a road step restarts the dwell at this age (passive dwell - age periods after
 * it), from active and from passive, never shortening a longer dwell; a demand trip keeps the
 * whole dwell. */
static void test_sched_step_age(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    c.sched.sched_step_age = 40U;                         /* of a 50-period dwell: 10 passive */
    ecu_tdc_state_t s;
    bool sat = false;
    ctl_init(&s, 0, 0, 0);
    ctl_observe_tyre(&c, &s, 0);
    ctl_observe_tyre(&c, &s, 9000);                       /* a road step */
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_false(ctl_strut_active(&s));
    assert_int_equal(s.sched_age, 40U);
    uint32_t n = 1U;
    while (!ctl_strut_active(&s) && (n < 100U)) {
        ctl_observe_tyre(&c, &s, 9000);
        (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
        n++;
    }
    assert_int_equal(n, 11U);                             /* the step's period + 10 */
    s.strut_active = false;                               /* passive early in a whole dwell */
    s.sched_age = 3U;
    ctl_observe_tyre(&c, &s, 0);                          /* a step: the longer dwell stays */
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_int_equal(s.sched_age, 4U);
    s.sched_age = 45U;                                    /* late in it: back to 40 */
    ctl_observe_tyre(&c, &s, 9000);
    (void)ctl_force_loop(&c, &s, 0, 0, 10, &sat);
    assert_int_equal(s.sched_age, 40U);
    ctl_init(&s, 0, 0, 0);                                /* a demand trip: the whole dwell */
    ctl_observe_tyre(&c, &s, 0);
    (void)ctl_force_loop(&c, &s, 0, 0, 30000, &sat);
    assert_false(ctl_strut_active(&s));
    assert_int_equal(s.sched_age, 0U);
}

/* Settling: for sched_settle periods after ctl_reset the strut rides passive with the valve at
 * 0 V (not the flow follow), no scheduler history (a fast demand does not count), the last one
 * asks the bypass shut; then the activation hold and the loop, as without settling. */
static void test_sched_settle(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    c.sched.sched_settle = 5U;
    c.sched.bypass_close_periods = 2U;
    ecu_tdc_state_t s;
    bool sat = true;
    ctl_init(&s, 7, 100, 0);
    for (uint32_t k = 0U; k < 4U; k++) {
        ctl_observe_tyre(&c, &s, (int16_t)(k * 20000U));   /* road steps are ignored too */
        sat = true;
        assert_int_equal(ctl_force_loop(&c, &s, 500 * FXP_Q16_ONE, 7, 30000, &sat), 0);
        assert_false(sat);
        assert_false(ctl_strut_active(&s));
    }
    ctl_observe_tyre(&c, &s, (int16_t)(3U * 20000U));   /* the same x3: no step from here on */
    assert_int_equal(ctl_force_loop(&c, &s, 500 * FXP_Q16_ONE, 7, 100, &sat), 0);
    assert_true(ctl_strut_active(&s));                  /* the last settling period: shut it */
    assert_int_equal(s.sched_share, 0);
    /* the activation hold: the flow follow for bypass_close_periods */
    const q16_16_t follow = (q16_16_t)(c.open_loop.ol_piston_mv_per_vcount * 100);
    assert_int_equal(ctl_force_loop(&c, &s, 0, 7, 100, &sat), follow);
    assert_int_equal(ctl_force_loop(&c, &s, 0, 7, 100, &sat), follow);
    assert_true(ctl_strut_active(&s));
    /* ctl_reset settles again */
    ctl_reset(&s, 7, 100, 0);
    assert_int_equal(ctl_force_loop(&c, &s, 0, 7, 100, &sat), 0);
    assert_false(ctl_strut_active(&s));
}

/* Activation: for bypass_close_periods periods after ctl_reset (and after a switch back to
 * active) the valve follows the piston flow with the bypass request closed and nothing clipped
 * flagged; the next period runs the law exactly as a state started then, with no hold, from the
 * follow voltage. */
static void test_activation_follows_flow_while_bypass_shuts(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    c.sched.bypass_close_periods = 10U;
    ecu_config_t c_now = c;
    c_now.sched.bypass_close_periods = 0U;
    ecu_tdc_state_t s;
    ecu_tdc_state_t fresh;
    bool sat = true;
    const int32_t v = 1000;                            /* 0.1 m/s: 1.70 V follow */
    const q16_16_t u_follow = c.open_loop.ol_piston_mv_per_vcount * v;
    ctl_init(&s, 0, 0, 0);
    for (uint32_t k = 0U; k < 10U; k++) {
        const q16_16_t u = ctl_force_loop(&c, &s, 300 * FXP_Q16_ONE, (int16_t)(5 + k), v, &sat);
        assert_true(ctl_strut_active(&s));
        assert_int_equal(u, u_follow);
        assert_false(sat);
    }
    ctl_init(&fresh, 14, v, u_follow);
    const q16_16_t ua = ctl_force_loop(&c, &s, 300 * FXP_Q16_ONE, 15, v, &sat);
    const q16_16_t ub = ctl_force_loop(&c_now, &fresh, 300 * FXP_Q16_ONE, 15, v, &sat);
    assert_true(ua != u_follow);
    assert_int_equal(ua, ub);
    assert_int_equal(s.xm_n, fresh.xm_n);
    /* a switch back to active holds again: trip passive (fast), dwell, return */
    (void)ctl_force_loop(&c, &s, 0, 40, 9393, &sat);
    assert_false(ctl_strut_active(&s));
    for (uint32_t k = 1U; k < (uint32_t)c.sched.sched_dwell; k++) {
        (void)ctl_force_loop(&c, &s, 0, 40, v, &sat);
    }
    for (uint32_t k = 0U; k < 10U; k++) {
        assert_int_equal(ctl_force_loop(&c, &s, 300 * FXP_Q16_ONE, 40, v, &sat), u_follow);
        assert_true(ctl_strut_active(&s));
    }
    assert_true(ctl_force_loop(&c, &s, 300 * FXP_Q16_ONE, 40, v, &sat) != u_follow);
}

/* Fixed point against the double reference over a long input sequence with calm and rough
 * stretches: the same decision in every period, the share within 1e-6. */
static void test_sched_matches_double_reference(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    c.sched.sched_step_zero_age = 30U;
    ecu_tdc_state_t s;
    sched_ref_t ref = { true, 0.0, 65535U, false, 0.0, false };
    int32_t x3 = 0;
    uint32_t steps = 0U;
    bool sat = false;
    uint32_t x = 12345U;
    uint32_t switches = 0U;
    uint32_t passive = 0U;
    uint32_t windows = 0U;
    double worst = 0.0;
    ctl_init(&s, 0, 0, 0);
    for (int k = 0; k < 20000; k++) {
        /* amplitude in vcounts: calm (0.3 v_cap) and rough (1.3 v_cap) stretches of 1-3 s */
        const int32_t amp = (((k / 1500) % 3) == 1) ? 7600 : 1800;
        const int32_t vrel = (int32_t)(lcg(&x) % (uint32_t)(2 * amp + 1)) - amp;
        const int32_t r_int = (int32_t)(lcg(&x) % 1369U) - 684;
        const q16_16_t r_n = (r_int * FXP_Q16_ONE) + (int32_t)(lcg(&x) % 65536U);
        const int16_t f = (int16_t)((int32_t)(lcg(&x) % 801U) - 400);
        /* tyre deflection: a walk of up to +-2 mm per period, and a road step (> 8 mm) every
         * ~1.4 s on average */
        const bool jump = (lcg(&x) % 1400U) == 0U;
        x3 += (int32_t)(lcg(&x) % 4001U) - 2000;
        x3 = jump ? ((x3 > 0) ? (x3 - 12000) : (x3 + 12000)) : x3;
        x3 = (x3 > 30000) ? 30000 : ((x3 < -30000) ? -30000 : x3);
        ctl_observe_tyre(&c, &s, (int16_t)x3);
        steps += s.road_step ? 1U : 0U;
        const bool was = ctl_strut_active(&s);
        const q16_16_t u = ctl_force_loop(&c, &s, r_n, f, vrel, &sat);
        (void)sched_ref_step(&c, &ref, r_n / 65536.0, (double)vrel, (double)x3);
        assert_int_equal(ctl_strut_active(&s), ref.active);
        if (!ref.active) {
            /* the flow-follow voltage, computed in double and clipped at v_max */
            double u_ref = (c.open_loop.ol_piston_mv_per_vcount / 65536.0) * (double)vrel;
            u_ref = (u_ref > c.valve.v_max_mv) ? c.valve.v_max_mv : ((u_ref < -c.valve.v_max_mv) ? -c.valve.v_max_mv : u_ref);
            u_ref = ref.window ? 0.0 : u_ref;                  /* a road step's window: 0 V */
            windows += ref.window ? 1U : 0U;
            assert_true(fabs((u / 65536.0) - u_ref) < 1e-3);
            passive++;
        }
        switches += (was != ref.active) ? 1U : 0U;
        const double err = fabs(s.sched_share / 1073741824.0 - ref.share);
        worst = (err > worst) ? err : worst;
    }
    print_message("scheduler: %u switches, %u passive periods of 20000 (%u at 0 V after a road "
                  "step), %u road steps, share error %.3g\n", switches, passive, windows, steps, worst);
    assert_true(windows > 0U);
    assert_true(steps >= 5U);
    assert_true(worst < 1e-6);
    assert_true(switches >= 6U);
    assert_true(passive > 3000U);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_vrel), cmocka_unit_test(test_lqr_value_and_sign),
        cmocka_unit_test(test_activation_follows_flow_while_bypass_shuts),
        cmocka_unit_test(test_lqr_saturation), cmocka_unit_test(test_reset_initial_state),
        cmocka_unit_test(test_tdc_one_step), cmocka_unit_test(test_tdc_one_step_phi_hat),
        cmocka_unit_test(test_tdc_anti_windup),
        cmocka_unit_test(test_tdc_bracket_clamp), cmocka_unit_test(test_tdc_piston_lead),
        cmocka_unit_test(test_open_loop),
        cmocka_unit_test(test_stability_bound), cmocka_unit_test(test_stability_bound_phi_hat),
        cmocka_unit_test(test_monitor_quiet_on_a_stable_loop),
        cmocka_unit_test(test_monitor_detunes_a_nyquist_oscillation),
        cmocka_unit_test(test_monitor_detunes_a_delayed_oscillation),
        cmocka_unit_test(test_monitor_sees_a_swing_below_the_limits),
        cmocka_unit_test(test_detune_scales_the_feedback_only),
        cmocka_unit_test(test_monitor_level_on_faulty_inputs_is_provisional),
        cmocka_unit_test(test_sched_disabled_is_always_active),
        cmocka_unit_test(test_sched_config_ranges),
        cmocka_unit_test(test_sched_fast_trip_dwell_and_restart),
        cmocka_unit_test(test_sched_road_step),
        cmocka_unit_test(test_sched_wheel_cue),
        cmocka_unit_test(test_sched_wheel_cue_gate),
        cmocka_unit_test(test_sched_step_age),
        cmocka_unit_test(test_sched_step_window_at_zero_volts),
        cmocka_unit_test(test_sched_contact),
        cmocka_unit_test(test_sched_settle),
        cmocka_unit_test(test_sched_matches_double_reference),
    };
    return cmocka_run_group_tests_name("ctl", tests, NULL, NULL);
}
