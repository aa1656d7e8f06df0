/* test_tick.c - RIG_Tick decoding and the tick-index unwrap shared by the lockstep ports. */
#include "fw_test.h"
#include "tick.h"

static ecu_frame_t tick_frame(uint16_t k)
{
    /* the contract, stated here: RIG_Tick = 0x7F0, DLC 2, TICK_Index 16 bits little endian */
    ecu_frame_t f = { .id = 0x7F0U, .dlc = 2U, .data = { (uint8_t)(k & 0xFFU), (uint8_t)(k >> 8) } };
    return f;
}

static void test_index_of_a_tick_frame(void **state)
{
    (void)state;
    uint16_t idx = 7U;
    ecu_frame_t f = tick_frame(0xBEEFU);
    assert_true(ecu_tick_index(&f, &idx));
    assert_int_equal(idx, 0xBEEFU);
    f = tick_frame(0U);
    assert_true(ecu_tick_index(&f, &idx));
    assert_int_equal(idx, 0U);
}

static void test_other_frames_are_not_ticks(void **state)
{
    (void)state;
    uint16_t idx = 7U;
    ecu_frame_t f = tick_frame(5U);
    f.dlc = 1U;                                     /* short */
    assert_false(ecu_tick_index(&f, &idx));
    f.dlc = 8U;                                     /* long: not the DBC's DLC either */
    assert_false(ecu_tick_index(&f, &idx));
    f = tick_frame(5U);
    f.id = SUSPENSION_PLANT_CHASSIS_FRAME_ID;       /* another ID */
    assert_false(ecu_tick_index(&f, &idx));
    assert_int_equal(idx, 7U);                      /* untouched */
    f = tick_frame(5U);
    assert_false(ecu_tick_index(NULL, &idx));
    assert_false(ecu_tick_index(&f, NULL));
}

static void test_extend_forward_across_the_16_bit_wrap(void **state)
{
    (void)state;
    uint32_t count = 0U;
    for (uint32_t k = 1U; k <= 200000U; k++) {       /* three wraps of TICK_Index, step 1 */
        count = ecu_tick_extend(count, (uint16_t)(k & 0xFFFFU));
        assert_int_equal(count, k);
    }
    assert_int_equal(ecu_tick_extend(65535U, 0U), 65536U);
    assert_int_equal(ecu_tick_extend(65530U, 3U), 65539U);          /* a gap across the wrap */
    assert_int_equal(ecu_tick_extend(100U, (uint16_t)(100U + 32767U)), 100U + 32767U);   /* largest forward step */
}

static void test_extend_backwards_and_repeats(void **state)
{
    (void)state;
    assert_int_equal(ecu_tick_extend(1000U, 1000U), 1000U);        /* a repeat stays */
    assert_int_equal(ecu_tick_extend(1000U, 999U), 999U);          /* one back */
    assert_int_equal(ecu_tick_extend(65536U, 65535U), 65535U);     /* back across the wrap */
    assert_int_equal(ecu_tick_extend(100000U, (uint16_t)((100000U - 32768U) & 0xFFFFU)), 100000U - 32768U);
    assert_int_equal(ecu_tick_extend(5U, 0U), 0U);                 /* a restarted plant from 0 */
    assert_int_equal(ecu_tick_extend(0U, 0xFFFFU), 0xFFFFFFFFU);   /* the 32-bit count wraps too */
    assert_int_equal(ecu_tick_extend(0xFFFFFFFFU, 0U), 0U);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_index_of_a_tick_frame), cmocka_unit_test(test_other_frames_are_not_ticks),
        cmocka_unit_test(test_extend_forward_across_the_16_bit_wrap),
        cmocka_unit_test(test_extend_backwards_and_repeats),
    };
    return cmocka_run_group_tests_name("tick", tests, NULL, NULL);
}
