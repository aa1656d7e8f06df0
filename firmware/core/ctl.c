/*
 * ctl.c - fixed-point control law (docs/control-law.md, "One control step k").
 *
 * Formats: forces Q16.16 N, voltages Q16.16 mV, T/tau Q2.30, gains Q16.16 (mV/N, N per
 * vcount) or Q(31-k_frac).k_frac (N per count). Intermediate sums are int64 (fxp_acc_t); the
 * bound of each is written next to it. ecu_init() guarantees the config ranges used here.
 */
#include "ctl.h"

/* |bracket| clamp, Q16.16 N (2^22 N). Physical inputs stay below ~2^19 N; the clamp only keeps
 * g * bracket < 2^24 * 2^38 = 2^62 for every int input. */
#define CTL_BRACKET_LIM (INT64_C(274877906944))   /* 2^38 */

/* The valve limit v_max in Q16.16 mV (v_max <= 10000 mV, so it fits int32). */
static fxp_acc_t valve_limit(const ecu_config_t *cfg)
{
    return (fxp_acc_t)cfg->valve.v_max_mv * (fxp_acc_t)FXP_Q16_ONE;
}

/* Saturate a Q16.16 mV voltage to +/-v_max. */
static q16_16_t sat_voltage(const ecu_config_t *cfg, fxp_acc_t u_mv, bool *sat)
{
    const fxp_acc_t c = fxp_clamp64(u_mv, valve_limit(cfg));
    *sat = (c != u_mv);
    return (q16_16_t)c;
}

int32_t ctl_vrel(int16_t x2_counts, int16_t x4_counts)
{
    /* |result| <= 32768 + 2*32768 < 2^17 */
    return (int32_t)x2_counts - (2 * (int32_t)x4_counts);
}

q16_16_t ctl_lqr(const ecu_config_t *cfg, const int16_t x_counts[4], bool *sat)
{
    fxp_acc_t acc = 0;
    for (uint8_t i = 0U; i < 4U; i++) {
        acc = fxp_mac(acc, cfg->lqr.k_n_per_count[i], (int32_t)x_counts[i]);
    }
    /* Q(k_frac) -> Q16.16, negate (fa* = -K x); |acc| < 2^48 so neither step overflows */
    const fxp_acc_t r = fxp_rshift_round(-acc, (uint8_t)(cfg->lqr.k_frac - 16U));
    const fxp_acc_t c = fxp_clamp64(r, (fxp_acc_t)cfg->lqr.force_limit_n);
    *sat = (c != r);
    return (q16_16_t)c;
}

/* Saturating age counter: "longer ago than any window" stays representable. */
#define CTL_AGE_MAX (255U)
/* Scheduler: periods since the last switch saturate here (>= any configured dwell). */
#define CTL_SCHED_AGE_MAX (65535U)
/* Loop periods since the last input fault saturate here (> any memory 2^(10+2) = 4096). */
#define CTL_CLEAN_AGE_MAX (65535U)

/* The force loop's memory from the inputs (bumpless start from ua_mv); monitor history too. */
static void tdc_restart(ecu_tdc_state_t *s, int16_t f_counts, int32_t vrel, q16_16_t ua_mv)
{
    s->xm_n = fxp_i32_to_q16((int32_t)f_counts);
    s->f_prev_n = s->xm_n;
    s->vrel_prev = vrel;
    s->dv_prev = 0;
    s->ua_mv = ua_mv;
    s->du_prev_mv = 0;
    s->osc_share = 0;
    s->pos_age = (uint8_t)CTL_AGE_MAX;
    s->neg_age = (uint8_t)CTL_AGE_MAX;
}

void ctl_reset(ecu_tdc_state_t *s, int16_t f_counts, int32_t vrel, q16_16_t ua_mv)
{
    tdc_restart(s, f_counts, vrel, ua_mv);
    s->strut_active = true;
    s->sched_share = 0;
    s->sched_age = (uint16_t)CTL_SCHED_AGE_MAX;
    s->close_age = 0U;
    s->x3_prev = 0;
    s->x3_valid = false;
    s->road_step = false;
    s->cue_rough = 0U;
    s->contact = false;
    s->step_armed = false;
    s->step_window = false;
    s->settle_age = 0U;
}

void ctl_observe_tyre(const ecu_config_t *cfg, ecu_tdc_state_t *s, int16_t x3_counts)
{
    /* |x3(k) - x3(k-1)| <= 65535: exact in int32 */
    int32_t d = (int32_t)x3_counts - (int32_t)s->x3_prev;
    if (d < 0) {
        d = -d;
    }
    s->road_step = s->x3_valid && (d > cfg->sched.sched_step_tc);
    s->x3_prev = x3_counts;
    s->x3_valid = true;
}

void ctl_observe_wheel(const ecu_config_t *cfg, ecu_tdc_state_t *s, int32_t innov_q16)
{
    const uint32_t gate = (uint32_t)cfg->sched.sched_cue_rough;
    /* -sched_wheel_innov >= -2^30 (ecu_init): no overflow */
    if ((cfg->sched.sched_wheel_innov > 0) && (innov_q16 < -cfg->sched.sched_wheel_innov)
        && ((gate == 0U) || (s->cue_rough < gate))) {
        s->road_step = true;
    }
    /* the tyre back on the road (sched_contact_innov <= 2^30: no overflow) */
    s->contact = (cfg->sched.sched_contact_innov > 0) && (innov_q16 > cfg->sched.sched_contact_innov);
    if (gate != 0U) {
        /* the gate's filter (none without a gate): |e| as uint32 (2^31 for INT32_MIN);
         * r - r 2^-sh + |e| 2^-sh <= max(r, |e|) <= 2^31 */
        const uint32_t a = (innov_q16 < 0) ? (0U - (uint32_t)innov_q16) : (uint32_t)innov_q16;
        const uint32_t sh = (uint32_t)cfg->sched.sched_cue_shift & 31U;
        s->cue_rough = (s->cue_rough - (s->cue_rough >> sh)) + (a >> sh);
    }
}

bool ctl_strut_active(const ecu_tdc_state_t *s)
{
    return s->strut_active;
}

/* Mode scheduler, one period (docs/control-law.md, "Mode scheduler"). Demand in Q16.16 vcounts
 * against the thresholds (whole vcounts) in Q16.16:
 * |vrel| < 2^17 counts -> < 2^33; |leak * r| <= 2^24 * 2^31 = 2^55 before the shift, < 2^39
 * after; |d| < 2^40. The share stays in [0, 2^30] (it moves a fraction 2^-shift toward 0 or 2^30).
 * A road step (s->road_step, the last ctl_observe_tyre / ctl_observe_wheel) goes passive at once
 * and restarts the dwell at sched_step_age.
 * Returns true when the strut goes from passive to active in this period. */
static bool sched_step(const ecu_config_t *cfg, ecu_tdc_state_t *s, q16_16_t r_n, int32_t vrel)
{
    bool to_active = false;
    const fxp_acc_t lr = fxp_rshift_round((fxp_acc_t)cfg->sched.sched_leak_vc_per_n * (fxp_acc_t)r_n, 16U);
    fxp_acc_t d = ((fxp_acc_t)vrel * (fxp_acc_t)FXP_Q16_ONE) + lr;
    if (d < 0) {
        d = -d;
    }
    const fxp_acc_t slow = (fxp_acc_t)cfg->sched.sched_slow_vc * (fxp_acc_t)FXP_Q16_ONE;   /* < 2^47 */
    const fxp_acc_t fast = (fxp_acc_t)cfg->sched.sched_fast_vc * (fxp_acc_t)FXP_Q16_ONE;
    const fxp_acc_t target = (d > slow) ? (fxp_acc_t)FXP_Q30_ONE : 0;
    s->sched_share = (q2_30_t)((fxp_acc_t)s->sched_share
                               + fxp_rshift_round(target - (fxp_acc_t)s->sched_share, cfg->sched.sched_shift));
    if (s->sched_age < (uint16_t)CTL_SCHED_AGE_MAX) {
        s->sched_age++;
    }
    const bool dwelt = (s->sched_age >= cfg->sched.sched_dwell);
    if (s->strut_active) {
        if (s->road_step || (d > fast) || (dwelt && (s->sched_share > cfg->sched.sched_off_share))) {
            s->strut_active = false;
            s->sched_age = s->road_step ? cfg->sched.sched_step_age : 0U;
            s->step_armed = s->road_step;
            s->step_window = s->road_step;
        }
    } else if (s->road_step) {
        /* passive for dwell - step_age periods after the last road step, never shortening a
         * longer dwell */
        if (s->sched_age > cfg->sched.sched_step_age) {
            s->sched_age = cfg->sched.sched_step_age;
        }
    } else if (dwelt && (s->sched_share < cfg->sched.sched_on_share)) {
        s->strut_active = true;
        s->sched_age = 0U;
        s->step_armed = false;
        s->step_window = false;
        to_active = true;
    } else {
        /* passive, and staying passive */
    }
    if (s->sched_age >= cfg->sched.sched_step_zero_age) {
        s->step_window = false;     /* the trip's window is over: the follow again */
    }
    /* passive after a road step's trip: the tyre's re-contact (the far edge, or the wheel landing
     * in the pothole) ends the window at most dwell - sched_contact_age periods later */
    if ((!s->strut_active) && s->step_armed && s->contact) {
        if (s->sched_age < cfg->sched.sched_contact_age) {
            s->sched_age = cfg->sched.sched_contact_age;
        }
        s->step_armed = false;
    }
    return to_active;
}

void ctl_init(ecu_tdc_state_t *s, int16_t f_counts, int32_t vrel, q16_16_t ua_mv)
{
    ctl_reset(s, f_counts, vrel, ua_mv);
    s->detune = 0U;
    s->detune_kept = 0U;
    s->clean_age = (uint16_t)CTL_CLEAN_AGE_MAX;
    s->osc_persists = false;
}

void ctl_input_fault(ecu_tdc_state_t *s)
{
    s->clean_age = 0U;
}

/* Step 2: dxm = (T/tau_m)(r - xm). |r - xm| <= 2*force_limit < 2^32, times Q2.30 <= 1.0
 * -> < 2^62 before the shift; result |dxm| <= |r - xm|. */
static fxp_acc_t ref_model_delta(const ecu_config_t *cfg, q16_16_t r_n, q16_16_t xm_n)
{
    const fxp_acc_t d = (fxp_acc_t)r_n - (fxp_acc_t)xm_n;
    return fxp_rshift_round(d * (fxp_acc_t)cfg->tdc.t_over_tau_m, 30U);
}

/* Piston term cT*(dv + lead*(dv - dv_prev)), Q16.16 N: the change of the predicted velocity.
 * |vrel| < 2^17 counts, so |dv| < 2^18 and |dv - dv_prev| < 2^19; lead (Q2.30, <= 2^30 by
 * ecu_init) times that < 2^49, rounded to Q16.16 counts (< 2^35), times cT (< 2^20) < 2^55;
 * cT*dv < 2^38. */
static fxp_acc_t piston_term(const ecu_config_t *cfg, const ecu_tdc_state_t *s, fxp_acc_t dv)
{
    const fxp_acc_t ct = (fxp_acc_t)cfg->tdc.ct_n_per_vcount;
    const fxp_acc_t ddv = dv - (fxp_acc_t)s->dv_prev;
    const fxp_acc_t lead_q16 = fxp_rshift_round(ddv * (fxp_acc_t)cfg->tdc.piston_lead, 14U);
    return (ct * dv) + fxp_rshift_round(ct * lead_q16, 16U);
}

/* Step 4, TDC: the bracket of u(k) = u_a(k-1) + g * (bracket), Q16.16 N; its feedback part
 * (all but the piston term) divided by 2^detune (oscillation monitor; detune = 0: unchanged).
 * Terms: |F(k)-F(k-1)| <= 65535 N < 2^32 (F from int16 counts), times phi_hat (Q2.30, <= 2^30 by
 * ecu_init) < 2^62 before the rounding shift (fxp_rshift_round's bound), |phi_hat*dF| <= |dF|
 * after it; dxm < 2^32, (T/tau_e) e < 2^33, piston term < 2^56. Sum < 2^57: no overflow. */
static fxp_acc_t tdc_bracket(const ecu_config_t *cfg, const ecu_tdc_state_t *s,
                             fxp_acc_t dxm, q16_16_t f_n, fxp_acc_t dv)
{
    const fxp_acc_t e = (fxp_acc_t)s->xm_n - (fxp_acc_t)f_n;
    const fxp_acc_t e_term = fxp_rshift_round(e * (fxp_acc_t)cfg->tdc.t_over_tau_e, 30U);
    const fxp_acc_t df = (fxp_acc_t)f_n - (fxp_acc_t)s->f_prev_n;
    /* phi_hat*(F(k)-F(k-1)), rounded to nearest Q16.16 N (ties toward +inf): error <= 2^-17 N */
    const fxp_acc_t df_term = fxp_rshift_round(df * (fxp_acc_t)cfg->tdc.phi_hat, 30U);
    const fxp_acc_t v_term = piston_term(cfg, s, dv);
    const fxp_acc_t feedback = fxp_rshift_round((dxm + e_term) - df_term, s->detune);
    return fxp_clamp64(feedback + v_term, CTL_BRACKET_LIM);
}

/* The monitor's memory in periods: its share keeps e^-4 (< 2 %) of what came before it.
 * osc_shift <= 10 (ecu_init): at most 4096. */
static uint16_t osc_memory(const ecu_config_t *cfg)
{
    return (uint16_t)(4U << cfg->monitor.osc_shift);
}

/* One period of the loop (every ctl_force_loop call, passive path included): the inputs have
 * been clean one period longer; after a memory of them a provisional level is dropped. */
static void osc_clean_age(const ecu_config_t *cfg, ecu_tdc_state_t *s)
{
    if (s->clean_age < (uint16_t)CTL_CLEAN_AGE_MAX) {
        s->clean_age++;
        /* the period of the fault counts 1: clean_age - 1 clean periods after it */
        if (s->clean_age == (osc_memory(cfg) + 1U)) {
            s->detune = s->detune_kept;
        }
    }
}

/* Oscillation monitor, after saturation (u_a = the applied voltage of this period).
 * |du| <= 2 v_max < 2^31 in Q16.16 mV; the share stays in [0, 2^30]: each update moves it a
 * fraction 2^-osc_shift of the way to 0 or 2^30. */
static void osc_monitor(const ecu_config_t *cfg, ecu_tdc_state_t *s, q16_16_t ua_mv)
{
    const fxp_acc_t du = (fxp_acc_t)ua_mv - (fxp_acc_t)s->ua_mv;
    const fxp_acc_t thr = (fxp_acc_t)cfg->monitor.osc_du_thr_mv;
    const fxp_acc_t dup = (fxp_acc_t)s->du_prev_mv;
    bool event = ((du > thr) && (dup < -thr)) || ((du < -thr) && (dup > thr));
    if (s->pos_age < (uint8_t)CTL_AGE_MAX) {
        s->pos_age++;
    }
    if (s->neg_age < (uint8_t)CTL_AGE_MAX) {
        s->neg_age++;
    }
    if (ua_mv >= cfg->monitor.osc_swing_mv) {
        s->pos_age = 0U;
    } else if (ua_mv <= -cfg->monitor.osc_swing_mv) {
        s->neg_age = 0U;
    } else {
        /* inside +/-osc_swing_mv: neither age restarts */
    }
    /* both ends of the swing within the window: every period of a fast swing is an event */
    event = event || ((s->pos_age <= cfg->monitor.osc_window) && (s->neg_age <= cfg->monitor.osc_window));
    const fxp_acc_t target = event ? (fxp_acc_t)FXP_Q30_ONE : 0;
    s->osc_share = (q2_30_t)((fxp_acc_t)s->osc_share
                             + fxp_rshift_round(target - (fxp_acc_t)s->osc_share, cfg->monitor.osc_shift));
    if (s->osc_share > cfg->monitor.osc_trip) {
        const bool clean = (s->clean_age > osc_memory(cfg));
        if (s->detune < cfg->monitor.osc_max_level) {
            s->detune++;
            if (clean) {
                s->detune_kept = s->detune; /* an actuator finding: latched */
            }
        } else if (clean) {
            s->osc_persists = true;     /* the supervisor takes the valve to passive */
        } else {
            /* at the last level on faulty inputs: the input's own checks escalate */
        }
        s->osc_share = 0;
    }
    s->du_prev_mv = (q16_16_t)du;
}

/* Step 4, TDC: u = u_a(k-1) + g * bracket; g <= 2^24 (Q16.16 mV/N), so |g*bracket| < 2^62. */
static fxp_acc_t tdc_voltage(const ecu_config_t *cfg, const ecu_tdc_state_t *s, fxp_acc_t bracket)
{
    const fxp_acc_t du = fxp_rshift_round((fxp_acc_t)cfg->tdc.g_mv_per_n * bracket, 16U);
    return (fxp_acc_t)s->ua_mv + du;
}

/* The voltage whose valve flow equals the piston's own flow: (c/b) vrel, Q16.16 mV.
 * |ol_piston * vrel| < 2^24 * 2^17 = 2^41 (the gain <= 2^24 by ecu_init). */
static fxp_acc_t piston_flow_voltage(const ecu_config_t *cfg, int32_t vrel)
{
    return (fxp_acc_t)cfg->open_loop.ol_piston_mv_per_vcount * (fxp_acc_t)vrel;
}

/* Step 4, open loop: u = (a/b) r + (c/b) vrel. |ol_gain * r| < 2^24 * 2^31 = 2^55. */
static fxp_acc_t open_loop_voltage(const ecu_config_t *cfg, q16_16_t r_n, int32_t vrel)
{
    const fxp_acc_t ur = fxp_rshift_round((fxp_acc_t)cfg->open_loop.ol_gain_mv_per_n * (fxp_acc_t)r_n, 16U);
    return ur + piston_flow_voltage(cfg, vrel);
}

q16_16_t ctl_force_loop(const ecu_config_t *cfg, ecu_tdc_state_t *s, q16_16_t r_n,
                        int16_t f_counts, int32_t vrel, bool *sat)
{
    q16_16_t ua = 0;
    const bool tdc = (cfg->valve.mode == (uint8_t)ECU_MODE_TDC);
    const bool monitor = tdc && (cfg->monitor.osc_max_level > 0U);
    if (monitor) {
        osc_clean_age(cfg, s);
    }
    const bool settling = tdc && cfg->sched.sched_enabled && (s->settle_age < cfg->sched.sched_settle);
    if (settling) {
        /* the estimate settling after a (re)start: bypass open, valve at 0 V (not the follow of
         * an unsettled vrel), the scheduler's history stays empty; on the last settling period
         * the bypass is asked shut and the activation follows */
        s->settle_age++;
        s->strut_active = (s->settle_age >= cfg->sched.sched_settle);
        s->close_age = 0U;
    } else if (tdc && cfg->sched.sched_enabled) {
        if (sched_step(cfg, s, r_n, vrel)) {
            /* back to active: bumpless from the voltage the valve has (the last follow, or 0 V
             * from a road step's window); the bypass shuts first */
            tdc_restart(s, f_counts, vrel, s->ua_mv);
            s->close_age = 0U;
        }
    } else {
        s->strut_active = true;
    }
    const bool closing = (!settling) && s->strut_active && (s->close_age < cfg->sched.bypass_close_periods);
    if (closing) {
        s->close_age++;
    }
    if (settling) {
        tdc_restart(s, f_counts, vrel, 0);
        *sat = false;
    } else if (!s->strut_active || closing) {
        /* passive path (bypass open, no fault), or the bypass still shutting: the valve follows
         * the piston's own flow, so the bypass carries almost none and the strut is nearly
         * force-free; nothing is tracked (a clipped follow is no valve fault: sat = false) and the
         * loop's memory follows the inputs, so the loop starts bumpless from the follow voltage */
        /* ... but 0 V in a road step's window: the estimate's vrel is off by the edge there, and
         * a follow of it is a force the estimate chose, not the road; the open bypass rides it */
        ua = s->step_window ? 0 : (q16_16_t)fxp_clamp64(piston_flow_voltage(cfg, vrel), valve_limit(cfg));
        tdc_restart(s, f_counts, vrel, ua);
        *sat = false;
    } else {
        const q16_16_t f_n = fxp_i32_to_q16((int32_t)f_counts);
        const fxp_acc_t dxm = ref_model_delta(cfg, r_n, s->xm_n);
        const fxp_acc_t dv = (fxp_acc_t)vrel - (fxp_acc_t)s->vrel_prev;
        fxp_acc_t u;
        if (!tdc) {
            u = open_loop_voltage(cfg, r_n, vrel);
        } else {
            u = tdc_voltage(cfg, s, tdc_bracket(cfg, s, dxm, f_n, dv));
        }
        /* Step 5: anti-windup, the estimate of the next step uses the applied value */
        ua = sat_voltage(cfg, u, sat);
        if (monitor) {
            osc_monitor(cfg, s, ua);
        }
        /* Step 6: xm stays within the hull of past r (T/tau_m <= 1), so it fits Q16.16 */
        s->xm_n = fxp_sat32((fxp_acc_t)s->xm_n + dxm);
        s->f_prev_n = f_n;
        s->vrel_prev = vrel;
        s->dv_prev = fxp_sat32(dv);
        s->ua_mv = ua;
    }
    return ua;
}
