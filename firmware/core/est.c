/*
 * est.c - fixed-point steady-state Kalman filter (est.h, docs/estimator.md "Fixed-point core").
 *
 * Every product is int32 x int32 into an int64 accumulator (fxp_mac); each row is rounded to
 * nearest once (fxp_rshift_round) and saturated to int32 when stored. The bound of every sum is
 * written next to it; est_init enforces the coefficient row sums those bounds assume.
 * The Python golden model plant_sim/control/est_golden.py mirrors this file operation for
 * operation and is tested bit-identical against it (tests/vectors/est).
 */
#include "est.h"

#define EST_C_FRAC     (28U)   /* delag, C, D, H: Q4.28 */
#define EST_M_FRAC     (26U)   /* M: Q6.26 */
#define EST_PHI_FRAC   (30U)   /* Phi - I, Gam, E: Q2.30 */
#define EST_LIFT_FRAC  (24U)   /* kt, bt: Q8.24 N per count */
#define EST_D_FRAC     (12U)   /* d: Q20.12 N */
#define EST_Y_FRAC     (16U)   /* de-lagged readings, innovations, z: Q16.16 counts */
#define EST_LIFT_ONE   (16777216)   /* 1.0 in Q8.24 */
/* Row sums of |coefficients| must stay below 2^31 raw: with |operand| <= 2^31 the sum of the
 * products is then < 2^62, the bound fxp_rshift_round needs. The lift-off row (kt, 2 bt) below
 * 2^30: its sum gets F0 (< 2^55) added. */
#define EST_ROW_LIM    (INT64_C(2147483648))   /* 2^31 */
#define EST_LIFT_LIM   (INT64_C(1073741824))   /* 2^30 */

static fxp_acc_t abs64(int32_t v)
{
    const fxp_acc_t w = (fxp_acc_t)v;
    return (w < 0) ? -w : w;
}

/* Sum of |v[i]|, n <= EST_NZ terms of <= 2^31: < 2^35, exact. */
static fxp_acc_t row_l1(const int32_t v[], uint8_t n)
{
    fxp_acc_t s = 0;
    for (uint8_t i = 0U; i < n; i++) {
        s += abs64(v[i]);
    }
    return s;
}

/* Scaling and overflow: sums of at most 9 magnitudes < 2^31 each (< 2^35), exact in int64. */
static bool config_ok(const est_config_t *cfg)
{
    bool ok = true;
    for (uint8_t i = 0U; i < EST_NY; i++) {
        const fxp_acc_t c = row_l1(cfg->c_q28[i], (uint8_t)EST_NZ) + abs64(cfg->d_q28[i]);
        ok = ok && (c < EST_ROW_LIM) && (cfg->delag_q28[i] >= 0);
    }
    for (uint8_t j = 0U; j < EST_NZ; j++) {
        ok = ok && (row_l1(cfg->m_q26[j], (uint8_t)EST_NY) < EST_ROW_LIM);
    }
    for (uint8_t j = 0U; j < EST_NX; j++) {
        /* Gam multiplies F_in and f0: counted twice */
        const fxp_acc_t p = row_l1(cfg->phi_q30[j], (uint8_t)EST_NX) + (2 * abs64(cfg->gam_q30[j]));
        ok = ok && (p < EST_ROW_LIM);
    }
    ok = ok && ((abs64(cfg->kt_q24) + (2 * abs64(cfg->bt_q24))) < EST_LIFT_LIM);
    ok = ok && (cfg->f0_static_n >= 0);
    return ok;
}

est_status_t est_check(const est_config_t *cfg)
{
    est_status_t st = EST_ERR_NULL;
    if (cfg != NULL) {
        st = config_ok(cfg) ? EST_OK : EST_ERR_CONFIG;
    }
    return st;
}

est_status_t est_init(const est_config_t *cfg, est_state_t *s)
{
    est_status_t st = EST_OK;
    if ((cfg == NULL) || (s == NULL)) {
        st = EST_ERR_NULL;
    } else {
        for (uint8_t i = 0U; i < EST_NZ; i++) {
            s->z[i] = 0;
            s->post[i] = 0;
        }
        for (uint8_t i = 0U; i < EST_NY; i++) {
            s->y_prev[i] = 0;
            s->innov[i] = 0;
        }
        s->started = false;
        st = est_check(cfg);
    }
    return st;
}

/* Scaling and overflow: |pA - pB| <= 65535 counts, times ap_lsb (Q16.16 N per count, < 2^31)
 * < 2^47; the product is Q16.16 N, saturated to int32 (+-32768 N). */
q16_16_t est_force_n(const est_config_t *cfg, uint16_t p_a_counts, uint16_t p_b_counts)
{
    q16_16_t f = 0;
    if (cfg != NULL) {
        const int32_t dp = (int32_t)p_a_counts - (int32_t)p_b_counts;
        f = fxp_sat32((fxp_acc_t)dp * (fxp_acc_t)cfg->ap_lsb_q16);
    }
    return f;
}

/* Dot products of the filter's short rows, written out: the loops compiled as loops cost a
 * compare and a branch per product on the Cortex-M4 (5 instructions instead of 3). Integer sums
 * within the bounds written at each caller: exact in any order. */
_Static_assert((EST_NY == 3U) && (EST_NX == 4U) && (EST_Z_W == (EST_NX + 3U)),
               "dot3 / dot4: rows of M (EST_NY), Phi (EST_NX), C without w (EST_NX + 3)");

static fxp_acc_t dot3(const int32_t a[3], const int32_t b[3])
{
    return fxp_mac(fxp_mac(fxp_mac(0, a[0], b[0]), a[1], b[1]), a[2], b[2]);
}

static fxp_acc_t dot4(const int32_t a[4], const int32_t b[4])
{
    return fxp_mac(fxp_mac(fxp_mac(fxp_mac(0, a[0], b[0]), a[1], b[1]), a[2], b[2]), a[3], b[3]);
}

/* int64 -> int32 saturation that records a clip in *sat (fxp_sat32's result). One test: v is in
 * int32 iff v + 2^31, taken modulo 2^64, is below 2^32 (the usual case: no clip, one compare of
 * the high word instead of fxp_sat32's two 64-bit compares and a third for the note). */
static int32_t sat_note(fxp_acc_t v, bool *sat)
{
    int32_t r;
    if (((uint64_t)v + (uint64_t)0x80000000U) <= (uint64_t)0xFFFFFFFFU) {
        r = (int32_t)v;
    } else {
        r = (v < 0) ? (int32_t)INT32_MIN : INT32_MAX;
        *sat = true;
    }
    return r;
}

/*
 * Lift-off term d(z) = max(0, kt x3 + bt (x4 - w) - F0), Q20.12 N (0 with lift_off off).
 * Scaling and overflow: kt, bt Q8.24 N per count times Q16.16 counts = Q40 N;
 * |x3| <= 2^31, |x4 - w| <= 2^32, |kt| + 2|bt| < 2^30 (config_ok) -> |kt x3 + bt (x4 - w)| < 2^61;
 * F0 (Q16.16 N, < 2^31) times 2^24 < 2^55; sum < 2^62. Rounded to Q20.12 (shift 28): < 2^34,
 * saturated to int32 (+-524288 N; the physical tyre force is below 2^17 N).
 */
static int32_t lift_term(const est_config_t *cfg, const q16_16_t z[EST_NZ], bool *sat)
{
    int32_t d = 0;
    if (cfg->lift_off) {
        const fxp_acc_t rel = (fxp_acc_t)z[EST_Z_X4] - (fxp_acc_t)z[EST_Z_W];
        fxp_acc_t acc = (fxp_acc_t)cfg->kt_q24 * (fxp_acc_t)z[EST_Z_X3];
        acc += (fxp_acc_t)cfg->bt_q24 * rel;
        acc -= (fxp_acc_t)cfg->f0_static_n * (fxp_acc_t)EST_LIFT_ONE;
        if (acc > 0) {
            d = sat_note(fxp_rshift_round(acc, (uint8_t)((EST_LIFT_FRAC + EST_Y_FRAC) - EST_D_FRAC)), sat);
        }
    }
    return d;
}

/*
 * De-lagged reading y~ = y + c (y - y_prev), Q16.16 counts (int64).
 * Scaling and overflow: |y - y_prev| <= 2^16 counts times c (Q4.28, < 2^31) < 2^47 in Q28,
 * rounded to Q16.16 (shift 12) < 2^35; y in Q16.16 <= 2^31: |y~| < 2^36.
 */
static fxp_acc_t delag(int32_t c_q28, int16_t y, int16_t y_prev)
{
    /* |dy| <= 2^16: int32, so the product is one 32 x 32 -> 64 multiply */
    const int32_t dy = (int32_t)y - (int32_t)y_prev;
    const fxp_acc_t lead = fxp_rshift_round((fxp_acc_t)dy * (fxp_acc_t)c_q28, (uint8_t)(EST_C_FRAC - EST_Y_FRAC));
    return ((fxp_acc_t)y * (fxp_acc_t)FXP_Q16_ONE) + lead;
}

/*
 * Innovation e_i = y~_i - (C_i z- + D_i F + H_i d), Q16.16 sensor counts, saturated to int32.
 * Scaling and overflow: C, D Q4.28 times Q16.16 -> Q44; row sum |C_i| + |D_i| < 2^31 (config_ok)
 * with |z|, |F| <= 2^31 -> < 2^62, rounded to Q16.16 (shift 28) < 2^34. H Q4.28 times d Q20.12
 * -> Q40, one product < 2^62, rounded (shift 24) < 2^38 (skipped when d = 0, exact). |y~| < 2^36:
 * the difference < 2^39.
 */
static void innovation(const est_config_t *cfg, const q16_16_t z[EST_NZ], const fxp_acc_t y_fast[EST_NY],
                       q16_16_t f_n, int32_t d_q12, int32_t e[EST_NY], bool *sat)
{
    for (uint8_t i = 0U; i < EST_NY; i++) {
        /* z[EST_Z_W] of the prior is 0 (w is white, predicted 0): its column adds nothing */
        fxp_acc_t acc = dot4(&cfg->c_q28[i][0], &z[0]) + dot3(&cfg->c_q28[i][EST_NX], &z[EST_NX]);
        acc = fxp_mac(acc, cfg->d_q28[i], f_n);
        fxp_acc_t pred = fxp_rshift_round(acc, (uint8_t)EST_C_FRAC);
        if (d_q12 != 0) {
            pred += fxp_rshift_round((fxp_acc_t)cfg->h_q28[i] * (fxp_acc_t)d_q12,
                                     (uint8_t)((EST_C_FRAC + EST_D_FRAC) - EST_Y_FRAC));
        }
        e[i] = sat_note(y_fast[i] - pred, sat);
    }
}

/*
 * Update z+_j = z-_j + M_j e, Q16.16 counts, saturated.
 * Scaling and overflow: M Q6.26 times e Q16.16 -> Q42; row sum |M_j| < 2^31 (config_ok) with
 * |e| <= 2^31 -> < 2^62, rounded to Q16.16 (shift 26) < 2^36; plus |z-| <= 2^31.
 */
static void correct(const est_config_t *cfg, est_state_t *s, const int32_t e[EST_NY], bool *sat)
{
    for (uint8_t j = 0U; j < EST_NZ; j++) {
        const fxp_acc_t acc = dot3(cfg->m_q26[j], e);
        const fxp_acc_t dz = fxp_rshift_round(acc, (uint8_t)EST_M_FRAC);
        s->post[j] = sat_note((fxp_acc_t)s->z[j] + dz, sat);
    }
}

/*
 * Predict x-_i = x+_i + (Phi - I)_i x+ + Gam_i (F_in + f0+) + E_i d(z+), Q16.16 counts, saturated;
 * b_s, b_u, f0 unchanged, w = 0 (the structure in est.h).
 * Scaling and overflow: Phi - I, Gam Q2.30 times Q16.16 -> Q46; row sum |Phi_i| + 2|Gam_i| < 2^31
 * (config_ok) with |x+|, |F_in|, |f0| <= 2^31 -> < 2^62, rounded (shift 30) < 2^32. E Q2.30 times
 * d Q20.12 -> Q42, one product < 2^62, rounded (shift 26) < 2^36 (skipped when d = 0, exact).
 * Sum with |x+| <= 2^31: < 2^37.
 */
static void predict(const est_config_t *cfg, est_state_t *s, q16_16_t f_in_n, int32_t d_q12, bool *sat)
{
    for (uint8_t i = 0U; i < EST_NX; i++) {
        fxp_acc_t acc = dot4(cfg->phi_q30[i], s->post);
        acc = fxp_mac(acc, cfg->gam_q30[i], f_in_n);
        acc = fxp_mac(acc, cfg->gam_q30[i], s->post[EST_Z_F0]);
        fxp_acc_t dz = fxp_rshift_round(acc, (uint8_t)EST_PHI_FRAC);
        if (d_q12 != 0) {
            dz += fxp_rshift_round((fxp_acc_t)cfg->e_q30[i] * (fxp_acc_t)d_q12,
                                   (uint8_t)((EST_PHI_FRAC + EST_D_FRAC) - EST_Y_FRAC));
        }
        s->z[i] = sat_note((fxp_acc_t)s->post[i] + dz, sat);
    }
    for (uint8_t i = EST_NX; i < EST_Z_W; i++) {
        s->z[i] = s->post[i];
    }
    s->z[EST_Z_W] = 0;
}

/* Scaling and overflow: Q16.16 counts -> nearest count (|c| <= 2^15, exact), clamped to int16
 * (only +32768 can clip: the rounding of a value within 2^-17 of the Q16.16 rail), a clip noted. */
static void output(const est_state_t *s, int16_t x_hat_counts[EST_NX], bool *sat)
{
    for (uint8_t i = 0U; i < EST_NX; i++) {
        fxp_acc_t c = fxp_rshift_round((fxp_acc_t)s->post[i], (uint8_t)EST_Y_FRAC);
        if (c > (fxp_acc_t)INT16_MAX) {
            c = (fxp_acc_t)INT16_MAX;
            *sat = true;
        }
        x_hat_counts[i] = (int16_t)c;
    }
}

est_status_t est_step(const est_config_t *cfg, est_state_t *s, const est_meas_t *y,
                      q16_16_t f_meas_n, q16_16_t f_in_n, int16_t x_hat_counts[EST_NX])
{
    est_status_t st = EST_ERR_NULL;
    if ((cfg != NULL) && (s != NULL) && (y != NULL) && (x_hat_counts != NULL)) {
        bool sat = false;
        const int16_t yr[EST_NY] = { y->body_accel, y->wheel_accel, y->travel };
        if (!s->started) {
            /* each sensor's low-pass starts at its first reading: no lead on the first sample */
            for (uint8_t i = 0U; i < EST_NY; i++) {
                s->y_prev[i] = yr[i];
            }
            s->started = true;
        }
        fxp_acc_t y_fast[EST_NY];
        for (uint8_t i = 0U; i < EST_NY; i++) {
            y_fast[i] = delag(cfg->delag_q28[i], yr[i], s->y_prev[i]);
            s->y_prev[i] = yr[i];
        }
        innovation(cfg, s->z, y_fast, f_meas_n, lift_term(cfg, s->z, &sat), s->innov, &sat);
        correct(cfg, s, s->innov, &sat);
        output(s, x_hat_counts, &sat);
        predict(cfg, s, f_in_n, lift_term(cfg, s->post, &sat), &sat);
        st = sat ? EST_SATURATED : EST_OK;
    }
    return st;
}
