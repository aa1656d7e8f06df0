/*
 * sup.c - supervisor: INIT -> ACTIVE -> DEGRADED -> FAILSAFE (-> ACTIVE after qualification;
 * not after an oscillation the monitor could not stop: that latches until ecu_init).
 * Bounded reaction: invalid inputs are detected within the row timeout, and the ramp reaches
 * 0 V in at most ceil(v_max_mv / ramp_mv_per_step) steps.
 */
#include "sup.h"
#include "ctl.h"

static void count_fault_entry(ecu_t *ecu)
{
    if (ecu->fault_count < UINT8_MAX) {
        ecu->fault_count++;
    }
}

/* Qualification: inputs valid without interruption for qual_us, on a CAN controller that is not
 * error passive (a sick bus does not qualify; an ACTIVE ECU is watched by its inputs' checks). */
static bool qualified(ecu_t *ecu, bool inputs_ok, uint32_t now_us)
{
    bool q = false;
    if ((!inputs_ok) || ecu->health.error_passive) {
        ecu->qualifying = false;
    } else if (!ecu->qualifying) {
        ecu->qualifying = true;
        ecu->qual_start_us = now_us;
    } else {
        q = ((uint32_t)(now_us - ecu->qual_start_us) >= ecu->cfg->supervisor.qual_us);
    }
    return q;
}

/* Bumpless (re)start of the force loop from the voltage the valve has now and the force the
 * strut has now (the bypass was open: xm = F, F(-1) = F). ctl_reset starts the ride
 * scheduler at the active strut. */
static void enter_active(ecu_t *ecu, q16_16_t ua_mv)
{
    ctl_reset(&ecu->tdc, ecu->f_counts, ctl_vrel(ecu->x_counts[1], ecu->x_counts[3]), ua_mv);
    ecu->state = (uint8_t)ECU_STATE_ACTIVE;
}

void sup_transition(ecu_t *ecu, bool inputs_ok, uint32_t now_us)
{
    const bool q = qualified(ecu, inputs_ok, now_us);
    switch (ecu->state) {
    case (uint8_t)ECU_STATE_ACTIVE:
        if ((!inputs_ok) || ecu->tdc.osc_persists) {
            ecu->state = (uint8_t)ECU_STATE_DEGRADED;
            count_fault_entry(ecu);
        }
        break;
    case (uint8_t)ECU_STATE_DEGRADED:
        if (q && (!ecu->tdc.osc_persists)) {
            enter_active(ecu, ecu->u_mv);
        }
        break;
    default: /* INIT, FAILSAFE: valve at 0 V */
        if (q && (!ecu->tdc.osc_persists)) {
            enter_active(ecu, 0);
        }
        break;
    }
}

/* One ramp step of |u| toward 0 (never overshoots through 0). */
static q16_16_t ramp_toward_zero(q16_16_t u_mv, int32_t ramp_mv)
{
    const q16_16_t step = fxp_i32_to_q16(ramp_mv);
    q16_16_t r;
    if (u_mv > step) {
        r = u_mv - step;
    } else if (u_mv < -step) {
        r = u_mv + step;
    } else {
        r = 0;
    }
    return r;
}

void sup_output(ecu_t *ecu)
{
    const ecu_config_t *cfg = ecu->cfg;
    bool sat = false;
    ecu->r_n = 0;
    switch (ecu->state) {
    case (uint8_t)ECU_STATE_ACTIVE:
        ecu->r_n = ctl_lqr(cfg, ecu->x_counts, &sat);
        if (sat) {
            ecu->fault_flags |= ECU_FAULT_FORCE_SAT;
        }
        ctl_observe_tyre(cfg, &ecu->tdc, ecu->x_counts[2]);
        ctl_observe_wheel(cfg, &ecu->tdc, ecu->est.innov[1]);
        ecu->u_mv = ctl_force_loop(cfg, &ecu->tdc, ecu->r_n, ecu->f_counts,
                                   ctl_vrel(ecu->x_counts[1], ecu->x_counts[3]), &sat);
        if (sat) {
            ecu->fault_flags |= ECU_FAULT_VALVE_SAT;
        }
        break;
    case (uint8_t)ECU_STATE_DEGRADED:
        ecu->fault_flags |= ECU_FAULT_RAMP;
        ecu->u_mv = ramp_toward_zero(ecu->u_mv, cfg->supervisor.ramp_mv_per_step);
        if (ecu->u_mv == 0) {
            ecu->state = (uint8_t)ECU_STATE_FAILSAFE;
            count_fault_entry(ecu);
        }
        break;
    default: /* INIT, FAILSAFE */
        ecu->u_mv = 0;
        break;
    }
    /* bypass closed only for the active strut; every other state, and a passive-path request of
     * the ride scheduler, leaves the solenoid de-energised (bypass open) this very step */
    ecu->strut_active = (ecu->state == (uint8_t)ECU_STATE_ACTIVE) && ctl_strut_active(&ecu->tdc);
    /* the monitor's findings describe the actuator: reported in every window, in every state;
     * a level learnt on faulty inputs is provisional and not an actuator finding */
    if (ecu->tdc.detune_kept > 0U) {
        ecu->fault_flags |= ECU_FAULT_DETUNED;
    }
    if (ecu->tdc.osc_persists) {
        ecu->fault_flags |= ECU_FAULT_OSC_PERSISTS;
    }
}

uint8_t sup_loop_mode(const ecu_t *ecu)
{
    uint8_t m = (uint8_t)ECU_MODE_PASSIVE;
    if (ecu->state == (uint8_t)ECU_STATE_ACTIVE) {
        m = ecu->cfg->valve.mode;
    }
    return m;
}
