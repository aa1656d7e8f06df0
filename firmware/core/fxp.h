/*
 * fxp.h - fixed-point types and saturating helpers of the ECU core.
 *
 * Notation: Qm.n = signed two's complement, m integer bits (sign included), n fraction bits;
 * the real value of raw integer v is v * 2^-n. Type names carry the format, variable names
 * carry the unit (e.g. q16_16_t force_n: Q16.16 newtons).
 *
 * Rounding: every right shift rounds to nearest, ties toward +inf (floor(v + 1/2)).
 * Saturation: every helper that narrows clamps to the target range instead of wrapping.
 * Portability: no signed shifts (implementation-defined / UB in C11, MISRA 10.1); the shift
 * helpers work on the magnitude in unsigned arithmetic, which compilers lower to ASR.
 */
#ifndef FXP_H
#define FXP_H

#include <stdint.h>

typedef int32_t q16_16_t;   /* Q16.16: range [-32768, 32768), step 1.53e-5 */
typedef int32_t q2_30_t;    /* Q2.30:  range [-2, 2), step 9.3e-10; 1.0 = FXP_Q30_ONE */
typedef int64_t fxp_acc_t;  /* wide accumulator for products and sums (Q-format by context) */

#define FXP_Q16_ONE   (65536)
#define FXP_Q30_ONE   (1073741824)

/* Clamp a 64-bit value into int32. Exact for every input. */
static inline int32_t fxp_sat32(fxp_acc_t v)
{
    int32_t r;
    if (v > (fxp_acc_t)INT32_MAX) {
        r = INT32_MAX;
    } else if (v < (fxp_acc_t)INT32_MIN) {
        r = (int32_t)INT32_MIN;
    } else {
        r = (int32_t)v;
    }
    return r;
}

/* Clamp a wide value v into [-lim, lim]; lim >= 0 (any Q-format, v and lim in the same one). */
static inline fxp_acc_t fxp_clamp64(fxp_acc_t v, fxp_acc_t lim)
{
    fxp_acc_t r = v;
    if (v > lim) {
        r = lim;
    } else if (v < -lim) {
        r = -lim;
    } else {
        /* inside: unchanged */
    }
    return r;
}

/* a + b, same Q-format, saturated to int32 (MAXPOS + 1 -> MAXPOS, MAXNEG - 1 -> MAXNEG). */
static inline int32_t fxp_add_sat(int32_t a, int32_t b)
{
    return fxp_sat32((fxp_acc_t)a + (fxp_acc_t)b);
}

/* a - b, same Q-format, saturated to int32 (0 - MAXNEG -> MAXPOS). */
static inline int32_t fxp_sub_sat(int32_t a, int32_t b)
{
    return fxp_sat32((fxp_acc_t)a - (fxp_acc_t)b);
}

/*
 * Arithmetic right shift with round-to-nearest: floor(v / 2^sh + 1/2), 0 <= sh <= 62.
 * Requires |v| < 2^62 so that v + 2^(sh-1) cannot overflow; every caller's operands are
 * bounded well below that (documented at the call site).
 * Branch-free on the magnitude-free offset form: u = v + 2^(sh-1) + 2^63 (mod 2^64) is the
 * rounded value offset into [0, 2^64), so floor(u / 2^sh) = floor((v + 2^(sh-1)) / 2^sh) +
 * 2^(63-sh) exactly (2^sh divides 2^63). q < 2^63 and the offset 2^(63-sh) <= 2^62 are int64:
 * the result is their signed difference, no implementation-defined conversion. On the
 * Cortex-M4 the offset is one add to the high word and the shift three instructions, no branch
 * (issue 17: the branch on the sign and the negated path cost 3-8 instructions per rounding).
 */
static inline fxp_acc_t fxp_rshift_round(fxp_acc_t v, uint8_t sh)
{
    fxp_acc_t r = v;
    if (sh > 0U) {
        const uint64_t half_u = (uint64_t)1U << (uint8_t)(sh - 1U);
        const uint64_t u = ((uint64_t)v + half_u) + ((uint64_t)1U << 63U);
        const uint64_t q = u >> sh;
        const uint64_t off = (uint64_t)1U << (uint8_t)(63U - sh);
        r = (fxp_acc_t)q - (fxp_acc_t)off;
    }
    return r;
}

/*
 * a * b >> sh, rounded, saturated to int32. Q(a) + Q(b) - sh = Q(result).
 * |a*b| <= 2^62 for any int32 pair, so the rounding add cannot overflow.
 * e.g. fxp_mul_sat(q16 force, q30 ratio, 30) -> q16 force.
 */
static inline int32_t fxp_mul_sat(int32_t a, int32_t b, uint8_t sh)
{
    return fxp_sat32(fxp_rshift_round((fxp_acc_t)a * (fxp_acc_t)b, sh));
}

/*
 * Widening multiply-accumulate acc + a*b (no shift, no saturation). Each product is < 2^62 in
 * magnitude; callers bound the number of terms so the sum stays < 2^62 (documented there).
 */
static inline fxp_acc_t fxp_mac(fxp_acc_t acc, int32_t a, int32_t b)
{
    return acc + ((fxp_acc_t)a * (fxp_acc_t)b);
}

/* Q16.16 -> nearest integer, saturated to int16 (the DBC signal range). */
static inline int16_t fxp_q16_to_i16(q16_16_t v)
{
    const int32_t i = (int32_t)fxp_rshift_round((fxp_acc_t)v, 16U);
    int16_t r;
    if (i > (int32_t)INT16_MAX) {
        r = INT16_MAX;
    } else if (i < (int32_t)INT16_MIN) {
        r = INT16_MIN;
    } else {
        r = (int16_t)i;
    }
    return r;
}

/* Integer -> Q16.16, saturated. */
static inline q16_16_t fxp_i32_to_q16(int32_t v)
{
    return fxp_sat32((fxp_acc_t)v * (fxp_acc_t)FXP_Q16_ONE);
}

#endif /* FXP_H */
