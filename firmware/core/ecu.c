/*
 * ecu.c - the public entry points: configuration check, the 1 ms step, frame packing.
 */
#include <stddef.h>
#include "ecu.h"
#include "crc8.h"
#include "ctl.h"
#include "rx.h"
#include "sup.h"
#include "suspension.h"

/* The core's enums are the DBC's value tables (VAL_ of ST_State, ST_LoopMode): a DBC change that
 * moves a value stops the build here. */
_Static_assert((uint32_t)ECU_STATE_INIT == SUSPENSION_ECU_STATUS_ST_STATE_INIT_CHOICE, "ST_State INIT");
_Static_assert((uint32_t)ECU_STATE_ACTIVE == SUSPENSION_ECU_STATUS_ST_STATE_ACTIVE_CHOICE, "ST_State ACTIVE");
_Static_assert((uint32_t)ECU_STATE_DEGRADED == SUSPENSION_ECU_STATUS_ST_STATE_DEGRADED_CHOICE, "ST_State DEGRADED");
_Static_assert((uint32_t)ECU_STATE_FAILSAFE == SUSPENSION_ECU_STATUS_ST_STATE_FAILSAFE_CHOICE, "ST_State FAILSAFE");
_Static_assert((uint32_t)ECU_MODE_TDC == SUSPENSION_ECU_STATUS_ST_LOOP_MODE_TDC_CHOICE, "ST_LoopMode TDC");
_Static_assert((uint32_t)ECU_MODE_OPEN_LOOP == SUSPENSION_ECU_STATUS_ST_LOOP_MODE_OPEN_LOOP_CHOICE, "ST_LoopMode OPEN_LOOP");
_Static_assert((uint32_t)ECU_MODE_PASSIVE == SUSPENSION_ECU_STATUS_ST_LOOP_MODE_PASSIVE_CHOICE, "ST_LoopMode PASSIVE");

/* ECU_Status every this many ECU_ValveCmd periods (both cycle times from the DBC). */
#define ECU_STATUS_EVERY_STEPS (SUSPENSION_ECU_STATUS_CYCLE_TIME_MS / SUSPENSION_ECU_VALVE_CMD_CYCLE_TIME_MS)
#define ECU_LATE_US            (1500U)        /* 1.5 periods */
#define ECU_EARLY_US           (500U)         /* 0.5 periods */
#define ECU_TIME_BACK_US       (0x80000000U)  /* step differences >= 2^31 us are steps back */
#define ECU_PERIODS_MAX        (255U)         /* elapsed periods counted up to this */
#define ECU_GAIN_MAX_Q16       (16777216)     /* 2^24: 256 mV/N or 256 mV per vcount */
#define ECU_CT_MAX_Q16         (1048576)      /* 2^20: 16 N per (1e-4 m/s) */
#define ECU_FORCE_MAX_Q16      (32767 * FXP_Q16_ONE)  /* CMD_ForceRef range */
#define ECU_QUAL_MAX_US        (10000000U)    /* 10 s */
#define ECU_V_MAX_MV           (10000)        /* CMD_Voltage range */
#define ECU_BUS_OFF_SAT        (7U)           /* ST_BusOffCount: a 3-bit field */
#define ECU_OSC_THR_MAX_Q16    (655360000)    /* 10 000 mV: the valve range */
#define ECU_OSC_WINDOW_MAX     (64U)          /* periods; below the age counter's 255 */
#define ECU_OSC_SHIFT_MAX      (10U)          /* filter time constant up to ~1 s */
#define ECU_OSC_LEVEL_MAX      (8U)           /* feedback down to 1/256 */
#define ECU_SCHED_SHIFT_MAX    (12U)          /* filter time constant up to ~4 s */
#define ECU_SCHED_LEAK_MAX_Q16 (16777216)     /* 2^24: 256 vcounts per N */
#define ECU_CUE_SHIFT_MAX      (10U)          /* roughness filter up to ~1 s */
#define ECU_NO_COUNTER         (0xFFU)        /* no 4-bit alive counter: nothing checked yet */

/* One row of a range table: the field, its value and its inclusive range. A bound computed from
 * another field uses one that an earlier table (or an earlier row's guard) has bounded. */
typedef struct {
    ecu_cfg_field_t field;
    int32_t value;
    int32_t lo;
    int32_t hi;
} ecu_cfg_range_t;

#define ECU_CFG_ROWS(t) ((uint8_t)(sizeof(t) / sizeof((t)[0])))

/* The first row out of its range, or ECU_CFG_OK. */
static ecu_cfg_field_t cfg_first_out(const ecu_cfg_range_t *rows, uint8_t n)
{
    ecu_cfg_field_t bad = ECU_CFG_OK;
    for (uint8_t i = 0U; i < n; i++) {
        if ((bad == ECU_CFG_OK) && ((rows[i].value < rows[i].lo) || (rows[i].value > rows[i].hi))) {
            bad = rows[i].field;
        }
    }
    return bad;
}

/* The range tables: what ctl.c and sup.c rely on for their overflow bounds. */
static ecu_cfg_field_t cfg_lqr(const ecu_lqr_config_t *c)
{
    const ecu_cfg_range_t t[] = {
        { ECU_CFG_LQR_K_FRAC,        (int32_t)c->k_frac,        16, 30 },
        { ECU_CFG_LQR_FORCE_LIMIT_N, c->force_limit_n,          1,  ECU_FORCE_MAX_Q16 },
    };
    return cfg_first_out(t, ECU_CFG_ROWS(t));
}

static ecu_cfg_field_t cfg_valve(const ecu_valve_config_t *c)
{
    const ecu_cfg_range_t t[] = {
        { ECU_CFG_VALVE_V_MAX_MV, c->v_max_mv,          1, ECU_V_MAX_MV },
        { ECU_CFG_VALVE_MODE,     (int32_t)c->mode,     (int32_t)ECU_MODE_TDC, (int32_t)ECU_MODE_OPEN_LOOP },
    };
    return cfg_first_out(t, ECU_CFG_ROWS(t));
}

static ecu_cfg_field_t cfg_tdc(const ecu_tdc_config_t *c)
{
    const ecu_cfg_range_t t[] = {
        { ECU_CFG_TDC_T_OVER_TAU_M,      c->t_over_tau_m,               1, FXP_Q30_ONE },
        { ECU_CFG_TDC_T_OVER_TAU_E,      c->t_over_tau_e,               1, FXP_Q30_ONE },
        { ECU_CFG_TDC_G_MV_PER_N,        c->g_mv_per_n,                 1, ECU_GAIN_MAX_Q16 },
        { ECU_CFG_TDC_CT_N_PER_VCOUNT,   c->ct_n_per_vcount,            0, ECU_CT_MAX_Q16 },
        { ECU_CFG_TDC_GAMMA_MAX_N_PER_V, c->gamma_max_n_per_v,          1, INT32_MAX },
        { ECU_CFG_TDC_PHI_HAT,           c->phi_hat,                    0, FXP_Q30_ONE },
        { ECU_CFG_TDC_PISTON_LEAD,       c->piston_lead,                0, FXP_Q30_ONE },
    };
    return cfg_first_out(t, ECU_CFG_ROWS(t));
}

static ecu_cfg_field_t cfg_monitor(const ecu_monitor_config_t *c, int32_t v_max_mv)
{
    const ecu_cfg_range_t t[] = {
        { ECU_CFG_MONITOR_OSC_DU_THR_MV, c->osc_du_thr_mv,          1, ECU_OSC_THR_MAX_Q16 },
        { ECU_CFG_MONITOR_OSC_SWING_MV,  c->osc_swing_mv,           1, v_max_mv * FXP_Q16_ONE },
        { ECU_CFG_MONITOR_OSC_TRIP,      c->osc_trip,               1, FXP_Q30_ONE - 1 },
        { ECU_CFG_MONITOR_OSC_WINDOW,    (int32_t)c->osc_window,    1, (int32_t)ECU_OSC_WINDOW_MAX },
        { ECU_CFG_MONITOR_OSC_SHIFT,     (int32_t)c->osc_shift,     1, (int32_t)ECU_OSC_SHIFT_MAX },
        { ECU_CFG_MONITOR_OSC_MAX_LEVEL, (int32_t)c->osc_max_level, 0, (int32_t)ECU_OSC_LEVEL_MAX },
    };
    return cfg_first_out(t, ECU_CFG_ROWS(t));
}

/* Checked only when the scheduler is on (its fields are unused otherwise; ctl.c masks the
 * roughness shift to 0..31 for a config that leaves it off); sched_dwell, sched_settle and
 * bypass_close_periods use their whole types. */
static ecu_cfg_field_t cfg_sched(const ecu_sched_config_t *c)
{
    const ecu_cfg_range_t t[] = {
        { ECU_CFG_SCHED_LEAK_VC_PER_N, c->sched_leak_vc_per_n,          0, ECU_SCHED_LEAK_MAX_Q16 },
        { ECU_CFG_SCHED_SLOW_VC,       c->sched_slow_vc,                1, INT32_MAX },
        { ECU_CFG_SCHED_FAST_VC,       c->sched_fast_vc,                1, INT32_MAX },
        { ECU_CFG_SCHED_SHIFT,         (int32_t)c->sched_shift,         1, (int32_t)ECU_SCHED_SHIFT_MAX },
        { ECU_CFG_SCHED_OFF_SHARE,     c->sched_off_share,              1, FXP_Q30_ONE - 1 },
        /* below off_share (the row above rejects an off_share <= 0 first) */
        { ECU_CFG_SCHED_ON_SHARE,      c->sched_on_share,               0,
          (c->sched_off_share > 0) ? (c->sched_off_share - 1) : 0 },
        { ECU_CFG_SCHED_STEP_TC,       c->sched_step_tc,                1, INT32_MAX },
        { ECU_CFG_SCHED_WHEEL_INNOV,   c->sched_wheel_innov,            0, FXP_Q30_ONE },
        { ECU_CFG_SCHED_ZERO_SHIFT,    (int32_t)c->sched_zero_shift,    0, (int32_t)ECU_SCHED_SHIFT_MAX },
        { ECU_CFG_SCHED_CUE_ROUGH,     c->sched_cue_rough,              0, FXP_Q30_ONE },
        { ECU_CFG_SCHED_CUE_SHIFT,     (int32_t)c->sched_cue_shift,     1, (int32_t)ECU_CUE_SHIFT_MAX },
        { ECU_CFG_SCHED_STEP_AGE,      (int32_t)c->sched_step_age,      0, (int32_t)c->sched_dwell },
        { ECU_CFG_SCHED_CONTACT_INNOV, c->sched_contact_innov,          0, FXP_Q30_ONE },
        { ECU_CFG_SCHED_CONTACT_AGE,   (int32_t)c->sched_contact_age,   0, (int32_t)c->sched_dwell },
        { ECU_CFG_SCHED_STEP_ZERO_AGE, (int32_t)c->sched_step_zero_age, (int32_t)c->sched_step_age,
          (int32_t)c->sched_dwell },
    };
    return c->sched_enabled ? cfg_first_out(t, ECU_CFG_ROWS(t)) : ECU_CFG_OK;
}

static ecu_cfg_field_t cfg_open_loop(const ecu_open_loop_config_t *c)
{
    const ecu_cfg_range_t t[] = {
        { ECU_CFG_OPEN_LOOP_OL_GAIN_MV_PER_N,        c->ol_gain_mv_per_n,                 0, ECU_GAIN_MAX_Q16 },
        { ECU_CFG_OPEN_LOOP_OL_PISTON_MV_PER_VCOUNT, c->ol_piston_mv_per_vcount,          0, ECU_GAIN_MAX_Q16 },
    };
    return cfg_first_out(t, ECU_CFG_ROWS(t));
}

static ecu_cfg_field_t cfg_supervisor(const ecu_supervisor_config_t *c, int32_t v_max_mv)
{
    const ecu_cfg_range_t t[] = {
        /* qual_us is unsigned: a value above the range is any value above it */
        { ECU_CFG_SUPERVISOR_QUAL_US, (c->qual_us > ECU_QUAL_MAX_US) ? INT32_MAX : (int32_t)c->qual_us,
          (int32_t)ECU_STEP_PERIOD_US, (int32_t)ECU_QUAL_MAX_US },
        { ECU_CFG_SUPERVISOR_RAMP_MV_PER_STEP, c->ramp_mv_per_step, 1, v_max_mv },
    };
    return cfg_first_out(t, ECU_CFG_ROWS(t));
}

/* Groups in order; a group whose bounds use v_max_mv runs after the valve group accepted it. */
static ecu_cfg_field_t cfg_check(const ecu_config_t *cfg)
{
    ecu_cfg_field_t bad = ECU_CFG_NULL;
    if (cfg != NULL) {
        bad = cfg_lqr(&cfg->lqr);
        if (bad == ECU_CFG_OK) {
            bad = cfg_valve(&cfg->valve);
        }
        if (bad == ECU_CFG_OK) {
            bad = cfg_tdc(&cfg->tdc);
        }
        if (bad == ECU_CFG_OK) {
            bad = cfg_monitor(&cfg->monitor, cfg->valve.v_max_mv);
        }
        if (bad == ECU_CFG_OK) {
            bad = cfg_sched(&cfg->sched);
        }
        if (bad == ECU_CFG_OK) {
            bad = cfg_open_loop(&cfg->open_loop);
        }
        if (bad == ECU_CFG_OK) {
            bad = cfg_supervisor(&cfg->supervisor, cfg->valve.v_max_mv);
        }
        if ((bad == ECU_CFG_OK) && (est_check(&cfg->est) != EST_OK)) {
            bad = ECU_CFG_EST_COEFFS;
        }
        if ((bad == ECU_CFG_OK) && (sens_check(&cfg->sens) != SENS_OK)) {
            bad = ECU_CFG_SENS_THRESHOLDS;
        }
    }
    return bad;
}

/* The public name of cfg_check (ecu_init uses the static one: one translation unit, MISRA 8.7). */
ecu_cfg_field_t ecu_config_check(const ecu_config_t *cfg)
{
    return cfg_check(cfg);
}

/*
 * docs/control-law.md, discrete stability over the declared range (gamma_max = the worst
 * effective gain gamma/(1+phi)):
 *     gamma_max * g * (2*phi_hat + T/tau_e) < 2.
 * p = gamma_max [N/V, Q16.16] * g [mV/N, Q16.16] = 1000 * kappa_max * 2^32, p < 2^31 * 2^24 = 2^55;
 * s = 2*phi_hat + T/tau_e [Q2.30] <= 3 * 2^30 < 2^32. The condition is p * s < 2000 * 2^62, and the
 * product (< 2^87) is compared exactly in two 64-bit halves, no rounding and no division (no
 * 64-bit division helper pulled into the image):
 *     p = p_hi * 2^32 + p_lo,   p * s = (p_hi*s + (p_lo*s >> 32)) * 2^32 + (p_lo*s mod 2^32),
 * so p * s < C * 2^32 (C = 2000 * 2^30) iff  hi = p_hi*s + (p_lo*s >> 32) < C, because the low
 * part is below 2^32. Bounds: p_hi < 2^23, p_hi*s < 2^55, p_lo*s < 2^64, hi < 2^56.
 * An exact comparison of the configured integers never accepts an unstable configuration and
 * never rejects a stable one (one LSB either side is tested in test_ecu.c).
 */
static bool tdc_stable(const ecu_config_t *c)
{
    const uint64_t p = (uint64_t)c->tdc.gamma_max_n_per_v * (uint64_t)c->tdc.g_mv_per_n;
    const uint64_t s = (2U * (uint64_t)c->tdc.phi_hat) + (uint64_t)c->tdc.t_over_tau_e;
    const uint64_t p_hi = p >> 32U;
    const uint64_t p_lo = p & 0xFFFFFFFFU;
    const uint64_t hi = (p_hi * s) + ((p_lo * s) >> 32U);
    return hi < (2000U * ((uint64_t)1U << 30U));
}

ecu_status_t ecu_init(ecu_t *ecu, const ecu_config_t *cfg)
{
    ecu_status_t st = ECU_OK;
    if ((ecu == NULL) || (cfg == NULL)) {
        st = ECU_ERR_NULL;
    } else if (cfg_check(cfg) != ECU_CFG_OK) {
        st = ECU_ERR_CONFIG;
    } else if (!tdc_stable(cfg)) {
        st = ECU_ERR_UNSTABLE;
    } else {
        /* field by field: no memset, so the core stays free of library calls */
        rx_reset(ecu);
        ecu->meas.body_accel = 0;
        ecu->meas.wheel_accel = 0;
        ecu->meas.travel = 0;
        ecu->p_a_counts = 0U;
        ecu->p_b_counts = 0U;
        (void)est_init(&cfg->est, &ecu->est);     /* EST_OK: cfg_check ran est_check */
        (void)sens_init(&cfg->sens, &ecu->sens);  /* SENS_OK: cfg_check ran sens_check */
        ecu->sens_mask = 0U;
        ecu->sens_reason = (uint8_t)SUSPENSION_ECU_STATUS_ST_SENS_MON_NONE_CHOICE;
        ecu->sens_counter = 0U;
        ecu->sens_act_counter = ECU_NO_COUNTER;
        for (uint8_t i = 0U; i < 4U; i++) {
            ecu->x_counts[i] = 0;
        }
        ecu->f_counts = 0;
        ecu->f_zero_n = 0;
        ecu->f_zero_age = 0U;
        ecu->chs_counter = 0U;
        ctl_init(&ecu->tdc, 0, 0, 0);
        ecu->r_n = 0;
        ecu->u_mv = 0;
        ecu->strut_active = false;         /* bypass open until the first ACTIVE step */
        ecu->state = (uint8_t)ECU_STATE_INIT;
        ecu->qualifying = false;
        ecu->qual_start_us = 0U;
        ecu->last_step_us = 0U;
        ecu->stepped = false;
        ecu->inputs_void = false;
        ecu->rx_fault = false;
        ecu->step_count = 0U;
        ecu->cmd_counter = 0U;
        ecu->status_counter = 0U;
        ecu->fault_flags = 0U;
        ecu->reject_count = 0U;
        ecu->fault_count = 0U;
        ecu->health.rx_overflow = false;
        ecu->health.error_passive = false;
        ecu->health.bus_off_count = 0U;
        ecu->cfg = cfg;
    }
    if ((st != ECU_OK) && (ecu != NULL)) {
        ecu->cfg = NULL;       /* ecu_receive/ecu_step refuse to run on a rejected config */
        ecu->strut_active = false;
    }
    return st;
}

/* Byte 0 <- CRC-8 over data ID and bytes 1..dlc-1. */
static void seal(ecu_frame_t *f, uint16_t data_id)
{
    f->data[0] = ecu_crc8_e2e(data_id, &f->data[1], (uint8_t)(f->dlc - 1U));
}

static void pack_valve_cmd(ecu_t *ecu, ecu_frame_t *f)
{
    struct suspension_ecu_valve_cmd_t m;
    m.cmd_crc = 0U;
    m.cmd_counter = ecu->cmd_counter;
    m.cmd_sensor_counter = ecu->chs_counter;
    m.cmd_voltage = fxp_q16_to_i16(ecu->u_mv);
    m.cmd_force_ref = fxp_q16_to_i16(ecu->r_n);
    m.cmd_strut_active = ecu->strut_active ? SUSPENSION_ECU_VALVE_CMD_CMD_STRUT_ACTIVE_BYPASS_CLOSED_ACTIVE_CHOICE
                                           : SUSPENSION_ECU_VALVE_CMD_CMD_STRUT_ACTIVE_BYPASS_OPEN_PASSIVE_CHOICE;
    f->id = SUSPENSION_ECU_VALVE_CMD_FRAME_ID;
    f->dlc = SUSPENSION_ECU_VALVE_CMD_LENGTH;
    for (uint8_t i = SUSPENSION_ECU_VALVE_CMD_LENGTH; i < ECU_FRAME_MAX_DLC; i++) {
        f->data[i] = 0U;       /* bytes beyond the DLC: defined, never sent */
    }
    (void)suspension_ecu_valve_cmd_pack(f->data, &m, (size_t)SUSPENSION_ECU_VALVE_CMD_LENGTH);
    seal(f, (uint16_t)SUSPENSION_ECU_VALVE_CMD_FRAME_ID);
    ecu->cmd_counter = (uint8_t)((ecu->cmd_counter + 1U) & 0x0FU);
}

/* Status frame; the latched flags and the overflow bit restart after being reported. */
static void pack_status(ecu_t *ecu, ecu_frame_t *f)
{
    struct suspension_ecu_status_t m;
    m.st_crc = 0U;
    m.st_counter = ecu->status_counter;
    m.st_state = ecu->state;
    m.st_sens_mon = ecu->sens_reason;
    suspension_ecu_status_flags_set(&m, ecu->fault_flags);
    m.st_reject_count = ecu->reject_count;
    m.st_fault_count = ecu->fault_count;
    m.st_loop_mode = sup_loop_mode(ecu);
    m.st_rx_overflow = ecu->health.rx_overflow ? 1U : 0U;
    m.st_can_error_passive = ecu->health.error_passive ? 1U : 0U;
    m.st_bus_off_count = (ecu->health.bus_off_count > ECU_BUS_OFF_SAT) ? ECU_BUS_OFF_SAT : ecu->health.bus_off_count;
    f->id = SUSPENSION_ECU_STATUS_FRAME_ID;
    f->dlc = SUSPENSION_ECU_STATUS_LENGTH;
    (void)suspension_ecu_status_pack(f->data, &m, (size_t)SUSPENSION_ECU_STATUS_LENGTH);
    seal(f, (uint16_t)SUSPENSION_ECU_STATUS_FRAME_ID);
    ecu->status_counter = (uint8_t)((ecu->status_counter + 1U) & 0x0FU);
    ecu->fault_flags = 0U;
    ecu->health.rx_overflow = false;
}

/* Step timing: late and early steps are flagged; a step not after the previous one is a clock
 * fault (every row forgotten, the step's inputs invalid). Returns the whole periods elapsed
 * (rounded; 1 for the first step and after a clock fault), the frames each row owes. */
static uint32_t check_period(ecu_t *ecu, uint32_t now_us)
{
    uint32_t periods = 1U;
    if (ecu->stepped) {
        const uint32_t dt = (uint32_t)(now_us - ecu->last_step_us);
        if ((dt == 0U) || (dt >= ECU_TIME_BACK_US)) {
            ecu->fault_flags |= ECU_FAULT_CLOCK_BACK;
            rx_forget(ecu);
            ecu->inputs_void = true;
        } else {
            if (dt > ECU_LATE_US) {
                ecu->fault_flags |= ECU_FAULT_STEP_LATE;
            } else if (dt < ECU_EARLY_US) {
                ecu->fault_flags |= ECU_FAULT_STEP_EARLY;
            } else {
                /* on time */
            }
            periods = (dt + (ECU_STEP_PERIOD_US / 2U)) / ECU_STEP_PERIOD_US;
            if (periods > ECU_PERIODS_MAX) {
                periods = ECU_PERIODS_MAX;
            }
        }
    }
    ecu->stepped = true;
    ecu->last_step_us = now_us;
    return periods;
}

/* Pack the step's frames into tx[0..cap-1]; ValveCmd first (it has the higher priority). */
static uint8_t emit(ecu_t *ecu, ecu_frame_t *tx, uint8_t cap)
{
    const bool want_status = ((ecu->step_count % ECU_STATUS_EVERY_STEPS) == 0U);
    const uint8_t want = want_status ? 2U : 1U;
    const uint8_t room = (tx == NULL) ? 0U : cap;
    uint8_t n = 0U;
    if (room < want) {
        ecu->fault_flags |= ECU_FAULT_TX_CAP;
    }
    if (room >= 1U) {
        pack_valve_cmd(ecu, &tx[0]);
        n = 1U;
    }
    if (want_status && (room >= 2U)) {
        pack_status(ecu, &tx[1]);
        n = 2U;
    }
    return n;
}

/*
 * The pressures' force less its offset (docs/control-law.md, "Force zero"): over the first
 * sched_settle estimator steps after est_init the strut is force-free (INIT and then the
 * scheduler's settling: bypass open, valve at 0 V), so the pressure difference read there is the
 * transducers' offset; it is learnt with 2^-sched_zero_shift (the first step takes F) and
 * subtracted from then on. |F|, |f_zero| <= 2^31: the difference fits int64, the update int32
 * (f_zero stays within the hull of the F read). Off with sched_zero_shift = 0, the scheduler
 * off or the open loop (no settling).
 */
static q16_16_t force_zeroed(ecu_t *ecu, q16_16_t f_n)
{
    const ecu_sched_config_t *c = &ecu->cfg->sched;
    const bool on = c->sched_enabled && (c->sched_zero_shift > 0U)
                    && (ecu->cfg->valve.mode == (uint8_t)ECU_MODE_TDC);
    if (on && (ecu->f_zero_age < c->sched_settle)) {
        if (ecu->f_zero_age == 0U) {
            ecu->f_zero_n = f_n;
        } else {
            const fxp_acc_t d = (fxp_acc_t)f_n - (fxp_acc_t)ecu->f_zero_n;
            ecu->f_zero_n = fxp_sat32((fxp_acc_t)ecu->f_zero_n + fxp_rshift_round(d, c->sched_zero_shift));
        }
        ecu->f_zero_age++;
    }
    return on ? fxp_sat32((fxp_acc_t)f_n - (fxp_acc_t)ecu->f_zero_n) : f_n;
}

/*
 * The step's state estimate from the newest valid readings (est.h, docs/estimator.md): the filter
 * runs on every step with valid inputs, in every supervisor state, so it has settled when the
 * supervisor qualifies them; x_hat and the measured force then stand in for the state the
 * LQR and the TDC loop read. Invalid inputs restart it: after a gap nothing of its prior is known
 * to hold, and the first reading after it starts each sensor's de-lag afresh. EST_SATURATED is
 * not a fault of its own: a reading that drives the filter to its rails is beyond the DBC's
 * plausibility range, which rejects the frame first.
 */
static void estimate(ecu_t *ecu, bool inputs_ok)
{
    const est_config_t *ec = &ecu->cfg->est;
    if (inputs_ok) {
        const q16_16_t f_n = force_zeroed(ecu, est_force_n(ec, ecu->p_a_counts, ecu->p_b_counts));
        (void)est_step(ec, &ecu->est, &ecu->meas, f_n, f_n, ecu->x_counts);
        ecu->f_counts = fxp_q16_to_i16(f_n);
    } else {
        (void)est_init(ec, &ecu->est);
        ecu->f_zero_age = 0U;
    }
}

/* ST_SensMon of a verdict: the first reason (stuck, saturated, drift) of the lowest faulty channel. */
static uint8_t sens_mon_reason(const sens_state_t *s)
{
    uint8_t why = 0U;
    for (uint8_t i = SENS_NCH; i > 0U; i--) {
        if (s->why[i - 1U] != 0U) {
            why = s->why[i - 1U];
        }
    }
    uint8_t r = (uint8_t)SUSPENSION_ECU_STATUS_ST_SENS_MON_DRIFT_CHOICE;
    if ((why & (uint8_t)SENS_WHY_STUCK) != 0U) {
        r = (uint8_t)SUSPENSION_ECU_STATUS_ST_SENS_MON_STUCK_CHOICE;
    } else if ((why & (uint8_t)SENS_WHY_SATURATED) != 0U) {
        r = (uint8_t)SUSPENSION_ECU_STATUS_ST_SENS_MON_SATURATED_CHOICE;
    } else {
        /* drift */
    }
    return r;
}

/*
 * The sensor-health monitor (sens.h, docs/sensor-monitor.md) on the readings and the estimate of
 * this step, on a step with valid inputs and a chassis frame not checked yet (a reading held over
 * a lost frame is no repeat of the part's). Its verdict is latched until ecu_init: from it on the
 * side's sensor flag every step (body accelerometer, height sensor: CHS_SENSOR; wheel
 * accelerometer and the chamber pressures of PLANT_Actuator: ACT_SENSOR), ST_SensMon its first
 * reason, and the step's inputs invalid.
 */
static bool monitor(ecu_t *ecu, bool inputs_ok)
{
    if (inputs_ok && (ecu->chs_counter != ecu->sens_counter)) {
        uint8_t mask = 0U;
        /* the pressures: read again only from a PLANT_Actuator frame not checked yet */
        const uint8_t act = ecu->rx[ECU_RX_ACTUATOR].last_counter;
        const sens_press_t p = { ecu->p_a_counts, ecu->p_b_counts, act != ecu->sens_act_counter };
        (void)sens_step(&ecu->cfg->sens, &ecu->sens, &ecu->meas, &p, &ecu->est, &mask);
        ecu->sens_act_counter = act;
        if ((mask != 0U) && (ecu->sens_mask == 0U)) {
            ecu->sens_reason = sens_mon_reason(&ecu->sens);
        }
        ecu->sens_mask = mask;
        ecu->sens_counter = ecu->chs_counter;
    }
    if ((ecu->sens_mask & (uint8_t)((1U << SENS_CH_BODY) | (1U << SENS_CH_TRAVEL))) != 0U) {
        ecu->fault_flags |= ECU_FAULT_CHS_SENSOR;
    }
    if ((ecu->sens_mask & (uint8_t)((1U << SENS_CH_WHEEL) | (1U << SENS_CH_PRESS_A) | (1U << SENS_CH_PRESS_B))) != 0U) {
        ecu->fault_flags |= ECU_FAULT_ACT_SENSOR;
    }
    return ecu->sens_mask == 0U;
}

uint8_t ecu_step(ecu_t *ecu, uint32_t now_us, ecu_frame_t *tx, uint8_t cap)
{
    uint8_t n = 0U;
    if ((ecu != NULL) && (ecu->cfg != NULL)) {
        const uint32_t periods = check_period(ecu, now_us);
        const bool rx_ok = rx_inputs_valid(ecu, now_us, periods);
        /* a clock fault or a bus-off since the last step: nothing received before it is known
         * to be fresh */
        const bool ok = rx_ok && (!ecu->inputs_void);
        ecu->inputs_void = false;
        if (ecu->rx_fault) {
            ctl_input_fault(&ecu->tdc);     /* the monitor's verdicts are provisional for a while */
            ecu->rx_fault = false;
        }
        estimate(ecu, ok);
        const bool sens_ok = monitor(ecu, ok);
        sup_transition(ecu, ok && sens_ok, now_us);
        sup_output(ecu);
        n = emit(ecu, tx, cap);
        ecu->step_count++;
    }
    return n;
}

void ecu_set_can_health(ecu_t *ecu, const ecu_can_health_t *health)
{
    if ((ecu != NULL) && (health != NULL)) {
        /* a new bus-off: frames may have been lost both ways, nothing held is known complete */
        if (health->bus_off_count != ecu->health.bus_off_count) {
            ecu->fault_flags |= ECU_FAULT_BUS_OFF;
            rx_forget(ecu);
            ecu->inputs_void = true;
        }
        /* overflow is sticky until reported; the others mirror the driver */
        ecu->health.rx_overflow = ecu->health.rx_overflow || health->rx_overflow;
        ecu->health.error_passive = health->error_passive;
        ecu->health.bus_off_count = health->bus_off_count;
    }
}

int16_t ecu_valve_mv(const ecu_t *ecu)
{
    return (ecu == NULL) ? 0 : fxp_q16_to_i16(ecu->u_mv);
}

q16_16_t ecu_valve_q16_mv(const ecu_t *ecu)
{
    return (ecu == NULL) ? 0 : ecu->u_mv;
}

q16_16_t ecu_force_ref_q16_n(const ecu_t *ecu)
{
    return (ecu == NULL) ? 0 : ecu->r_n;
}

bool ecu_strut_active(const ecu_t *ecu)
{
    return (ecu != NULL) && (ecu->cfg != NULL) && ecu->strut_active;
}

uint8_t ecu_state(const ecu_t *ecu)
{
    return (ecu == NULL) ? (uint8_t)ECU_STATE_INIT : ecu->state;
}

uint32_t ecu_fault_flags(const ecu_t *ecu)
{
    return (ecu == NULL) ? 0U : ecu->fault_flags;
}

void ecu_auth_fault(ecu_t *ecu)
{
    if ((ecu != NULL) && (ecu->cfg != NULL)) {
        /* the rows' E2E state is the sender's and stays; their data is not known to be the
         * plant's: the next step's inputs are invalid (no row is blamed) */
        ecu->fault_flags |= ECU_FAULT_AUTH;
        ecu->inputs_void = true;
    }
}

void ecu_clock_fault(ecu_t *ecu)
{
    if ((ecu != NULL) && (ecu->cfg != NULL)) {
        ecu->fault_flags |= ECU_FAULT_TICK_BACK;
        rx_forget(ecu);
        ecu->inputs_void = true;
    }
}
