/* test_crc8.c - CRC-8/SAE-J1850 known-answer vectors (AUTOSAR CRC library table) and E2E. */
#include "fw_test.h"

static uint8_t crc_of(const char *hex_free, uint8_t len)
{
    return ecu_crc8_j1850((const uint8_t *)hex_free, len);
}

static void test_check_value(void **state)
{
    (void)state;
    assert_int_equal(crc_of("123456789", 9U), 0x4B);
    assert_int_equal(ecu_crc8_j1850(NULL, 0U), 0x00);   /* empty: init ^ xorout */
}

static void test_autosar_vectors(void **state)
{
    (void)state;
    static const uint8_t v1[] = { 0x00, 0x00, 0x00, 0x00 };
    static const uint8_t v2[] = { 0xF2, 0x01, 0x83 };
    static const uint8_t v3[] = { 0x0F, 0xAA, 0x00, 0x55 };
    static const uint8_t v4[] = { 0x00, 0xFF, 0x55, 0x11 };
    static const uint8_t v5[] = { 0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF };
    static const uint8_t v6[] = { 0x92, 0x6B, 0x55 };
    static const uint8_t v7[] = { 0xFF, 0xFF, 0xFF, 0xFF };
    assert_int_equal(ecu_crc8_j1850(v1, 4U), 0x59);
    assert_int_equal(ecu_crc8_j1850(v2, 3U), 0x37);
    assert_int_equal(ecu_crc8_j1850(v3, 4U), 0x79);
    assert_int_equal(ecu_crc8_j1850(v4, 4U), 0xB8);
    assert_int_equal(ecu_crc8_j1850(v5, 9U), 0xCB);
    assert_int_equal(ecu_crc8_j1850(v6, 3U), 0x8C);
    assert_int_equal(ecu_crc8_j1850(v7, 4U), 0x74);
}

static void test_e2e_prefixes_data_id(void **state)
{
    (void)state;
    /* data ID 0x0101 (lo, hi) then 7 payload bytes: same as the plain CRC over the 9 bytes */
    static const uint8_t all[] = { 0x01, 0x01, 0x05, 0x10, 0x27, 0x00, 0x00, 0x00, 0x00 };
    assert_int_equal(ecu_crc8_e2e(0x0101U, &all[2], 7U), 0xAC);
    assert_int_equal(ecu_crc8_e2e(0x0101U, &all[2], 7U), ecu_crc8_j1850(all, 9U));
    /* a different data ID (frame masquerading as another) changes the CRC */
    assert_int_not_equal(ecu_crc8_e2e(0x0102U, &all[2], 7U), 0xAC);
    /* byte order of the data ID is lo, hi */
    static const uint8_t id_first[] = { 0x80, 0x00, 0x12 };
    assert_int_equal(ecu_crc8_e2e(0x0080U, &id_first[2], 1U), ecu_crc8_j1850(id_first, 3U));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_check_value), cmocka_unit_test(test_autosar_vectors),
        cmocka_unit_test(test_e2e_prefixes_data_id),
    };
    return cmocka_run_group_tests_name("crc8", tests, NULL, NULL);
}
