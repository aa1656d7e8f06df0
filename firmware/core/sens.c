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

static bool thresholds_ok(const sens_config_t *cfg)
{
    bool ok = (cfg->drift_periods >= 1U);
    for (uint8_t i = 0U; i < SENS_NCH; i++) {
        ok = ok && (cfg->rail[i] >= 1) && (cfg->rail_lo[i] < cfg->rail[i]) && (cfg->stuck_repeats[i] >= 1U)
             && (cfg->sat_repeats[i] >= 1U);
    }
    for (uint8_t i = 0U; i < SENS_NBIAS; i++) {
        ok = ok && (cfg->bias_limit_q16[i] > 0);
    }
    return ok && (cfg->psum_lo >= 0) && (cfg->psum_lo <= cfg->psum_hi) && (cfg->psum_dev_q >= 0)
           && (cfg->psum_learn_log2 <= SENS_PSUM_LEARN_LOG2_MAX);
}

sens_status_t sens_check(const sens_config_t *cfg)
{
    sens_status_t st = SENS_ERR_NULL;
    if (cfg != NULL) {
        st = thresholds_ok(cfg) ? SENS_OK : SENS_ERR_CONFIG;
    }
    return st;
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
            s->why[i] = 0U;
        }
        for (uint8_t i = 0U; i < SENS_NDRIFT; i++) {
            s->beyond[i] = 0U;
        }
        s->psum_acc = 0;
        s->psum_n = 0U;
        s->started = false;
        st = sens_check(cfg);
    }
    return st;
}

/* One reading: repeats of the same value counted; at the rail (v >= rail or v <= rail_lo) sat_repeats of them
 * are "saturated", off it stuck_repeats are "stuck". Returns the channel's reasons so far
 * (latched). The reasons live in a local, stored once: a uint8_t store may alias any object, so
 * updating s->why in place would make the compiler load every later field again. */
static inline uint8_t check_reading(const sens_config_t *cfg, sens_state_t *s, uint8_t i, int32_t v)
{
    const bool at_rail = (v >= (int32_t)cfg->rail[i]) || (v <= (int32_t)cfg->rail_lo[i]);
    const uint16_t n = count_if(s->started && (v == s->last[i]), s->repeats[i]);
    const uint16_t bound = at_rail ? cfg->sat_repeats[i] : cfg->stuck_repeats[i];
    const uint8_t reason = at_rail ? (uint8_t)SENS_WHY_SATURATED : (uint8_t)SENS_WHY_STUCK;
    uint8_t why = s->why[i];
    if (n >= bound) {
        why |= reason;
    }
    s->repeats[i] = n;
    s->last[i] = v;
    s->why[i] = why;
    return why;
}

/* One bias estimate (Q16.16 counts): beyond +-limit for drift_periods in a row is "drift". */
static void check_bias(const sens_config_t *cfg, sens_state_t *s, uint8_t i, q16_16_t b)
{
    const int32_t lim = cfg->bias_limit_q16[i];
    const uint16_t n = count_if((b > lim) || (b < -lim), s->beyond[i]);
    s->beyond[i] = n;
    if (n >= cfg->drift_periods) {
        s->why[i] |= (uint8_t)SENS_WHY_DRIFT;
    }
}

/* The chamber pressures' sum against the supply: a symmetric servo valve's chambers read
 * pA,B = (Ps +- Pl)/2, so pA + pB = Ps whatever the load; one transducer's offset moves the sum
 * by its own size (the pair's force, Ap (pA - pB), moves as much). The ECU does not measure the
 * supply, which its regulation keeps in a band far wider than the transducers' offsets, so the
 * reference is learned: the mean of the first 2^psum_learn_log2 fresh sums after sens_init (acc,
 * in 2^-n counts; no verdict before). Then a sum off it by more than psum_dev_q, or a reference
 * outside psum_lo..psum_hi (an offset beyond the supply's band from the start), for drift_periods
 * in a row is "drift" on both pressure channels (the sum does not say which one).
 * Scaling and overflow: pA + pB <= 131070 < 2^17; acc and sum x 2^n <= 2^12 x 131070 < 2^30, int32. */
static void check_psum(const sens_config_t *cfg, sens_state_t *s, uint16_t p_a, uint16_t p_b)
{
    const int32_t sum = (int32_t)p_a + (int32_t)p_b;
    const uint16_t window = (uint16_t)(1U << cfg->psum_learn_log2);
    if (s->psum_n < window) {
        s->psum_acc += sum;
        s->psum_n++;
    } else {
        const int32_t ref = s->psum_acc / (int32_t)window;
        const int32_t dev = (sum * (int32_t)window) - s->psum_acc;
        const bool off = (ref < cfg->psum_lo) || (ref > cfg->psum_hi) || (dev > cfg->psum_dev_q)
                         || (dev < -cfg->psum_dev_q);
        const uint16_t n = count_if(off, s->beyond[SENS_DRIFT_PSUM]);
        s->beyond[SENS_DRIFT_PSUM] = n;
        if (n >= cfg->drift_periods) {
            s->why[SENS_CH_PRESS_A] |= (uint8_t)SENS_WHY_DRIFT;
            s->why[SENS_CH_PRESS_B] |= (uint8_t)SENS_WHY_DRIFT;
        }
    }
}

sens_status_t sens_step(const sens_config_t *cfg, sens_state_t *s, const est_meas_t *y,
                        const sens_press_t *p, const est_state_t *est, uint8_t *faulty)
{
    sens_status_t st = SENS_ERR_NULL;
    if ((cfg != NULL) && (s != NULL) && (y != NULL) && (p != NULL) && (est != NULL) && (faulty != NULL)) {
        uint8_t mask = 0U;
        const bool fresh = p->fresh;
        check_bias(cfg, s, SENS_CH_BODY, est->post[EST_Z_BS]);
        check_bias(cfg, s, SENS_CH_WHEEL, est->post[EST_Z_BS + 1U]);
        if (fresh) {
            check_psum(cfg, s, p->p_a_counts, p->p_b_counts);
        }
        /* est_meas_t's order, then the pressures, is the channels' (SENS_CH_*): one loop, one copy
         * of the check; the pressures only from a fresh frame */
        const int32_t yr[SENS_NCH] = { y->body_accel, y->wheel_accel, y->travel, (int32_t)p->p_a_counts,
                                       (int32_t)p->p_b_counts };
        const uint8_t n = fresh ? (uint8_t)SENS_NCH : (uint8_t)SENS_CH_PRESS_A;
        for (uint8_t i = 0U; i < n; i++) {
            if (check_reading(cfg, s, i, yr[i]) != 0U) {
                mask |= (uint8_t)(1U << i);
            }
        }
        for (uint8_t i = n; i < SENS_NCH; i++) {
            if (s->why[i] != 0U) {
                mask |= (uint8_t)(1U << i);   /* not read: its latched reasons */
            }
        }
        s->started = true;
        *faulty = mask;
        st = (mask != 0U) ? SENS_FAULT : SENS_OK;
    }
    return st;
}
