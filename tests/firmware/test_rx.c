/* test_rx.c - RX policy: default-deny, DLC, CRC, alive counter (wrap/repeat/gap/jump),
 * sensor-fault bit, plausibility, timeout, reject counter saturation. */
#include "fw_test.h"
#include "rx.h"

static ecu_config_t cfg;
static ecu_t ecu;

static int setup(void **state)
{
    (void)state;
    cfg = fw_cfg();
    return (ecu_init(&ecu, &cfg) == ECU_OK) ? 0 : -1;
}

static void test_table(void **state)
{
    (void)state;
    uint8_t n = 0U;
    const ecu_rx_policy_t *t = ecu_rx_table(&n);
    assert_int_equal(n, 2);
    assert_int_equal(t[ECU_RX_CHASSIS].id, 0x101);
    assert_int_equal(t[ECU_RX_CHASSIS].dlc, 8);
    assert_int_equal(t[ECU_RX_CHASSIS].data_id, 0x0101);
    assert_int_equal(t[ECU_RX_ACTUATOR].id, 0x102);
    assert_int_equal(t[ECU_RX_ACTUATOR].dlc, 6);
    assert_int_equal(t[ECU_RX_ACTUATOR].data_id, 0x0102);
    assert_int_equal(t[ECU_RX_ACTUATOR].period_us, 1000);
    assert_true(t[ECU_RX_ACTUATOR].timeout_us > t[ECU_RX_ACTUATOR].period_us);
    assert_non_null(ecu_rx_table(NULL));
}

static void test_default_deny(void **state)
{
    (void)state;
    ecu_frame_t f = fw_chassis(0U, 1, 2, 3, 0U);
    f.id = 0x7F0U;                                        /* RIG_Tick: port business */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_IGNORED);
    f.id = 0x080U;                                        /* our own command echoed */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_IGNORED);
    assert_int_equal(ecu.reject_count, 0);
    assert_int_equal(ecu_receive(NULL, &f, 0U), ECU_RX_NULL);
    assert_int_equal(ecu_receive(&ecu, NULL, 0U), ECU_RX_NULL);
}

static void test_dlc_and_crc(void **state)
{
    (void)state;
    ecu_frame_t f = fw_chassis(0U, 1, 2, 3, 0U);
    f.dlc = 7U;
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_BAD_DLC);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_DLC) != 0U);
    f = fw_chassis(0U, 1, 2, 3, 0U);
    f.data[5] ^= 0x10U;                                   /* one flipped payload bit */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_BAD_CRC);
    f = fw_actuator(0U, 1, 2, 0U);
    f.id = 0x101U;                                        /* actuator bytes under chassis ID */
    f.dlc = 8U;
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_BAD_CRC);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_CRC) != 0U);
    assert_int_equal(ecu.reject_count, 3);
    f = fw_chassis(0U, 1, 2, 3, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    assert_int_equal(ecu.x_counts[0], 1);
    assert_int_equal(ecu.x_counts[2], 3);
}

static void test_counter_wrap_and_gaps(void **state)
{
    (void)state;
    ecu_frame_t f;
    /* 13, 14, 15, 0, 1: wrap accepted */
    for (uint8_t i = 0U; i < 5U; i++) {
        f = fw_chassis((uint8_t)((13U + i) & 15U), 0, 0, 0, 0U);
        assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    }
    assert_int_equal(ecu_fault_flags(&ecu), 0);
    /* repeat of 1: rejected */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_BAD_COUNTER);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_COUNTER) != 0U);
    /* 1 -> 3 (one frame lost): accepted with a gap flag; 3 -> 0 across the wrap (delta 13): jump */
    f = fw_chassis(3U, 0, 0, 0, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_COUNTER_GAP) != 0U);
    f = fw_chassis(15U, 0, 0, 0, 0U);               /* 3 -> 15 across wrap... delta 12: jump */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_BAD_COUNTER);
    f = fw_chassis(0U, 0, 0, 0, 0U);                /* resynchronised on 15: 0 is in sequence */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_chassis(3U, 0, 0, 0, 0U);                /* 0 -> 3: delta 3 = max, accepted */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_chassis(7U, 0, 0, 0, 0U);                /* delta 4: jump */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_BAD_COUNTER);
    assert_int_equal(ecu.reject_count, 3);
}

static void test_sensor_fault_and_plausibility(void **state)
{
    (void)state;
    ecu_frame_t f = fw_chassis(0U, 5, 6, 7, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_chassis(1U, 99, 99, 99, 1U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_SENSOR_FAULT);
    assert_int_equal(ecu.x_counts[0], 5);             /* faulty values are not taken */
    assert_true(ecu.rx[ECU_RX_CHASSIS].sensor_fault);
    assert_false(rx_inputs_valid(&ecu, 0U));
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_CHS_SENSOR) != 0U);
    f = fw_actuator(0U, 1, 2, 1U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_SENSOR_FAULT);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_ACT_SENSOR) != 0U);
    /* implausible values: one count beyond each plausibility range of the DBC (minimum/maximum:
     * x1 +/-0.1 m = 10000 counts, x2 +/-3 m/s = 30000 counts, F +/-30000 N), both signs */
    const int16_t bad[6][5] = {
        { 10001, 0, 0, 0, 0 }, { -10001, 0, 0, 0, 0 }, { 0, -30001, 0, 0, 0 }, { 0, 30001, 0, 0, 0 },
        { 0, 0, 0, 0, 30001 }, { 0, 0, 0, 0, -30001 },
    };
    for (uint8_t i = 0U; i < 6U; i++) {
        ecu_frame_t c = fw_chassis((uint8_t)(2U + i), bad[i][0], bad[i][1], bad[i][2], 0U);
        ecu_frame_t a = fw_actuator((uint8_t)(1U + i), bad[i][3], bad[i][4], 0U);
        const ecu_rx_result_t rc = ecu_receive(&ecu, &c, 0U);
        const ecu_rx_result_t ra = ecu_receive(&ecu, &a, 0U);
        assert_int_equal((i < 4U) ? rc : ra, ECU_RX_IMPLAUSIBLE);
        assert_int_equal((i < 4U) ? ra : rc, ECU_RX_ACCEPTED);
    }
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_IMPLAUSIBLE) != 0U);
    /* the limits themselves are plausible; x3 and x4 have no range beyond their int16 field
     * (tyre deflection and wheel velocity reach the sensor rails on potholes), MAXNEG included */
    f = fw_chassis(8U, -10000, 30000, INT16_MIN, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_chassis(9U, 10000, -30000, INT16_MAX, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_actuator(7U, INT16_MIN, -30000, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_actuator(8U, INT16_MAX, 30000, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
}

static void test_timeout_and_wrap_of_time(void **state)
{
    (void)state;
    const int16_t x[4] = { 0, 0, 0, 0 };
    const uint32_t t0 = 0xFFFFF000U;                     /* 4 ms before the 2^32 us wrap */
    fw_feed(&ecu, 0U, t0, x, 0);
    assert_true(rx_inputs_valid(&ecu, t0 + 3500U));      /* exactly the timeout: still valid */
    assert_false(rx_inputs_valid(&ecu, t0 + 3501U));     /* across the wrap: timed out */
    assert_true((ecu_fault_flags(&ecu) & (ECU_FAULT_CHS_TIMEOUT | ECU_FAULT_ACT_TIMEOUT)) ==
                (ECU_FAULT_CHS_TIMEOUT | ECU_FAULT_ACT_TIMEOUT));
    /* after a timeout any counter resynchronises (here: a repeat of the old counter 0) */
    fw_feed(&ecu, 0U, t0 + 5000U, x, 0);
    assert_true(rx_inputs_valid(&ecu, t0 + 5000U));
    /* a frame stamped 200 us after the step's clock reading is fresh, not 2^32 us old */
    fw_feed(&ecu, 1U, t0 + 5200U, x, 0);
    assert_true(rx_inputs_valid(&ecu, t0 + 5000U));
    /* never seen: not valid */
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    assert_false(rx_inputs_valid(&ecu, 0U));
}

static void test_reject_count_saturates(void **state)
{
    (void)state;
    ecu_frame_t f = fw_chassis(0U, 0, 0, 0, 0U);
    f.dlc = 2U;
    ecu.reject_count = 65534U;
    (void)ecu_receive(&ecu, &f, 0U);
    (void)ecu_receive(&ecu, &f, 0U);
    (void)ecu_receive(&ecu, &f, 0U);
    assert_int_equal(ecu.reject_count, 65535);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_table, setup),
        cmocka_unit_test_setup(test_default_deny, setup),
        cmocka_unit_test_setup(test_dlc_and_crc, setup),
        cmocka_unit_test_setup(test_counter_wrap_and_gaps, setup),
        cmocka_unit_test_setup(test_sensor_fault_and_plausibility, setup),
        cmocka_unit_test_setup(test_timeout_and_wrap_of_time, setup),
        cmocka_unit_test_setup(test_reject_count_saturates, setup),
    };
    return cmocka_run_group_tests_name("rx", tests, NULL, NULL);
}
