/*
 * sens.c - sensor-health monitor (sens.h, docs/sensor-monitor.md). Integer comparisons and
 * saturating counters only; the golden model plant_sim/control/sens_golden.py mirrors it
 * operation for operation (tests/vectors/sens).
 */
#include "sens.h"

/* n + 1 while cond holds (saturating at UINT16_MAX: a latched verdict needs no wrap), else 0. */
static uint16_t count_if(bool cond, uint16_t n)
{
    uint16_t r = 0U;
    if (cond) {
        r = (n < UINT16_MAX) ? (uint16_t)(n + 1U) : n;
    }
    return r;
}

/* |v| of an int32 in int64: exact for INT32_MIN. */
static int64_t abs_wide(int32_t v)
{
    const int64_t w = (int64_t)v;
    return (w < 0) ? -w : w;
}

static bool thresholds_ok(const sens_config_t *cfg)
{
    bool ok = (cfg->drift_periods >= 1U);
    for (uint8_t i = 0U; i < SENS_NCH; i++) {
        ok = ok && (cfg->rail[i] >= 1) && (cfg->stuck_repeats[i] >= 1U) && (cfg->sat_periods[i] >= 1U);
    }
    for (uint8_t i = 0U; i < SENS_NBIAS; i++) {
        ok = ok && (cfg->bias_limit_q16[i] > 0);
    }
    return ok;
}

sens_status_t sens_init(const sens_config_t *cfg, sens_state_t *s)
{
    sens_status_t st = SENS_OK;
    if ((cfg == NULL) || (s == NULL)) {
        st = SENS_ERR_NULL;
    } else {
        for (uint8_t i = 0U; i < SENS_NCH; i++) {
            s->last[i] = 0;
            s->repeats[i] = 0U;
            s->at_rail[i] = 0U;
            s->why[i] = 0U;
        }
        for (uint8_t i = 0U; i < SENS_NBIAS; i++) {
            s->beyond[i] = 0U;
        }
        s->started = false;
        if (!thresholds_ok(cfg)) {
            st = SENS_ERR_CONFIG;
        }
    }
    return st;
}

sens_status_t sens_step(const sens_config_t *cfg, sens_state_t *s, const est_meas_t *y,
                        const est_state_t *est, uint8_t *faulty)
{
    sens_status_t st = SENS_ERR_NULL;
    if ((cfg != NULL) && (s != NULL) && (y != NULL) && (est != NULL) && (faulty != NULL)) {
        int16_t yr[SENS_NCH];
        yr[SENS_CH_BODY] = y->body_accel;
        yr[SENS_CH_WHEEL] = y->wheel_accel;
        yr[SENS_CH_TRAVEL] = y->travel;
        uint8_t mask = 0U;
        for (uint8_t i = 0U; i < SENS_NCH; i++) {
            const int32_t v = (int32_t)yr[i];
            const bool rail = (((v < 0) ? -v : v) >= (int32_t)cfg->rail[i]);
            s->at_rail[i] = count_if(rail, s->at_rail[i]);
            s->repeats[i] = count_if(s->started && (!rail) && (yr[i] == s->last[i]), s->repeats[i]);
            s->last[i] = yr[i];
            if (s->repeats[i] >= cfg->stuck_repeats[i]) {
                s->why[i] |= (uint8_t)SENS_WHY_STUCK;
            }
            if (s->at_rail[i] >= cfg->sat_periods[i]) {
                s->why[i] |= (uint8_t)SENS_WHY_SATURATED;
            }
            if (i < SENS_NBIAS) {
                const bool out = (abs_wide(est->post[EST_Z_BS + i]) > (int64_t)cfg->bias_limit_q16[i]);
                s->beyond[i] = count_if(out, s->beyond[i]);
                if (s->beyond[i] >= cfg->drift_periods) {
                    s->why[i] |= (uint8_t)SENS_WHY_DRIFT;
                }
            }
            if (s->why[i] != 0U) {
                mask |= (uint8_t)(1U << i);
            }
        }
        s->started = true;
        *faulty = mask;
        st = (mask != 0U) ? SENS_FAULT : SENS_OK;
    }
    return st;
}
