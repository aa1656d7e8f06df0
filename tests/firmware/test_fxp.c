/* test_fxp.c - saturating fixed-point helpers: MAXPOS/MAXNEG edges, rounding, widening MAC. */
#include "fw_test.h"
#include "fxp.h"

static void test_sat32_edges(void **state)
{
    (void)state;
    assert_int_equal(fxp_sat32((int64_t)INT32_MAX + 1), INT32_MAX);
    assert_int_equal(fxp_sat32((int64_t)INT32_MIN - 1), INT32_MIN);
    assert_int_equal(fxp_sat32(INT64_MAX), INT32_MAX);
    assert_int_equal(fxp_sat32(INT64_MIN), INT32_MIN);
    assert_int_equal(fxp_sat32(-5), -5);
}

static void test_add_sub_saturate(void **state)
{
    (void)state;
    assert_int_equal(fxp_add_sat(INT32_MAX, 1), INT32_MAX);
    assert_int_equal(fxp_add_sat(INT32_MAX, INT32_MAX), INT32_MAX);
    assert_int_equal(fxp_add_sat(INT32_MIN, -1), INT32_MIN);
    assert_int_equal(fxp_add_sat(INT32_MIN, INT32_MIN), INT32_MIN);
    assert_int_equal(fxp_add_sat(INT32_MIN, INT32_MAX), -1);
    assert_int_equal(fxp_sub_sat(0, INT32_MIN), INT32_MAX);
    assert_int_equal(fxp_sub_sat(INT32_MIN, 1), INT32_MIN);
    assert_int_equal(fxp_sub_sat(INT32_MAX, -1), INT32_MAX);
    assert_int_equal(fxp_sub_sat(3, 5), -2);
}

static void test_clamp(void **state)
{
    (void)state;
    assert_true(fxp_clamp64(INT64_MAX, 10) == 10);
    assert_true(fxp_clamp64(-INT64_MAX, 10) == -10);
    assert_true(fxp_clamp64(-3, 10) == -3);
    assert_true(fxp_clamp64(10, 10) == 10);
    assert_true(fxp_clamp64(-10, 10) == -10);
    assert_true(fxp_clamp64(5, 0) == 0);
}

static void test_rshift_round(void **state)
{
    (void)state;
    /* ties toward +inf, like floor(x + 0.5) */
    assert_int_equal(fxp_rshift_round(3, 1U), 2);     /* 1.5 -> 2 */
    assert_int_equal(fxp_rshift_round(-3, 1U), -1);   /* -1.5 -> -1 */
    assert_int_equal(fxp_rshift_round(-5, 1U), -2);   /* -2.5 -> -2 */
    assert_int_equal(fxp_rshift_round(-7, 2U), -2);   /* -1.75 -> -2 */
    assert_int_equal(fxp_rshift_round(-1, 4U), 0);    /* -0.0625 -> 0 */
    assert_int_equal(fxp_rshift_round(-9, 4U), -1);   /* -0.5625 -> -1 */
    assert_int_equal(fxp_rshift_round(12345, 0U), 12345);
    assert_true(fxp_rshift_round((int64_t)1 << 61, 61U) == 1);
    assert_true(fxp_rshift_round(-((int64_t)1 << 61), 61U) == -1);
    assert_true(fxp_rshift_round(-((int64_t)1 << 62) + 1, 62U) == -1);
}

static void test_mul_sat(void **state)
{
    (void)state;
    /* MAXNEG * MAXNEG = 2^62: the only product that saturates at sh = 31 (Q31 x Q31) */
    assert_int_equal(fxp_mul_sat(INT32_MIN, INT32_MIN, 31U), INT32_MAX);
    assert_int_equal(fxp_mul_sat(INT32_MIN, INT32_MAX, 31U), -INT32_MAX);
    assert_int_equal(fxp_mul_sat(INT32_MAX, INT32_MAX, 31U), INT32_MAX - 1);
    assert_int_equal(fxp_mul_sat(INT32_MAX, INT32_MAX, 0U), INT32_MAX);
    assert_int_equal(fxp_mul_sat(INT32_MIN, INT32_MAX, 0U), INT32_MIN);
    /* Q16.16 1.5 * Q2.30 0.5 -> Q16.16 0.75 */
    assert_int_equal(fxp_mul_sat(3 * FXP_Q16_ONE / 2, FXP_Q30_ONE / 2, 30U), 3 * FXP_Q16_ONE / 4);
    /* rounding: 1 * 1 >> 1 = 0.5 -> 1, -1 * 1 >> 1 = -0.5 -> 0 */
    assert_int_equal(fxp_mul_sat(1, 1, 1U), 1);
    assert_int_equal(fxp_mul_sat(-1, 1, 1U), 0);
}

static void test_mac(void **state)
{
    (void)state;
    /* the LQR worst case: 4 terms of MAXPOS gain x MAXNEG count stay exact in int64 */
    int64_t acc = 0;
    for (int i = 0; i < 4; i++) {
        acc = fxp_mac(acc, INT32_MAX, INT16_MIN);
    }
    assert_true(acc == 4 * (int64_t)INT32_MAX * (int64_t)INT16_MIN);
    assert_true(fxp_mac(10, -3, 4) == -2);
    assert_true(fxp_mac(0, INT32_MAX, INT32_MIN) == (int64_t)INT32_MAX * (int64_t)INT32_MIN);
    assert_true(fxp_mac(0, INT32_MIN, INT32_MIN) == ((int64_t)1 << 62));
}

static void test_conversions(void **state)
{
    (void)state;
    assert_int_equal(fxp_q16_to_i16(INT32_MAX), INT16_MAX);
    assert_int_equal(fxp_q16_to_i16(INT32_MIN), INT16_MIN);
    assert_int_equal(fxp_q16_to_i16(FXP_Q16_ONE / 2), 1);
    assert_int_equal(fxp_q16_to_i16(-FXP_Q16_ONE / 2), 0);
    assert_int_equal(fxp_q16_to_i16(-FXP_Q16_ONE / 2 - 1), -1);
    assert_int_equal(fxp_q16_to_i16(-1234 * FXP_Q16_ONE), -1234);
    assert_int_equal(fxp_i32_to_q16(-32768), INT32_MIN);
    assert_int_equal(fxp_i32_to_q16(32768), INT32_MAX);
    assert_int_equal(fxp_i32_to_q16(-32769), INT32_MIN);
    assert_int_equal(fxp_i32_to_q16(7), 7 * FXP_Q16_ONE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sat32_edges), cmocka_unit_test(test_add_sub_saturate),
        cmocka_unit_test(test_clamp), cmocka_unit_test(test_rshift_round),
        cmocka_unit_test(test_mul_sat), cmocka_unit_test(test_mac),
        cmocka_unit_test(test_conversions),
    };
    return cmocka_run_group_tests_name("fxp", tests, NULL, NULL);
}
