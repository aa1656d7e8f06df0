/* test_ecu.c - configuration rejection (ranges, stability bound), step output frames, status, the
 * state estimator in the step. */
#include "fw_test.h"
#include "est_config.h"
#include "sens_config.h"

static ecu_config_t cfg;
static ecu_t ecu;

static int setup(void **state)
{
    (void)state;
    cfg = fw_cfg();
    return (ecu_init(&ecu, &cfg) == ECU_OK) ? 0 : -1;
}

static ecu_status_t init_with(const ecu_config_t *c)
{
    static ecu_t e;
    return ecu_init(&e, c);
}

static void test_null_args(void **state)
{
    (void)state;
    assert_int_equal(ecu_init(NULL, &cfg), ECU_ERR_NULL);
    assert_int_equal(ecu_init(&ecu, NULL), ECU_ERR_NULL);
    assert_int_equal(ecu_step(NULL, 0U, NULL, 0U), 0);
    ecu_set_can_health(NULL, NULL);
    ecu_set_can_health(&ecu, NULL);
    assert_int_equal(ecu_valve_mv(NULL), 0);
    assert_int_equal(ecu_valve_q16_mv(NULL), 0);
    assert_int_equal(ecu_force_ref_q16_n(NULL), 0);
    assert_int_equal(ecu_state(NULL), ECU_STATE_INIT);
    assert_int_equal(ecu_fault_flags(NULL), 0);
    assert_false(ecu_strut_active(NULL));                 /* no ECU: bypass open */
}

/* The bypass stays open (solenoid de-energised) before the first step, on a rejected
 * configuration (ecu_step refuses to run: the port keeps its reset state) and after a re-init
 * of an ECU that was active. */
static void test_strut_passive_by_default(void **state)
{
    (void)state;
    assert_false(ecu_strut_active(&ecu));                 /* after ecu_init, before a step */
    uint32_t k = 0U;
    const int16_t x[4] = { 0, 0, 0, 0 };
    (void)fw_run(&ecu, &k, 21U, x, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_true(ecu_strut_active(&ecu));
    ecu_config_t bad = fw_cfg();
    bad.valve.v_max_mv = 0;
    assert_int_equal(ecu_init(&ecu, &bad), ECU_ERR_CONFIG);
    assert_false(ecu_strut_active(&ecu));
    ecu_frame_t tx[ECU_TX_MAX];
    assert_int_equal(ecu_step(&ecu, k * 1000U, tx, 2U), 0);
    assert_false(ecu_strut_active(&ecu));
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    assert_false(ecu_strut_active(&ecu));
    assert_true(ctl_strut_active(&ecu.tdc));              /* the scheduler's default */
}

/* A value out of range: ecu_init refuses it, and ecu_config_check names the group and field. */
#define REJECT(code, field, value) do { ecu_config_t c_ = fw_cfg(); c_.field = (value); \
    assert_int_equal(init_with(&c_), ECU_ERR_CONFIG); \
    assert_int_equal(ecu_config_check(&c_), (code)); } while (0)
#define ACCEPT(field, value) do { ecu_config_t c_ = fw_cfg(); c_.field = (value); \
    assert_int_equal(init_with(&c_), ECU_OK); } while (0)

static void test_config_ranges(void **state)
{
    (void)state;
    REJECT(ECU_CFG_LQR_K_FRAC, lqr.k_frac, 15U);
    ACCEPT(lqr.k_frac, 16U);
    REJECT(ECU_CFG_LQR_K_FRAC, lqr.k_frac, 31U);
    REJECT(ECU_CFG_LQR_FORCE_LIMIT_N, lqr.force_limit_n, 0);
    REJECT(ECU_CFG_LQR_FORCE_LIMIT_N, lqr.force_limit_n, INT32_MAX);
    ACCEPT(lqr.force_limit_n, 32767 * FXP_Q16_ONE);
    REJECT(ECU_CFG_VALVE_V_MAX_MV, valve.v_max_mv, 0);
    REJECT(ECU_CFG_VALVE_V_MAX_MV, valve.v_max_mv, 10001);
    ACCEPT(valve.v_max_mv, 10000);
    REJECT(ECU_CFG_VALVE_MODE, valve.mode, 2U);
    ACCEPT(valve.mode, (uint8_t)ECU_MODE_OPEN_LOOP);
    REJECT(ECU_CFG_TDC_T_OVER_TAU_M, tdc.t_over_tau_m, 0);
    REJECT(ECU_CFG_TDC_T_OVER_TAU_M, tdc.t_over_tau_m, FXP_Q30_ONE + 1);
    REJECT(ECU_CFG_TDC_T_OVER_TAU_E, tdc.t_over_tau_e, 0);
    REJECT(ECU_CFG_TDC_T_OVER_TAU_E, tdc.t_over_tau_e, -1);
    REJECT(ECU_CFG_TDC_G_MV_PER_N, tdc.g_mv_per_n, 0);
    REJECT(ECU_CFG_TDC_G_MV_PER_N, tdc.g_mv_per_n, (1 << 24) + 1);
    REJECT(ECU_CFG_TDC_CT_N_PER_VCOUNT, tdc.ct_n_per_vcount, -1);
    REJECT(ECU_CFG_TDC_CT_N_PER_VCOUNT, tdc.ct_n_per_vcount, (1 << 20) + 1);
    ACCEPT(tdc.ct_n_per_vcount, 0);
    REJECT(ECU_CFG_TDC_GAMMA_MAX_N_PER_V, tdc.gamma_max_n_per_v, 0);
    REJECT(ECU_CFG_TDC_PHI_HAT, tdc.phi_hat, -1);
    REJECT(ECU_CFG_TDC_PHI_HAT, tdc.phi_hat, FXP_Q30_ONE + 1);
    REJECT(ECU_CFG_TDC_PHI_HAT, tdc.phi_hat, INT32_MIN);
    ACCEPT(tdc.phi_hat, 0);
    REJECT(ECU_CFG_MONITOR_OSC_SWING_MV, monitor.osc_swing_mv, 0);
    REJECT(ECU_CFG_MONITOR_OSC_SWING_MV, monitor.osc_swing_mv, 10000 * FXP_Q16_ONE + 1);
    ACCEPT(monitor.osc_swing_mv, 1);
    ACCEPT(monitor.osc_swing_mv, 10000 * FXP_Q16_ONE);
    REJECT(ECU_CFG_TDC_PISTON_LEAD, tdc.piston_lead, -1);
    REJECT(ECU_CFG_TDC_PISTON_LEAD, tdc.piston_lead, FXP_Q30_ONE + 1);
    ACCEPT(tdc.piston_lead, 0);
    ACCEPT(tdc.piston_lead, FXP_Q30_ONE);
    {   /* phi_hat = 1 is in range (with a gain the bound allows for it: the previous seed g) */
        ecu_config_t c1 = fw_cfg();
        c1.tdc.phi_hat = FXP_Q30_ONE;
        c1.tdc.g_mv_per_n = 345446;
        assert_int_equal(init_with(&c1), ECU_OK);
        c1.tdc.phi_hat = FXP_Q30_ONE + 1;
        assert_int_equal(init_with(&c1), ECU_ERR_CONFIG);
    }
    REJECT(ECU_CFG_MONITOR_OSC_DU_THR_MV, monitor.osc_du_thr_mv, 0);
    REJECT(ECU_CFG_MONITOR_OSC_DU_THR_MV, monitor.osc_du_thr_mv, 10000 * FXP_Q16_ONE + 1);
    ACCEPT(monitor.osc_du_thr_mv, 10000 * FXP_Q16_ONE);
    REJECT(ECU_CFG_MONITOR_OSC_TRIP, monitor.osc_trip, 0);
    REJECT(ECU_CFG_MONITOR_OSC_TRIP, monitor.osc_trip, FXP_Q30_ONE);
    ACCEPT(monitor.osc_trip, FXP_Q30_ONE - 1);
    REJECT(ECU_CFG_MONITOR_OSC_WINDOW, monitor.osc_window, 0U);
    REJECT(ECU_CFG_MONITOR_OSC_WINDOW, monitor.osc_window, 65U);
    ACCEPT(monitor.osc_window, 64U);
    REJECT(ECU_CFG_MONITOR_OSC_SHIFT, monitor.osc_shift, 0U);
    REJECT(ECU_CFG_MONITOR_OSC_SHIFT, monitor.osc_shift, 11U);
    ACCEPT(monitor.osc_shift, 10U);
    REJECT(ECU_CFG_MONITOR_OSC_MAX_LEVEL, monitor.osc_max_level, 9U);
    ACCEPT(monitor.osc_max_level, 8U);
    ACCEPT(monitor.osc_max_level, 0U);
    REJECT(ECU_CFG_OPEN_LOOP_OL_GAIN_MV_PER_N, open_loop.ol_gain_mv_per_n, -1);
    REJECT(ECU_CFG_OPEN_LOOP_OL_PISTON_MV_PER_VCOUNT, open_loop.ol_piston_mv_per_vcount, (1 << 24) + 1);
    REJECT(ECU_CFG_SUPERVISOR_QUAL_US, supervisor.qual_us, 999U);
    REJECT(ECU_CFG_SUPERVISOR_QUAL_US, supervisor.qual_us, 10000001U);
    REJECT(ECU_CFG_SUPERVISOR_RAMP_MV_PER_STEP, supervisor.ramp_mv_per_step, 0);
    REJECT(ECU_CFG_SUPERVISOR_RAMP_MV_PER_STEP, supervisor.ramp_mv_per_step, 10001);
    REJECT(ECU_CFG_EST_COEFFS, est.m_q26[0][0], INT32_MAX);      /* M row sum beyond 2^31 */
    assert_int_equal(ECU_CFG_GROUP(ECU_CFG_EST_COEFFS), ECU_CFG_GROUP_EST);
    REJECT(ECU_CFG_SENS_THRESHOLDS, sens.rail[2], 0);             /* sens_check's ranges */
    REJECT(ECU_CFG_SENS_THRESHOLDS, sens.stuck_repeats[0], 0U);
    REJECT(ECU_CFG_SENS_THRESHOLDS, sens.bias_limit_q16[1], 0);
    REJECT(ECU_CFG_SENS_THRESHOLDS, sens.drift_periods, 0U);
    ACCEPT(sens.drift_periods, 1U);
    assert_int_equal(ECU_CFG_GROUP(ECU_CFG_SENS_THRESHOLDS), ECU_CFG_GROUP_SENS);
    assert_int_equal(ecu_config_check(NULL), ECU_CFG_NULL);
    {   /* the first field in table order is named, with its group in the high byte */
        ecu_config_t c2 = fw_cfg();
        assert_int_equal(ecu_config_check(&c2), ECU_CFG_OK);
        c2.supervisor.qual_us = 0U;
        c2.monitor.osc_window = 0U;
        assert_int_equal(ecu_config_check(&c2), ECU_CFG_MONITOR_OSC_WINDOW);
        assert_int_equal(ECU_CFG_GROUP(ecu_config_check(&c2)), ECU_CFG_GROUP_MONITOR);
        c2.monitor.osc_window = 8U;
        assert_int_equal(ECU_CFG_GROUP(ecu_config_check(&c2)), ECU_CFG_GROUP_SUPERVISOR);
    }
    /* a rejected config leaves the instance inert */
    ecu_config_t bad = fw_cfg();
    bad.valve.v_max_mv = 0;
    ecu_frame_t tx[2];
    assert_int_equal(ecu_init(&ecu, &bad), ECU_ERR_CONFIG);
    assert_int_equal(ecu_step(&ecu, 0U, tx, 2U), 0);
    ecu_frame_t f = fw_chassis(0U, 0, 0, 0, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_NULL);
}

/* gamma_max * g * (2*phi_hat + T/tau_e) < 2, compared exactly on the configured integers. */
static void test_stability_bound_rejection(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    /* seed design: gamma_max 105.4 N/V, g 15.81 mV/N, phi_hat = 0, tau_e = T: 1.667 * 1 < 2 */
    assert_int_equal(init_with(&c), ECU_OK);
    /* phi_hat = 1 (the integrating-actuator law) with the seed gain: 1.667 * 3 = 5 >= 2 */
    c.tdc.phi_hat = FXP_Q30_ONE;
    assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
    /* phi_hat = 1: literal B_hat = gamma/T with tau_e = T: kappa = 1 -> 3 >= 2, rejected */
    c.tdc.gamma_max_n_per_v = 68 * FXP_Q16_ONE;
    c.tdc.g_mv_per_n = (q16_16_t)((1000.0 / 68.0) * 65536.0);
    assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
    /* B_hat = 2 gamma / T: kappa = 0.5 -> 1.5 < 2, accepted */
    c.tdc.g_mv_per_n = (q16_16_t)((1000.0 / 136.0) * 65536.0);
    assert_int_equal(init_with(&c), ECU_OK);
    /* just at the bound: kappa = 2/3 with tau_e = T is rejected (strict inequality) ... */
    c.tdc.gamma_max_n_per_v = 1000 * FXP_Q16_ONE;
    c.tdc.g_mv_per_n = (2 * FXP_Q16_ONE) / 3 + 1;       /* 0.66667 mV/N -> kappa 0.666672 */
    assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
    c.tdc.g_mv_per_n = (2 * FXP_Q16_ONE) / 3 - 1;       /* ... just inside is accepted */
    assert_int_equal(init_with(&c), ECU_OK);
    /* a slower error dynamics (tau_e = 4T) allows a larger kappa: 0.8 * 2.25 = 1.8 < 2 */
    c.tdc.t_over_tau_e = FXP_Q30_ONE / 4;
    c.tdc.g_mv_per_n = (4 * FXP_Q16_ONE) / 5;
    assert_int_equal(init_with(&c), ECU_OK);
    /* largest gains: rejected, no overflow */
    c.tdc.gamma_max_n_per_v = INT32_MAX;
    c.tdc.g_mv_per_n = 1 << 24;
    assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
}

/* The phi_hat law's bound, one LSB either side: kappa (2 phi_hat + T/tau_e) < 2. */
static void test_stability_bound_phi_hat_edges(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    c.tdc.gamma_max_n_per_v = 1000 * FXP_Q16_ONE;       /* kappa = g [mV/N] */
    /* phi_hat = 0, tau_e = T: kappa < 2. kappa = 1 (B_hat = gamma/T, deadbeat) is accepted */
    c.tdc.phi_hat = 0;
    c.tdc.g_mv_per_n = FXP_Q16_ONE;
    assert_int_equal(init_with(&c), ECU_OK);
    c.tdc.g_mv_per_n = 2 * FXP_Q16_ONE;                 /* kappa = 2 exactly: rejected */
    assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
    c.tdc.g_mv_per_n = 2 * FXP_Q16_ONE - 1;             /* one LSB inside: accepted */
    assert_int_equal(init_with(&c), ECU_OK);
    /* kappa = 1: the bound is phi_hat < 1/2; one Q2.30 LSB either side of it */
    c.tdc.g_mv_per_n = FXP_Q16_ONE;
    c.tdc.phi_hat = FXP_Q30_ONE / 2;
    assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
    c.tdc.phi_hat = FXP_Q30_ONE / 2 - 1;
    assert_int_equal(init_with(&c), ECU_OK);
    /* one g LSB either side with phi_hat = 0.6 (Q30-rounded), tau_e = T: g < 2/2.2 mV/N */
    c.tdc.phi_hat = 644245094;                          /* round(0.6 * 2^30) */
    {
        /* g_crit = 2 * 2^62 * 1000 / (gamma * s), s = 2 phi_hat + 2^30, in Q16 mV/N */
        const uint64_t s = 2U * 644245094U + (uint64_t)FXP_Q30_ONE;
        const unsigned __int128 num = (unsigned __int128)2000U << 62U;
        const unsigned __int128 den = (unsigned __int128)(1000U * 65536U) * s;
        const int32_t g_floor = (int32_t)(num / den);           /* largest g with g*den <= num */
        const bool exact = ((num % den) == 0U);
        c.tdc.g_mv_per_n = g_floor + 1;
        assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
        c.tdc.g_mv_per_n = exact ? (g_floor - 1) : g_floor;
        assert_int_equal(init_with(&c), ECU_OK);
        if (exact) {
            c.tdc.g_mv_per_n = g_floor;
            assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
        }
    }
    /* tau_e = 4T, phi_hat = 0: kappa < 8, LSB either side */
    c.tdc.phi_hat = 0;
    c.tdc.t_over_tau_e = FXP_Q30_ONE / 4;
    c.tdc.g_mv_per_n = 8 * FXP_Q16_ONE;
    assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
    c.tdc.g_mv_per_n = 8 * FXP_Q16_ONE - 1;
    assert_int_equal(init_with(&c), ECU_OK);
    /* largest gain product with phi_hat = 0 and T/tau_e = 1 LSB: kappa ~ 8389, kappa * 2^-30 < 2
     * is (slowly) stable and accepted; the 2^55 * 2^32 product is compared without overflow */
    c.tdc.gamma_max_n_per_v = INT32_MAX;
    c.tdc.g_mv_per_n = 1 << 24;
    c.tdc.t_over_tau_e = 1;
    assert_int_equal(init_with(&c), ECU_OK);
    c.tdc.phi_hat = 1;                                  /* 3 LSB: still 2.4e-5 < 2, accepted */
    assert_int_equal(init_with(&c), ECU_OK);
    c.tdc.phi_hat = FXP_Q30_ONE;
    assert_int_equal(init_with(&c), ECU_ERR_UNSTABLE);
}

/* ecu_init's split 64-bit comparison against a 128-bit reference, pseudo-random configurations
 * concentrated near the bound (and across the whole range). */
static void test_stability_bound_random(void **state)
{
    (void)state;
    ecu_config_t c = fw_cfg();
    uint64_t x = 0x9E3779B97F4A7C15U;
    uint32_t accepted = 0U;
    for (uint32_t i = 0U; i < 100000U; i++) {
        x ^= x << 13U; x ^= x >> 7U; x ^= x << 17U;
        c.tdc.gamma_max_n_per_v = (int32_t)(1U + (uint32_t)(x % (uint64_t)INT32_MAX));
        c.tdc.phi_hat = (int32_t)((x >> 31U) % ((uint64_t)FXP_Q30_ONE + 1U));
        c.tdc.t_over_tau_e = (int32_t)(1U + ((x >> 17U) % (uint64_t)FXP_Q30_ONE));
        const uint64_t s = (2U * (uint64_t)c.tdc.phi_hat) + (uint64_t)c.tdc.t_over_tau_e;
        const unsigned __int128 rhs = (unsigned __int128)2000U << 62U;
        /* g near the critical value for half the cases, anywhere in range for the others */
        unsigned __int128 gcrit = rhs / ((unsigned __int128)(uint32_t)c.tdc.gamma_max_n_per_v * s);
        if (gcrit > (1U << 24U)) { gcrit = 1U << 24U; }
        int64_t g = ((i & 1U) == 0U) ? (int64_t)gcrit + (int64_t)((x >> 5U) % 5U) - 2
                                     : (int64_t)(1U + ((x >> 9U) % (1U << 24U)));
        if (g < 1) { g = 1; }
        if (g > (1 << 24)) { g = 1 << 24; }
        c.tdc.g_mv_per_n = (int32_t)g;
        const unsigned __int128 lhs = (unsigned __int128)((uint64_t)(uint32_t)c.tdc.gamma_max_n_per_v *
                                                           (uint64_t)(uint32_t)c.tdc.g_mv_per_n) * s;
        const ecu_status_t want = (lhs < rhs) ? ECU_OK : ECU_ERR_UNSTABLE;
        assert_int_equal(init_with(&c), want);
        accepted += (want == ECU_OK) ? 1U : 0U;
    }
    assert_true((accepted > 10000U) && (accepted < 90000U));   /* both sides exercised */
}

static void test_step_frames(void **state)
{
    (void)state;
    ecu_frame_t tx[ECU_TX_MAX];
    const int16_t x[4] = { -2000, 0, 0, 0 };
    uint32_t k = 0U;
    for (uint32_t i = 0U; i < 25U; i++) {
        fw_feed(&ecu, k, k * 1000U, x, 0);
        const uint8_t n = ecu_step(&ecu, k * 1000U + 100U, tx, 2U);
        assert_int_equal(n, ((k % 10U) == 0U) ? 2 : 1);
        assert_int_equal(tx[0].id, 0x080);
        assert_int_equal(tx[0].dlc, 7);
        assert_int_equal(tx[0].data[0], ecu_crc8_e2e(0x0080U, &tx[0].data[1], 6U));
        struct suspension_ecu_valve_cmd_t m;
        assert_int_equal(suspension_ecu_valve_cmd_unpack(&m, tx[0].data, 7U), 0);
        assert_int_equal(m.cmd_counter, k & 15U);
        assert_int_equal(m.cmd_sensor_counter, k & 15U);
        assert_int_equal(m.cmd_voltage, ecu_valve_mv(&ecu));
        /* CMD_StrutActive (byte 6 bit 0): bypass closed exactly from the first ACTIVE step
         * (k = 20, after the 20 ms qualification) */
        assert_int_equal(m.cmd_strut_active, (k >= 20U) ? 1U : 0U);
        assert_int_equal(ecu_strut_active(&ecu), k >= 20U);
        assert_int_equal(tx[0].data[6] & 0xFEU, 0U);     /* reserved bits 49..55 sent 0 */
        assert_int_equal(tx[0].data[7], 0U);             /* beyond the DLC: defined */
        if (n == 2U) {
            assert_int_equal(tx[1].id, 0x300);
            assert_int_equal(tx[1].dlc, 8);
            assert_int_equal(tx[1].data[0], ecu_crc8_e2e(0x0300U, &tx[1].data[1], 7U));
        }
        k++;
    }
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    struct suspension_ecu_valve_cmd_t m;
    (void)suspension_ecu_valve_cmd_unpack(&m, tx[0].data, 7U);
    assert_int_equal(m.cmd_force_ref, 236);               /* -K1 * (-0.02 m) = 236.4 N */
    assert_true(m.cmd_voltage > 0);
}

static void test_status_content(void **state)
{
    (void)state;
    ecu_frame_t tx[ECU_TX_MAX];
    struct suspension_ecu_status_t s;
    ecu_can_health_t h = { true, true, 20U };
    ecu_set_can_health(&ecu, &h);
    h.rx_overflow = false;
    ecu_set_can_health(&ecu, &h);                         /* overflow stays latched */
    ecu_frame_t bad = fw_chassis(0U, 0, 0, 0, 0U);
    bad.dlc = 3U;
    (void)ecu_receive(&ecu, &bad, 0U);
    assert_int_equal(ecu_step(&ecu, 100U, tx, 2U), 2);
    assert_int_equal(suspension_ecu_status_unpack(&s, tx[1].data, 8U), 0);
    assert_int_equal(s.st_state, ECU_STATE_INIT);
    assert_int_equal(s.st_loop_mode, ECU_MODE_PASSIVE);
    assert_int_equal(s.st_reject_count, 1);
    assert_int_equal(s.st_fault_count, 0);
    assert_int_equal(s.st_rx_overflow, 1);
    assert_int_equal(s.st_can_error_passive, 1);
    assert_int_equal(s.st_bus_off_count, 7);              /* saturates at the 3-bit field */
    assert_int_equal(s.st_counter, 0);
    assert_int_equal(s.st_flt_dlc, 1);                    /* the flags as their own signals */
    assert_int_equal(s.st_flt_chs_timeout, 1);
    assert_int_equal(s.st_flt_crc, 0);
    assert_int_equal(s.st_flt_bus_off, 1);                /* 0 -> 20 bus-offs: a new one */
    assert_int_equal(suspension_ecu_status_flags_get(&s), ECU_FAULT_DLC | ECU_FAULT_CHS_TIMEOUT |
                     ECU_FAULT_ACT_TIMEOUT | ECU_FAULT_BUS_OFF);
    /* flags are latched per window and restart after being reported */
    assert_int_equal(ecu_fault_flags(&ecu), 0);
    h.error_passive = false;                              /* a healthy controller qualifies */
    ecu_set_can_health(&ecu, &h);
    uint32_t k = 1U;
    const int16_t x[4] = { 0, 0, 0, 0 };
    (void)fw_run(&ecu, &k, 39U, x, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    ecu_frame_t c = fw_chassis((uint8_t)(k & 15U), 0, 0, 0, 0U);
    ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
    (void)ecu_receive(&ecu, &c, k * 1000U);
    (void)ecu_receive(&ecu, &a, k * 1000U);
    assert_int_equal(ecu_step(&ecu, k * 1000U + 100U, tx, 2U), 2);   /* step 40 */
    (void)suspension_ecu_status_unpack(&s, tx[1].data, 8U);
    assert_int_equal(s.st_state, ECU_STATE_ACTIVE);
    assert_int_equal(s.st_loop_mode, ECU_MODE_TDC);
    assert_int_equal(s.st_rx_overflow, 0);
    assert_int_equal(s.st_counter, 4);
}

static void test_tx_capacity_and_late_step(void **state)
{
    (void)state;
    ecu_frame_t tx[ECU_TX_MAX];
    assert_int_equal(ecu_step(&ecu, 0U, NULL, 2U), 0);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_TX_CAP) != 0U);
    assert_int_equal(ecu_step(&ecu, 1000U, tx, 0U), 0);
    assert_int_equal(ecu_step(&ecu, 2000U, tx, 1U), 1);   /* no status due: fits */
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_STEP_LATE) == 0U);
    assert_int_equal(ecu_step(&ecu, 3501U, tx, 1U), 1);   /* 1.501 ms later: late */
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_STEP_LATE) != 0U);
    for (uint32_t i = 0U; i < 6U; i++) {
        (void)ecu_step(&ecu, 4000U + i * 1000U, tx, 1U);
    }
    /* step 10 wants the status but only one slot: ValveCmd wins, TX_CAP latched */
    assert_int_equal(ecu_step(&ecu, 10000U, tx, 1U), 1);
    assert_int_equal(tx[0].id, 0x080);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_TX_CAP) != 0U);
}

/* Issue 14: "the core flags late steps, never early ones: a host test stepped it at 5 kHz without
 * a flag". Early steps are flagged like late ones; a step at the previous step's time is a
 * clock fault. */
static void test_early_and_repeated_steps(void **state)
{
    (void)state;
    ecu_frame_t tx[ECU_TX_MAX];
    (void)ecu_step(&ecu, 1000U, tx, 2U);
    (void)ecu_step(&ecu, 1500U, tx, 2U);                  /* exactly half a period: not early */
    assert_int_equal(ecu_fault_flags(&ecu) & (ECU_FAULT_STEP_EARLY | ECU_FAULT_CLOCK_BACK), 0U);
    for (uint32_t i = 1U; i <= 5U; i++) {
        (void)ecu_step(&ecu, 1500U + (i * 200U), tx, 2U);  /* 5 kHz */
    }
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_STEP_EARLY) != 0U);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_CLOCK_BACK) == 0U);
    (void)ecu_step(&ecu, 2500U, tx, 2U);                  /* same time again */
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_CLOCK_BACK) != 0U);
}

/* ecu_clock_fault (a port's RIG_Tick went back): the rows are forgotten, ACTIVE ends at the next
 * step, ST_FltTickBack reported; NULL and unconfigured instances are ignored. */
static void test_port_clock_fault(void **state)
{
    (void)state;
    const int16_t x[4] = { 0, 0, 0, 0 };
    uint32_t k = 0U;
    (void)fw_run(&ecu, &k, 30U, x, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    fw_feed(&ecu, k, k * 1000U, x, 0);
    ecu_clock_fault(&ecu);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_TICK_BACK) != 0U);
    (void)fw_step_checked(&ecu, (k * 1000U) + 100U);
    assert_int_not_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);   /* u was 0 V: FAILSAFE at once */
    ecu_clock_fault(NULL);
    static ecu_t unconfigured;
    ecu_clock_fault(&unconfigured);
    assert_int_equal(unconfigured.fault_flags, 0U);
}

/* CAN health feeds the supervisor: a new bus-off event leaves ACTIVE at that step with
 * ST_FltBusOff (every row forgotten, the qualification starts again from fresh frames); an
 * unchanged bus-off count does nothing; error passive blocks qualification but does not end
 * ACTIVE. */
static void test_can_health_feeds_the_supervisor(void **state)
{
    (void)state;
    const int16_t x[4] = { 0, 0, 0, 0 };
    uint32_t k = 0U;
    ecu_can_health_t h = { false, false, 0U };
    (void)fw_run(&ecu, &k, 30U, x, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    ecu_set_can_health(&ecu, &h);                              /* same count: nothing */
    (void)fw_run(&ecu, &k, 1U, x, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_int_equal(ecu_fault_flags(&ecu) & ECU_FAULT_BUS_OFF, 0U);
    h.bus_off_count = 1U;                                       /* the controller went bus-off */
    fw_feed(&ecu, k, k * 1000U, x, 0);
    ecu_set_can_health(&ecu, &h);
    (void)fw_step_checked(&ecu, (k * 1000U) + 100U);
    k++;
    assert_int_not_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_BUS_OFF) != 0U);
    /* fresh frames again: ACTIVE after the qualification time (20 ms) and not before */
    (void)fw_run(&ecu, &k, 20U, x, 0);
    assert_int_not_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    (void)fw_run(&ecu, &k, 3U, x, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    /* error passive: an ACTIVE ECU stays active ... */
    h.error_passive = true;
    ecu_set_can_health(&ecu, &h);
    (void)fw_run(&ecu, &k, 50U, x, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    /* ... but after a loss of input it does not qualify while the controller is error passive */
    k += 10U;                                                   /* 10 periods without frames */
    (void)fw_step_checked(&ecu, k * 1000U + 100U);
    assert_int_not_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    (void)fw_run(&ecu, &k, 100U, x, 0);
    assert_int_not_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    h.error_passive = false;
    ecu_set_can_health(&ecu, &h);
    (void)fw_run(&ecu, &k, 23U, x, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
}

/* The step's estimate: x_hat from the readings the rows hold (the pass-through estimator of
 * fw_test.h: x1 = 8 travel, x2 = body, x4 = 4 wheel) and the force Ap (pA - pB), whole N. */
static void test_step_estimates_from_the_readings(void **state)
{
    (void)state;
    ecu_frame_t c = fw_chassis(0U, 123, -45, -67, 0U);
    ecu_frame_t a = fw_actuator(0U, 2100U, 2000U, 0U);
    assert_int_equal(ecu_receive(&ecu, &c, 0U), ECU_RX_ACCEPTED);
    assert_int_equal(ecu_receive(&ecu, &a, 0U), ECU_RX_ACCEPTED);
    (void)fw_step_checked(&ecu, 100U);
    assert_int_equal(ecu.x_counts[0], -67 * FW_X1_PER_TRAVEL);
    assert_int_equal(ecu.x_counts[1], 123);
    assert_int_equal(ecu.x_counts[2], 0);
    assert_int_equal(ecu.x_counts[3], -45 * FW_X4_PER_WHEEL);
    assert_int_equal(ecu.f_counts, 100 * FW_N_PER_DP);
}

/* Force zero: over the first sched_settle estimator steps the pressure difference is learnt
 * (the first step takes it, a constant stays exact) and the estimator and the law get F less it;
 * then a change of the pressures passes in full; an estimator restart (the rows timing out)
 * learns afresh; zero_shift = 0 leaves F alone. */
static void test_force_zero(void **state)
{
    (void)state;
    ecu_config_t c = fw_sched_cfg();
    c.sched.sched_settle = 20U;
    c.sched.sched_zero_shift = 4U;
    static ecu_t e;
    assert_int_equal(ecu_init(&e, &c), ECU_OK);
    uint32_t seq = 0U;
    bool restarted = false;
    for (uint32_t k = 0U; k < 100U; k++) {
        /* 2100 - 2000 counts to k = 29, then 2150 - 2000; no frames on 60..69 */
        const uint16_t pa = (k < 30U) ? 2100U : 2150U;
        if ((k < 60U) || (k >= 70U)) {
            ecu_frame_t fc = fw_chassis((uint8_t)(seq & 15U), 0, 0, 0, 0U);
            ecu_frame_t fa = fw_actuator((uint8_t)(seq & 15U), pa, 2000U, 0U);
            seq++;
            assert_int_equal(ecu_receive(&e, &fc, k * 1000U), ECU_RX_ACCEPTED);
            assert_int_equal(ecu_receive(&e, &fa, k * 1000U), ECU_RX_ACCEPTED);
        }
        (void)ecu_step(&e, (k * 1000U) + 100U, NULL, 0U);
        if (k < 30U) {
            assert_int_equal(e.f_counts, 0);
        } else if (k < 60U) {
            assert_int_equal(e.f_counts, 50 * FW_N_PER_DP);     /* the change, in full */
        } else if (!e.est.started) {
            restarted = true;                                   /* the rows timed out */
            assert_true(e.f_zero_age == 0U);
        } else {
            /* held readings until the timeout, then learnt afresh at 2150 */
            assert_int_equal(e.f_counts, restarted ? 0 : (50 * FW_N_PER_DP));
        }
    }
    assert_true(restarted);
    c.sched.sched_zero_shift = 0U;
    assert_int_equal(ecu_init(&e, &c), ECU_OK);
    ecu_frame_t fc = fw_chassis(0U, 0, 0, 0, 0U);
    ecu_frame_t fa = fw_actuator(0U, 2100U, 2000U, 0U);
    assert_int_equal(ecu_receive(&e, &fc, 0U), ECU_RX_ACCEPTED);
    assert_int_equal(ecu_receive(&e, &fa, 0U), ECU_RX_ACCEPTED);
    (void)ecu_step(&e, 100U, NULL, 0U);
    assert_int_equal(e.f_counts, 100 * FW_N_PER_DP);
}

/* With the generated estimator (est_config.h, the seed design) the step's x_hat and force are
 * those of est_step run alone on the same readings, step for step, bit for bit; a step with
 * invalid inputs restarts the filter (its next step equals a fresh one's). */
static void test_step_estimate_is_est_step(void **state)
{
    (void)state;
    static const est_config_t est_cfg = EST_CONFIG_INIT;
    ecu_config_t c = fw_cfg();
    c.est = est_cfg;
    static ecu_t e;
    assert_int_equal(ecu_init(&e, &c), ECU_OK);
    est_state_t ref;
    assert_int_equal(est_init(&est_cfg, &ref), EST_OK);
    int16_t x_ref[EST_NX];
    uint32_t seq = 0U;
    uint32_t restarts = 0U;
    est_meas_t y = { 0, 0, 0 };
    uint16_t pa = 0U;
    uint16_t pb = 0U;
    for (uint32_t k = 0U; k < 400U; k++) {
        /* steps 200..209 get no frames: the rows time out, the inputs turn invalid */
        if ((k < 200U) || (k >= 210U)) {
            y.body_accel = (int16_t)((((int32_t)k * 37) % 4000) - 2000);
            y.wheel_accel = (int16_t)((((int32_t)k * 11) % 1000) - 500);
            y.travel = (int16_t)((((int32_t)k * 7) % 1200) - 600);
            pa = (uint16_t)(1000U + ((k * 13U) % 2000U));
            pb = (uint16_t)(3000U - ((k * 5U) % 2000U));
            ecu_frame_t fc = fw_chassis((uint8_t)(seq & 15U), y.body_accel, y.wheel_accel, y.travel, 0U);
            ecu_frame_t fa = fw_actuator((uint8_t)(seq & 15U), pa, pb, 0U);
            seq++;
            assert_int_equal(ecu_receive(&e, &fc, k * 1000U), ECU_RX_ACCEPTED);
            assert_int_equal(ecu_receive(&e, &fa, k * 1000U), ECU_RX_ACCEPTED);
        }
        (void)ecu_step(&e, (k * 1000U) + 100U, NULL, 0U);
        if (e.est.started) {
            /* valid inputs: the step ran est_step on the newest readings (held through a gap
             * shorter than the timeout) */
            const q16_16_t f = est_force_n(&est_cfg, pa, pb);
            (void)est_step(&est_cfg, &ref, &y, f, f, x_ref);
            for (uint8_t i = 0U; i < EST_NX; i++) {
                assert_int_equal(e.x_counts[i], x_ref[i]);
            }
            assert_int_equal(e.f_counts, fxp_q16_to_i16(f));
        } else {
            assert_int_equal(est_init(&est_cfg, &ref), EST_OK);
            for (uint8_t i = 0U; i < EST_NZ; i++) {
                assert_int_equal(e.est.z[i], 0);
            }
            restarts++;
        }
    }
    assert_true(restarts > 0U);
    assert_int_equal(ecu_state(&e), ECU_STATE_ACTIVE);
}

/* Issue 14: every input fault the step sees restarts the oscillation monitor's clean age (its
 * verdicts within a memory after it are provisional, test_ctl.c): a lost sample (counter gap), a
 * rejected frame of a row (bad CRC) and a frame-rate event (the actuator row 3 frames behind);
 * clean steps count it up, and an ignored ID is no input fault. */
static void test_input_faults_make_the_monitor_provisional(void **state)
{
    (void)state;
    const int16_t x[4] = { 0, 0, 0, 0 };
    uint32_t k = 0U;
    (void)fw_run(&ecu, &k, 30U, x, 0);
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_int_equal(ecu.tdc.clean_age, UINT16_MAX);   /* clean since init (saturated) */
    /* an ignored ID (default-deny, not counted) */
    ecu_frame_t other = fw_chassis((uint8_t)(k & 15U), 0, 0, 0, 0U);
    other.id = 0x050U;
    assert_int_equal(ecu_receive(&ecu, &other, k * 1000U), ECU_RX_IGNORED);
    (void)fw_run(&ecu, &k, 1U, x, 0);
    assert_int_equal(ecu.tdc.clean_age, UINT16_MAX);
    /* a lost sample: counter k skipped */
    k++;
    (void)fw_run(&ecu, &k, 1U, x, 0);
    assert_int_equal(ecu.tdc.clean_age, 1U);    /* the fault's own period counts 1 */
    (void)fw_run(&ecu, &k, 2U, x, 0);
    assert_int_equal(ecu.tdc.clean_age, 3U);
    /* a rejected frame of a row: bad CRC */
    ecu_frame_t bad = fw_chassis((uint8_t)(k & 15U), 0, 0, 0, 0U);
    bad.data[0] ^= 0xFFU;
    assert_int_equal(ecu_receive(&ecu, &bad, k * 1000U), ECU_RX_BAD_CRC);
    (void)fw_run(&ecu, &k, 1U, x, 0);
    assert_int_equal(ecu.tdc.clean_age, 1U);
    (void)fw_run(&ecu, &k, 5U, x, 0);
    assert_int_equal(ecu.tdc.clean_age, 6U);
    /* a frame-rate event: the actuator row sends nothing for 3 steps (held, under its timeout
     * of 3.5 ms), the bucket of +/-2 overflows on the third */
    for (uint32_t i = 0U; i < 3U; i++) {
        ecu_frame_t c = fw_chassis_x((uint8_t)(k & 15U), x, 0U);
        assert_int_equal(ecu_receive(&ecu, &c, k * 1000U), ECU_RX_ACCEPTED);
        (void)fw_step_checked(&ecu, (k * 1000U) + 100U);
        k++;
    }
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_int_equal(ecu.tdc.clean_age, 1U);
}

/* ---- the sensor monitor in the step (sens.h, with the generated thresholds of sens_config.h) ---- */
static const sens_config_t sens_gen = SENS_CONFIG_INIT;

/* Readings that move every step (a healthy part's noise), the body / wheel / travel channel held
 * at hold[ch] when hold_on[ch] (hold_on of a pressure channel: that transducer held at hold[ch]);
 * the pressures of a symmetric valve, their sum at the supply (sens_gen.psum_lo..psum_hi), moving by one
 * count. */
typedef struct {
    bool hold_on[SENS_NCH];
    int16_t hold[SENS_NCH];
} sens_feed_t;

/* The healthy pressures of step k: pA about half the supply, moving by one count, pB the rest of it. */
static ecu_frame_t sens_actuator(uint32_t k)
{
    const uint16_t psum = (uint16_t)((sens_gen.psum_lo + sens_gen.psum_hi) / 2);
    const uint16_t pa = (uint16_t)((psum / 2U) + (k % 2U));
    return fw_actuator((uint8_t)(k & 15U), pa, (uint16_t)(psum - pa), 0U);
}

static void sens_feed(ecu_t *e, uint32_t k, const sens_feed_t *f)
{
    const int16_t wiggle = ((k % 2U) == 0U) ? 3 : -3;
    const int16_t body = f->hold_on[SENS_CH_BODY] ? f->hold[SENS_CH_BODY] : (int16_t)(100 + wiggle);
    const int16_t wheel = f->hold_on[SENS_CH_WHEEL] ? f->hold[SENS_CH_WHEEL] : (int16_t)(-20 + wiggle);
    const int16_t travel = f->hold_on[SENS_CH_TRAVEL] ? f->hold[SENS_CH_TRAVEL] : (int16_t)(8 - wiggle);
    ecu_frame_t c = fw_chassis((uint8_t)(k & 15U), body, wheel, travel, 0U);
    ecu_frame_t a = sens_actuator(k);
    if (f->hold_on[SENS_CH_PRESS_A] || f->hold_on[SENS_CH_PRESS_B]) {
        struct suspension_plant_actuator_t m;
        assert_int_equal(suspension_plant_actuator_unpack(&m, a.data, SUSPENSION_PLANT_ACTUATOR_LENGTH), 0);
        a = fw_actuator((uint8_t)(k & 15U), f->hold_on[SENS_CH_PRESS_A] ? (uint16_t)f->hold[SENS_CH_PRESS_A] : m.act_pressure_a,
                        f->hold_on[SENS_CH_PRESS_B] ? (uint16_t)f->hold[SENS_CH_PRESS_B] : m.act_pressure_b, 0U);
    }
    assert_int_equal(ecu_receive(e, &c, k * 1000U), ECU_RX_ACCEPTED);
    assert_int_equal(ecu_receive(e, &a, k * 1000U), ECU_RX_ACCEPTED);
}

/* ECU_Status of a step that sent one (tx[1]) */
static uint8_t status_sens_mon(const ecu_frame_t tx[ECU_TX_MAX])
{
    struct suspension_ecu_status_t m;
    assert_int_equal(tx[1].id, SUSPENSION_ECU_STATUS_FRAME_ID);
    assert_int_equal(suspension_ecu_status_unpack(&m, tx[1].data, SUSPENSION_ECU_STATUS_LENGTH), 0);
    return m.st_sens_mon;
}

/* The ECU qualified on moving readings (the monitor sees no fault), steps 0..*k-1. */
static void sens_active(ecu_t *e, ecu_config_t *c, uint32_t *k)
{
    *c = fw_cfg();
    c->sens = sens_gen;
    assert_int_equal(ecu_init(e, c), ECU_OK);
    const sens_feed_t moving = { { false, false, false, false, false }, { 0, 0, 0, 0, 0 } };
    for (*k = 0U; *k < 100U; (*k)++) {
        sens_feed(e, *k, &moving);
        (void)fw_step_checked(e, (*k * 1000U) + 100U);
        assert_int_equal(ecu_fault_flags(e) & (ECU_FAULT_CHS_SENSOR | ECU_FAULT_ACT_SENSOR), 0U);
    }
    assert_int_equal(ecu_state(e), ECU_STATE_ACTIVE);
}

/* A body accelerometer frozen at its last reading: the verdict on its stuck_repeats-th repeat
 * (the first frozen reading is the first repeat), on that step the strut passive (DEGRADED),
 * CHS_SENSOR in every window from then on, ST_SensMon STUCK; latched: moving readings again do not
 * bring the ECU back, it ramps to FAILSAFE and stays there. */
static void test_sens_stuck_body_goes_passive_latched(void **state)
{
    (void)state;
    static ecu_t e;
    static ecu_config_t c;
    uint32_t k = 0U;
    sens_active(&e, &c, &k);
    const int16_t last = (int16_t)(100 + ((((k - 1U) % 2U) == 0U) ? 3 : -3));
    const sens_feed_t stuck = { { true, false, false }, { last, 0, 0 } };
    const uint32_t onset = k;
    uint32_t verdict = 0U;
    ecu_frame_t tx[ECU_TX_MAX];
    for (; k < onset + 200U; k++) {
        sens_feed(&e, k, &stuck);
        const uint8_t n = ecu_step(&e, (k * 1000U) + 100U, tx, (uint8_t)ECU_TX_MAX);
        if ((verdict == 0U) && (ecu_state(&e) != (uint8_t)ECU_STATE_ACTIVE)) {
            verdict = k;
            assert_int_equal(ecu_state(&e), ECU_STATE_DEGRADED);
            assert_false(ecu_strut_active(&e));
        }
        if ((verdict != 0U) && (n == 2U)) {           /* the window's flags went out in ECU_Status */
            struct suspension_ecu_status_t m;
            (void)suspension_ecu_status_unpack(&m, tx[1].data, SUSPENSION_ECU_STATUS_LENGTH);
            assert_int_equal(m.st_flt_chs_sensor, 1U);
            assert_int_equal(m.st_flt_act_sensor, 0U);
            assert_int_equal(status_sens_mon(tx), SUSPENSION_ECU_STATUS_ST_SENS_MON_STUCK_CHOICE);
        } else if (verdict != 0U) {
            assert_true((ecu_fault_flags(&e) & ECU_FAULT_CHS_SENSOR) != 0U);
            assert_int_equal(ecu_fault_flags(&e) & ECU_FAULT_ACT_SENSOR, 0U);
        } else if (n == 2U) {
            assert_int_equal(status_sens_mon(tx), SUSPENSION_ECU_STATUS_ST_SENS_MON_NONE_CHOICE);
        }
    }
    assert_int_equal(verdict, onset + sens_gen.stuck_repeats[SENS_CH_BODY] - 1U);
    const sens_feed_t moving = { { false, false, false, false, false }, { 0, 0, 0, 0, 0 } };
    for (uint32_t i = 0U; i < 200U; i++, k++) {
        sens_feed(&e, k, &moving);
        (void)fw_step_checked(&e, (k * 1000U) + 100U);
        assert_true(ecu_state(&e) != (uint8_t)ECU_STATE_ACTIVE);
    }
    assert_int_equal(ecu_state(&e), ECU_STATE_FAILSAFE);
    assert_int_equal(ecu_valve_mv(&e), 0);
}

/* One actuator-side channel fed by f from an ACTIVE ECU: the verdict on step onset + after (the
 * first faulty reading is a change), ACT_SENSOR and never CHS_SENSOR in every status from then on,
 * ST_SensMon `reason`, the mask the channel's bit (or `mask`), the flag held without frames. */
static void sens_act_verdict(const sens_feed_t *f, uint32_t after, uint8_t reason_want, uint8_t mask_want)
{
    static ecu_t e;
    static ecu_config_t c;
    uint32_t k = 0U;
    sens_active(&e, &c, &k);
    const uint32_t onset = k;
    uint32_t verdict = 0U;
    ecu_frame_t tx[ECU_TX_MAX];
    uint8_t reason = 0U;
    for (; k < onset + 100U; k++) {
        sens_feed(&e, k, f);
        const uint8_t n = ecu_step(&e, (k * 1000U) + 100U, tx, (uint8_t)ECU_TX_MAX);
        if ((verdict == 0U) && (ecu_state(&e) != (uint8_t)ECU_STATE_ACTIVE)) {
            verdict = k;
        }
        if ((verdict != 0U) && (n == 2U)) {
            struct suspension_ecu_status_t m;
            (void)suspension_ecu_status_unpack(&m, tx[1].data, SUSPENSION_ECU_STATUS_LENGTH);
            assert_int_equal(m.st_flt_act_sensor, 1U);
            assert_int_equal(m.st_flt_chs_sensor, 0U);
            reason = status_sens_mon(tx);
        }
    }
    assert_int_equal(verdict, onset + after);
    assert_int_equal(reason, reason_want);
    assert_int_equal(e.sens_mask, mask_want);
    (void)ecu_step(&e, (k * 1000U) + 100U, NULL, 0U);                   /* no frame: flag held */
    assert_true((ecu_fault_flags(&e) & ECU_FAULT_ACT_SENSOR) != 0U);
    assert_int_equal(ecu_fault_flags(&e) & ECU_FAULT_CHS_SENSOR, 0U);
}

/* A wheel accelerometer at its low rail: saturated after sat_repeats repeats, ACT_SENSOR,
 * ST_SensMon SATURATED. */
static void test_sens_saturated_wheel_sets_act_sensor(void **state)
{
    (void)state;
    const sens_feed_t rail = { { false, true, false }, { 0, (int16_t)(-sens_gen.rail[SENS_CH_WHEEL]), 0 } };
    sens_act_verdict(&rail, sens_gen.sat_repeats[SENS_CH_WHEEL], SUSPENSION_ECU_STATUS_ST_SENS_MON_SATURATED_CHOICE,
                     (uint8_t)(1U << SENS_CH_WHEEL));
}

/* A chamber A transducer dropped out (reads 0, its low rail): saturated after its sat_repeats,
 * ACT_SENSOR (the pressures come with PLANT_Actuator), ST_SensMon SATURATED. */
static void test_sens_pressure_dropout_sets_act_sensor(void **state)
{
    (void)state;
    const sens_feed_t drop = { { false, false, false, true, false }, { 0, 0, 0, 0, 0 } };
    sens_act_verdict(&drop, sens_gen.sat_repeats[SENS_CH_PRESS_A], SUSPENSION_ECU_STATUS_ST_SENS_MON_SATURATED_CHOICE,
                     (uint8_t)(1U << SENS_CH_PRESS_A));
}

/* A chamber B transducer frozen off its rails (its sum with A within the supply's limit): stuck
 * after its stuck_repeats, ACT_SENSOR, ST_SensMon STUCK. */
static void test_sens_pressure_stuck_sets_act_sensor(void **state)
{
    (void)state;
    const int32_t psum = (sens_gen.psum_lo + sens_gen.psum_hi) / 2;
    const sens_feed_t frozen = { { false, false, false, false, true }, { 0, 0, 0, 0, (int16_t)(psum - (psum / 2) - 2) } };
    sens_act_verdict(&frozen, sens_gen.stuck_repeats[SENS_CH_PRESS_B], SUSPENSION_ECU_STATUS_ST_SENS_MON_STUCK_CHOICE,
                     (uint8_t)(1U << SENS_CH_PRESS_B));
}

/* A step without a new chassis frame does not run the monitor: the reading the ECU holds over a
 * lost frame is no repeat of the part's. One chassis frame in four lost (a tolerated counter
 * gap), the travel sensor frozen: the verdict after stuck_repeats fresh frames, not steps. */
static void test_sens_counts_fresh_frames_only(void **state);

/* Every second PLANT_Actuator frame lost for 2 x stuck_repeats steps (tolerated by the row's
 * checks), the fresh ones with the same pressures: stuck_repeats fresh readings, one repeat short
 * of the verdict; counted per step (the held ones too) they would be 2 x stuck_repeats - 1
 * repeats. No verdict, ACTIVE. */
static void test_sens_pressures_count_fresh_actuator_frames_only(void **state)
{
    (void)state;
    static ecu_t e;
    static ecu_config_t c;
    uint32_t k = 0U;
    sens_active(&e, &c, &k);
    const uint16_t psum = (uint16_t)((sens_gen.psum_lo + sens_gen.psum_hi) / 2);
    const uint32_t onset = k + (k % 2U);
    for (; k < onset + (2U * sens_gen.stuck_repeats[SENS_CH_PRESS_A]); k++) {
        const int16_t wiggle = ((k % 2U) == 0U) ? 3 : -3;
        ecu_frame_t fc = fw_chassis((uint8_t)(k & 15U), (int16_t)(100 + wiggle), (int16_t)(-20 + wiggle),
                                    (int16_t)(8 - wiggle), 0U);
        assert_int_equal(ecu_receive(&e, &fc, k * 1000U), ECU_RX_ACCEPTED);
        if ((k < onset) || ((k % 2U) == 0U)) {
            ecu_frame_t fa = (k < onset) ? sens_actuator(k)
                                         : fw_actuator((uint8_t)(k & 15U), (uint16_t)(psum / 2U),
                                                       (uint16_t)(psum - (psum / 2U)), 0U);
            assert_int_equal(ecu_receive(&e, &fa, k * 1000U), ECU_RX_ACCEPTED);
        }
        (void)ecu_step(&e, (k * 1000U) + 100U, NULL, 0U);
        assert_int_equal(e.sens_mask, 0U);
    }
    assert_int_equal(e.sens.repeats[SENS_CH_PRESS_A], sens_gen.stuck_repeats[SENS_CH_PRESS_A] - 1U);
    assert_int_equal(ecu_state(&e), ECU_STATE_ACTIVE);
}

static void test_sens_counts_fresh_frames_only(void **state)
{
    (void)state;
    static ecu_t e;
    static ecu_config_t c;
    uint32_t k = 0U;
    sens_active(&e, &c, &k);
    const int16_t last = (int16_t)(8 - ((((k - 1U) % 2U) == 0U) ? 3 : -3));
    const uint32_t onset = k;
    uint32_t fresh = 0U;
    uint32_t fresh_at_verdict = 0U;
    for (; k < onset + 100U; k++) {
        const int16_t wiggle = ((k % 2U) == 0U) ? 3 : -3;
        if ((k % 4U) != 3U) {
            ecu_frame_t fc = fw_chassis((uint8_t)(k & 15U), (int16_t)(100 + wiggle), (int16_t)(-20 + wiggle), last, 0U);
            assert_int_equal(ecu_receive(&e, &fc, k * 1000U), ECU_RX_ACCEPTED);
            fresh++;
        }
        ecu_frame_t fa = sens_actuator(k);
        assert_int_equal(ecu_receive(&e, &fa, k * 1000U), ECU_RX_ACCEPTED);
        (void)ecu_step(&e, (k * 1000U) + 100U, NULL, 0U);
        if ((fresh_at_verdict == 0U) && (e.sens_mask != 0U)) {
            fresh_at_verdict = fresh;
            assert_true((ecu_fault_flags(&e) & ECU_FAULT_CHS_SENSOR) != 0U);
        }
    }
    assert_int_equal(fresh_at_verdict, sens_gen.stuck_repeats[SENS_CH_TRAVEL]);
    assert_int_equal(e.sens_mask, 1U << SENS_CH_TRAVEL);
    assert_int_equal(e.sens.why[SENS_CH_TRAVEL], SENS_WHY_STUCK);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_null_args, setup),
        cmocka_unit_test_setup(test_input_faults_make_the_monitor_provisional, setup),
        cmocka_unit_test_setup(test_strut_passive_by_default, setup),
        cmocka_unit_test_setup(test_config_ranges, setup),
        cmocka_unit_test_setup(test_stability_bound_rejection, setup),
        cmocka_unit_test_setup(test_stability_bound_phi_hat_edges, setup),
        cmocka_unit_test_setup(test_stability_bound_random, setup),
        cmocka_unit_test_setup(test_step_frames, setup),
        cmocka_unit_test_setup(test_status_content, setup),
        cmocka_unit_test_setup(test_tx_capacity_and_late_step, setup),
        cmocka_unit_test_setup(test_early_and_repeated_steps, setup),
        cmocka_unit_test_setup(test_port_clock_fault, setup),
        cmocka_unit_test_setup(test_can_health_feeds_the_supervisor, setup),
        cmocka_unit_test_setup(test_step_estimates_from_the_readings, setup),
        cmocka_unit_test_setup(test_step_estimate_is_est_step, setup),
        cmocka_unit_test_setup(test_sens_stuck_body_goes_passive_latched, setup),
        cmocka_unit_test_setup(test_sens_saturated_wheel_sets_act_sensor, setup),
        cmocka_unit_test_setup(test_sens_pressure_dropout_sets_act_sensor, setup),
        cmocka_unit_test_setup(test_sens_pressure_stuck_sets_act_sensor, setup),
        cmocka_unit_test_setup(test_sens_counts_fresh_frames_only, setup),
        cmocka_unit_test_setup(test_sens_pressures_count_fresh_actuator_frames_only, setup),
        cmocka_unit_test_setup(test_force_zero, setup),
    };
    return cmocka_run_group_tests_name("ecu", tests, NULL, NULL);
}
