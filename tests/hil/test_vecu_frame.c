/*
 * test_vecu_frame.c - the virtual ECU's CAN error-report path on the host (vcan never produces a
 * controller's report, so the VM tests only see the forged side): a report the kernel raised is
 * taken (also with the classes Linux >= 6.0 drivers add beside CAN_ERR_CRTL), one written by
 * another socket is not, and each report moves the health the ECU is told as it says.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <string.h>
#include <sys/socket.h>
#include <cmocka.h>

#include "vecu_frame.h"

static struct can_frame report(canid_t classes, uint8_t ctrl)
{
    struct can_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = CAN_ERR_FLAG | classes;
    cf.can_dlc = CAN_ERR_DLC;
    cf.data[1] = ctrl;
    return cf;
}

static void test_a_kernel_report_is_taken_a_local_one_is_forged(void **state)
{
    (void)state;
    struct can_frame cf = report(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_PASSIVE);
    assert_true(vecu_error_from_kernel(&cf, 0));
    assert_false(vecu_error_from_kernel(&cf, MSG_DONTROUTE));     /* written by another socket */
    cf.can_dlc = 2U;
    assert_false(vecu_error_from_kernel(&cf, 0));                 /* not an error frame's length */
    struct can_frame other = report(CAN_ERR_LOSTARB, 0U);         /* a class vecu did not ask for */
    assert_false(vecu_error_from_kernel(&other, 0));
    assert_false(vecu_error_from_kernel(NULL, 0));
}

static void test_reports_with_counters_or_bus_errors_beside_the_state_are_taken(void **state)
{
    (void)state;
    /* can_change_state() since Linux 6.0: CAN_ERR_CRTL | CAN_ERR_CNT, TEC/REC in data[6..7] */
    struct can_frame cnt = report(CAN_ERR_CRTL | CAN_ERR_CNT, CAN_ERR_CRTL_TX_PASSIVE);
    cnt.data[6] = 128U;
    assert_true(vecu_error_from_kernel(&cnt, 0));
    struct can_frame bus = report(CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_BUSERROR, CAN_ERR_CRTL_RX_WARNING);
    assert_true(vecu_error_from_kernel(&bus, 0));
}

static void test_each_report_moves_the_health_as_it_says(void **state)
{
    (void)state;
    ecu_can_health_t h;
    memset(&h, 0, sizeof h);
    struct can_frame passive = report(CAN_ERR_CRTL | CAN_ERR_CNT, CAN_ERR_CRTL_TX_PASSIVE);
    assert_true(vecu_error_apply(&passive, &h));
    assert_true(h.error_passive);
    struct can_frame active = report(CAN_ERR_CRTL | CAN_ERR_CNT, CAN_ERR_CRTL_ACTIVE);
    assert_true(vecu_error_apply(&active, &h));
    assert_false(h.error_passive);
    struct can_frame ovf = report(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_OVERFLOW);
    assert_true(vecu_error_apply(&ovf, &h));
    assert_true(h.rx_overflow);
    struct can_frame off = report(CAN_ERR_BUSOFF, 0U);
    assert_true(vecu_error_apply(&passive, &h));
    for (unsigned i = 0U; i < 300U; i++) {
        assert_true(vecu_error_apply(&off, &h));
    }
    assert_int_equal(h.bus_off_count, 255U);                      /* saturates, never wraps */
    struct can_frame restarted = report(CAN_ERR_RESTARTED, 0U);
    assert_true(vecu_error_apply(&restarted, &h));
    assert_false(h.error_passive);
    struct can_frame lost = report(CAN_ERR_LOSTARB, 0U);
    assert_false(vecu_error_apply(&lost, &h));                    /* nothing the ECU is told */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_a_kernel_report_is_taken_a_local_one_is_forged),
        cmocka_unit_test(test_reports_with_counters_or_bus_errors_beside_the_state_are_taken),
        cmocka_unit_test(test_each_report_moves_the_health_as_it_says),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
