/* fw_test.h - shared helpers for the cmocka suites of firmware/core (test code: stdio ok). */
#ifndef FW_TEST_H
#define FW_TEST_H

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <string.h>
#include <cmocka.h>

#include "ecu.h"
#include "crc8.h"
#include "ctl.h"
#include "suspension.h"
#include "mac.h"

/*
 * A pass-through state estimator for the suites of the supervisor, the receive path and the force
 * loop: with Phi - I = -I and no force input the prior is 0 every step, C = D = H = 0, no de-lag,
 * so x_hat = M y: x1 = FW_X1_PER_TRAVEL x travel, x2 = body_accel, x4 = FW_X4_PER_WHEEL x
 * wheel_accel (x3 stays 0), and the force is FW_N_PER_DP N per count of pA - pB. fw_feed() turns a
 * wanted x and force into such readings. The real estimator (est.c, the generated gains) is
 * tested in test_est.c, through ecu_step in test_ecu.c and on the golden vectors.
 */
#define FW_X1_PER_TRAVEL (8)
#define FW_X4_PER_WHEEL  (4)
#define FW_N_PER_DP      (8)
#define FW_P_MID         (2048)       /* pressure counts at F = 0: pA = pB = half the range */
#define FW_Q26_ONE       (67108864)

static inline est_config_t fw_est_cfg(void)
{
    est_config_t e;
    memset(&e, 0, sizeof e);
    for (uint8_t i = 0U; i < EST_NX; i++) {
        e.phi_q30[i][i] = -FXP_Q30_ONE;
    }
    e.m_q26[0][2] = FW_X1_PER_TRAVEL * FW_Q26_ONE;
    e.m_q26[1][0] = FW_Q26_ONE;
    e.m_q26[3][1] = FW_X4_PER_WHEEL * FW_Q26_ONE;
    e.ap_lsb_q16 = FW_N_PER_DP * FXP_Q16_ONE;
    return e;
}

/* A sensor monitor that the hand-made scenarios (readings held constant for many steps, fw_feed)
 * never trip: the largest repeat counts and bias limits of its ranges (65.5 s of one reading). The
 * generated thresholds are tested in test_ecu.c (monitor tests) and test_sens.c. */
static inline sens_config_t fw_sens_cfg(void)
{
    sens_config_t m;
    for (uint8_t i = 0U; i < SENS_NCH; i++) {
        m.rail[i] = INT16_MAX;
        m.rail_lo[i] = INT16_MIN;
        m.stuck_repeats[i] = UINT16_MAX;
        m.sat_repeats[i] = UINT16_MAX;
    }
    for (uint8_t i = 0U; i < SENS_NBIAS; i++) {
        m.bias_limit_q16[i] = INT32_MAX;
    }
    m.psum_lo = 0;                   /* any pressure sum */
    m.psum_hi = INT32_MAX;
    m.psum_dev_q = INT32_MAX;
    m.psum_learn_log2 = 0U;
    m.drift_periods = UINT16_MAX;
    return m;
}

/* Seed-like configuration (values of plant_sim.control.design for 'seed', rounded; force loop with the
 * phi_hat law: phi_hat = 0, g and cT for B_hat = 1.2 * gamma_max * (2*0 + 1)/(2T)); the
 * pass-through estimator above. */
static inline ecu_config_t fw_cfg(void)
{
    ecu_config_t c = {
        .lqr = {
            .k_n_per_count = { 126914191, 260361921, -50726650, 155680302 },
            .k_frac = 30U,
            .force_limit_n = 684 * FXP_Q16_ONE,
        },
        .valve = { .v_max_mv = 10000, .mode = (uint8_t)ECU_MODE_TDC },
        .tdc = {
            .t_over_tau_m = FXP_Q30_ONE,
            .t_over_tau_e = FXP_Q30_ONE,
            .g_mv_per_n = 1036337,
            .ct_n_per_vcount = 7060,
            .gamma_max_n_per_v = 6907291,
            .phi_hat = 0,
            .piston_lead = 0,                          /* plain difference (test_ctl: the lead) */
        },
        .monitor = {
            .osc_du_thr_mv = 200 * FXP_Q16_ONE,
            .osc_trip = 429496730,                     /* 0.4 */
            .osc_swing_mv = 8000 * FXP_Q16_ONE,        /* 0.8 v_max */
            .osc_window = 8U,
            .osc_shift = 5U,
            .osc_max_level = 6U,
        },
        .open_loop = { .ol_gain_mv_per_n = 957660, .ol_piston_mv_per_vcount = 111641 },
        .supervisor = { .qual_us = 20000U, .ramp_mv_per_step = 200 },
    };
    c.est = fw_est_cfg();
    c.sens = fw_sens_cfg();
    return c;
}

/* Seed-like scheduler: L/(Ap^2 kas) = 7.84e-4 m/s per N = 7.84 vcounts/N, v_cap = 0.587 m/s. */
static inline ecu_config_t fw_sched_cfg(void)
{
    ecu_config_t c = fw_cfg();
    c.sched.sched_enabled = true;
    c.sched.sched_leak_vc_per_n = 513802;                    /* 7.84 vcounts per N */
    c.sched.sched_slow_vc = 5870;                            /* 0.587 m/s */
    c.sched.sched_fast_vc = 9392;                            /* 1.6 x */
    c.sched.sched_shift = 5U;
    c.sched.sched_off_share = 268435456;                     /* 0.25 */
    c.sched.sched_on_share = 107374182;                      /* 0.1 */
    c.sched.sched_dwell = 50U;
    c.sched.sched_step_tc = 8000;                            /* 8 mm of tyre deflection per period */
    c.sched.sched_cue_shift = 5U;                            /* wheel cue ungated (sched_cue_rough 0) */
    return c;
}

/* Sealed PLANT_Chassis frame of the three readings (the parts' counts). */
static inline ecu_frame_t fw_chassis(uint8_t counter, int16_t body_accel, int16_t wheel_accel, int16_t travel,
                                     uint8_t fault)
{
    /* designated: a signal added to the DBC starts at 0 here (and passes its plausibility range) */
    struct suspension_plant_chassis_t m = { .chs_counter = (uint8_t)(counter & 15U), .chs_sensor_fault = fault,
                                            .chs_body_accel = body_accel, .chs_wheel_accel = wheel_accel,
                                            .chs_travel = travel };
    ecu_frame_t f = { SUSPENSION_PLANT_CHASSIS_FRAME_ID, SUSPENSION_PLANT_CHASSIS_LENGTH, { 0U } };
    (void)suspension_plant_chassis_pack(f.data, &m, SUSPENSION_PLANT_CHASSIS_LENGTH);
    f.data[0] = ecu_crc8_e2e((uint16_t)SUSPENSION_PLANT_CHASSIS_FRAME_ID, &f.data[1], SUSPENSION_PLANT_CHASSIS_LENGTH - 1U);
    return f;
}

/* Sealed PLANT_Actuator frame of the two chamber pressure counts. */
static inline ecu_frame_t fw_actuator(uint8_t counter, uint16_t p_a, uint16_t p_b, uint8_t fault)
{
    struct suspension_plant_actuator_t m = { .act_counter = (uint8_t)(counter & 15U), .act_sensor_fault = fault,
                                             .act_pressure_a = p_a, .act_pressure_b = p_b };
    ecu_frame_t f = { SUSPENSION_PLANT_ACTUATOR_FRAME_ID, SUSPENSION_PLANT_ACTUATOR_LENGTH, { 0U } };
    (void)suspension_plant_actuator_pack(f.data, &m, SUSPENSION_PLANT_ACTUATOR_LENGTH);
    f.data[0] = ecu_crc8_e2e((uint16_t)SUSPENSION_PLANT_ACTUATOR_FRAME_ID, &f.data[1], SUSPENSION_PLANT_ACTUATOR_LENGTH - 1U);
    return f;
}

/* The pass-through estimator's readings of state x (x3 = 0, x1 and x4 multiples of their gains). */
static inline ecu_frame_t fw_chassis_x(uint8_t counter, const int16_t x[4], uint8_t fault)
{
    assert_int_equal(x[2], 0);
    assert_int_equal(x[0] % FW_X1_PER_TRAVEL, 0);
    assert_int_equal(x[3] % FW_X4_PER_WHEEL, 0);
    return fw_chassis(counter, x[1], (int16_t)(x[3] / FW_X4_PER_WHEEL), (int16_t)(x[0] / FW_X1_PER_TRAVEL), fault);
}

/* The pressures of force F (whole N, rounded to FW_N_PER_DP): pA - pB = F / FW_N_PER_DP. */
static inline ecu_frame_t fw_actuator_f(uint8_t counter, int32_t force, uint8_t fault)
{
    const int32_t dp = (force >= 0) ? ((force + (FW_N_PER_DP / 2)) / FW_N_PER_DP)
                                    : -((-force + (FW_N_PER_DP / 2)) / FW_N_PER_DP);
    const int32_t half = dp / 2;
    return fw_actuator(counter, (uint16_t)(FW_P_MID + (dp - half)), (uint16_t)(FW_P_MID - half), fault);
}

/* A frame a sender sent joins its running tag, as the aggregated MAC reads it (auth.h): ID low
 * byte, ID high byte, the payload. */
static inline void fw_mac_frame(mac_state_t *m, const ecu_frame_t *f)
{
    const uint8_t id[2] = { (uint8_t)(f->id & 0xFFU), (uint8_t)(f->id >> 8U) };
    mac_update(m, id, 2U);
    mac_update(m, f->data, f->dlc);
}

/* The PLANT_Auth of the window in *m with freshness `fresh` (the rig's node's frame), its tag
 * XOR `flip` (0: genuine, else forged); *m restarts under key for the next window. */
static inline ecu_frame_t fw_plant_auth(mac_state_t *m, const uint8_t key[MAC_KEY_BYTES], uint16_t fresh,
                                        uint32_t flip)
{
    const uint8_t fr[2] = { (uint8_t)(fresh & 0xFFU), (uint8_t)(fresh >> 8U) };
    mac_update(m, fr, 2U);
    struct suspension_plant_auth_t a = { .pau_tag = mac_final(m) ^ flip, .pau_freshness = fresh };
    ecu_frame_t f = { SUSPENSION_PLANT_AUTH_FRAME_ID, SUSPENSION_PLANT_AUTH_LENGTH, { 0U } };
    (void)suspension_plant_auth_pack(f.data, &a, SUSPENSION_PLANT_AUTH_LENGTH);
    mac_init(m, key);
    return f;
}

/* Feed one valid pair of sensor frames with sequence number seq at time t: the pass-through
 * estimator's readings of state x and force F. */
static inline void fw_feed(ecu_t *e, uint32_t seq, uint32_t t_us, const int16_t x[4], int16_t force)
{
    ecu_frame_t c = fw_chassis_x((uint8_t)(seq & 15U), x, 0U);
    ecu_frame_t a = fw_actuator_f((uint8_t)(seq & 15U), force, 0U);
    assert_int_equal(ecu_receive(e, &c, t_us), ECU_RX_ACCEPTED);
    assert_int_equal(ecu_receive(e, &a, t_us), ECU_RX_ACCEPTED);
}

/* The newest ECU_ValveCmd a step of fw_step_checked() sent (per test file). */
static ecu_frame_t fw_last_cmd;

/* CMD_StrutActive of an ECU_ValveCmd frame, after its DLC and CRC are checked. */
static inline uint8_t fw_cmd_strut(const ecu_frame_t *f)
{
    struct suspension_ecu_valve_cmd_t m;
    assert_int_equal(f->id, SUSPENSION_ECU_VALVE_CMD_FRAME_ID);
    assert_int_equal(f->dlc, SUSPENSION_ECU_VALVE_CMD_LENGTH);
    assert_int_equal(f->data[0], ecu_crc8_e2e(0x0080U, &f->data[1], (uint8_t)(f->dlc - 1U)));
    assert_int_equal(suspension_ecu_valve_cmd_unpack(&m, f->data, f->dlc), 0);
    return m.cmd_strut_active;
}

/* ecu_step with the bypass invariant checked on every step: the packed CMD_StrutActive equals
 * ecu_strut_active(), and the bypass is closed only in ACTIVE with the ride request set. */
static inline uint8_t fw_step_checked(ecu_t *e, uint32_t now_us)
{
    ecu_frame_t tx[ECU_TX_MAX];
    const uint8_t n = ecu_step(e, now_us, tx, (uint8_t)ECU_TX_MAX);
    assert_true(n >= 1U);
    fw_last_cmd = tx[0];
    const bool active = ecu_strut_active(e);
    assert_int_equal(fw_cmd_strut(&tx[0]), active ? 1U : 0U);
    assert_int_equal(active, (ecu_state(e) == (uint8_t)ECU_STATE_ACTIVE) && ctl_strut_active(&e->tdc));
    return n;
}

/* Run `steps` periods of valid data from step index *k on; returns the last step's frame count. */
static inline uint8_t fw_run(ecu_t *e, uint32_t *k, uint32_t steps, const int16_t x[4], int16_t force)
{
    uint8_t n = 0U;
    for (uint32_t i = 0U; i < steps; i++) {
        const uint32_t t = *k * 1000U;
        fw_feed(e, *k, t, x, force);
        n = fw_step_checked(e, t + 100U);
        (*k)++;
    }
    return n;
}

#endif /* FW_TEST_H */
