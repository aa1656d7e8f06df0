/* test_rx.c - RX policy: default-deny, DLC, CRC, alive counter (wrap/repeat/gap/jump),
 * sensor-fault bit, plausibility, timeout, reject counter saturation, time stamps, and the E2E
 * state machine against the attacks of issue 14 (masquerade, injected jumps, partial loss, low
 * rate, replay). */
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
    assert_int_equal(t[ECU_RX_CHASSIS].dlc, SUSPENSION_PLANT_CHASSIS_LENGTH);
    assert_int_equal(t[ECU_RX_CHASSIS].data_id, 0x0101);
    assert_int_equal(t[ECU_RX_ACTUATOR].id, 0x102);
    assert_int_equal(t[ECU_RX_ACTUATOR].dlc, SUSPENSION_PLANT_ACTUATOR_LENGTH);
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
    assert_int_equal(ecu.meas.body_accel, 1);
    assert_int_equal(ecu.meas.travel, 3);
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
    f = fw_chassis(0U, 0, 0, 0, 0U);                /* the reference stays 3: 3 -> 0 is a jump too */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_BAD_COUNTER);
    f = fw_chassis(4U, 0, 0, 0, 0U);                /* in sequence with 3 */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_chassis(7U, 0, 0, 0, 0U);                /* 4 -> 7: delta 3 = max, accepted */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_chassis(11U, 0, 0, 0, 0U);               /* delta 4: jump */
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_BAD_COUNTER);
    assert_int_equal(ecu.reject_count, 4);
}

static void test_sensor_fault_and_plausibility(void **state)
{
    (void)state;
    ecu_frame_t f = fw_chassis(0U, 5, 6, 7, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_chassis(1U, 99, 99, 99, 1U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_SENSOR_FAULT);
    assert_int_equal(ecu.meas.body_accel, 5);         /* faulty values are not taken */
    assert_true(ecu.rx[ECU_RX_CHASSIS].sensor_fault);
    assert_false(rx_inputs_valid(&ecu, 0U, 1U));
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_CHS_SENSOR) != 0U);
    f = fw_actuator(0U, 1, 2, 1U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_SENSOR_FAULT);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_ACT_SENSOR) != 0U);
    /* implausible values: one count beyond each plausibility range of the DBC (minimum/maximum, the
     * parts' ranges: body accel +/-3 g = 8099 counts, wheel accel +/-50 g = 2050, travel
     * +/-0.1 m = 1639, pressures 0..350 bar = 4096 counts), both signs where the field has them */
    const int16_t bad_c[6][3] = {
        { 8100, 0, 0 }, { -8100, 0, 0 }, { 0, 2051, 0 }, { 0, -2051, 0 }, { 0, 0, 1640 }, { 0, 0, -1640 },
    };
    for (uint8_t i = 0U; i < 6U; i++) {
        ecu_frame_t c = fw_chassis((uint8_t)(2U + i), bad_c[i][0], bad_c[i][1], bad_c[i][2], 0U);
        assert_int_equal(ecu_receive(&ecu, &c, 0U), ECU_RX_IMPLAUSIBLE);
    }
    const uint16_t bad_a[3][2] = { { 4097U, 0U }, { 0U, 4097U }, { UINT16_MAX, UINT16_MAX } };
    for (uint8_t i = 0U; i < 3U; i++) {
        ecu_frame_t a = fw_actuator((uint8_t)(1U + i), bad_a[i][0], bad_a[i][1], 0U);
        assert_int_equal(ecu_receive(&ecu, &a, 0U), ECU_RX_IMPLAUSIBLE);
    }
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_IMPLAUSIBLE) != 0U);
    /* the limits themselves are plausible, and taken */
    f = fw_chassis(8U, -8099, 2050, -1639, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_chassis(9U, 8099, -2050, 1639, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    assert_int_equal(ecu.meas.body_accel, 8099);
    assert_int_equal(ecu.meas.wheel_accel, -2050);
    assert_int_equal(ecu.meas.travel, 1639);
    f = fw_actuator(4U, 0U, 4096U, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    f = fw_actuator(5U, 4096U, 0U, 0U);
    assert_int_equal(ecu_receive(&ecu, &f, 0U), ECU_RX_ACCEPTED);
    assert_int_equal(ecu.p_a_counts, 4096U);
    assert_int_equal(ecu.p_b_counts, 0U);
}

static void test_timeout_and_wrap_of_time(void **state)
{
    (void)state;
    const int16_t x[4] = { 0, 0, 0, 0 };
    const uint32_t t0 = 0xFFFFF000U;                     /* 4 ms before the 2^32 us wrap */
    fw_feed(&ecu, 0U, t0, x, 0);
    assert_true(rx_inputs_valid(&ecu, t0 + 3500U, 1U));  /* exactly the timeout: still valid */
    assert_false(rx_inputs_valid(&ecu, t0 + 3501U, 1U)); /* across the wrap: timed out */
    assert_true((ecu_fault_flags(&ecu) & (ECU_FAULT_CHS_TIMEOUT | ECU_FAULT_ACT_TIMEOUT)) ==
                (ECU_FAULT_CHS_TIMEOUT | ECU_FAULT_ACT_TIMEOUT));
    /* after a timeout any counter resynchronises (here: a repeat of the old counter 0) */
    fw_feed(&ecu, 0U, t0 + 5000U, x, 0);
    assert_true(rx_inputs_valid(&ecu, t0 + 5000U, 1U));
    /* never seen: not valid */
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    assert_false(rx_inputs_valid(&ecu, 0U, 1U));
}

/* Issue 14: "one frame stamped 600 s in the future" was fresh for 600 s (a future stamp counted
 * as age 0). Any stamp after the step's time is a clock fault: the row is forgotten at once. */
static void test_stamp_ahead_of_the_step_is_not_fresh(void **state)
{
    (void)state;
    const int16_t x[4] = { 0, 0, 0, 0 };
    const uint32_t t = 0xFFFFF000U;                      /* also across the 2^32 us wrap */
    fw_feed(&ecu, 0U, t, x, 0);
    assert_true(rx_inputs_valid(&ecu, t, 1U));           /* stamped at the step's time: fresh */
    fw_feed(&ecu, 1U, t + 600000000U, x, 0);             /* 600 s ahead */
    assert_false(rx_inputs_valid(&ecu, t + 1000U, 1U));
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_STAMP_AHEAD) != 0U);
    assert_false(ecu.rx[ECU_RX_CHASSIS].seen);
    assert_false(ecu.rx[ECU_RX_ACTUATOR].seen);
    assert_false(rx_inputs_valid(&ecu, t + 2000U, 1U));  /* nothing fresh is left */
    /* one us ahead is ahead too (the old code took up to 2^31 us as fresh) */
    fw_feed(&ecu, 2U, t + 3001U, x, 0);
    assert_false(rx_inputs_valid(&ecu, t + 3000U, 1U));
}

/* A frame stamped before its row's newest accepted frame: the port's clock went back (issue 14,
 * "clock 5 s back"). The row restarts from this frame and the next step's inputs are invalid. */
static void test_stamp_behind_the_row_is_a_clock_fault(void **state)
{
    (void)state;
    const int16_t x[4] = { 0, 0, 0, 0 };
    fw_feed(&ecu, 0U, 10000000U, x, 0);
    assert_false(ecu.inputs_void);
    fw_feed(&ecu, 1U, 5000000U, x, 0);                   /* 5 s back */
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_STAMP_AHEAD) != 0U);
    assert_true(ecu.inputs_void);
    assert_int_equal(ecu.rx[ECU_RX_CHASSIS].last_valid_us, 5000000U);
}

/* The stream of one sender: counter seq, at times t (the step after each frame at t + 100 us). */
static void genuine(uint32_t seq, uint32_t t_us)
{
    const int16_t x[4] = { 800, 0, 0, 0 };             /* travel reading 100 */
    fw_feed(&ecu, seq, t_us, x, 0);
}

static uint32_t e2e_flags(void)
{
    return ecu_fault_flags(&ecu) & (ECU_FAULT_CHS_E2E | ECU_FAULT_ACT_E2E);
}

/* Issue 14: "one frame with counter +8 before each genuine frame": every genuine frame was rejected
 * (the jump resynchronised the reference). Now the reference stays: 1000 periods of it, every
 * genuine frame accepted, the E2E state VALID throughout, the injected frames counted. */
static void test_injected_jump_per_period_does_not_win(void **state)
{
    (void)state;
    for (uint32_t k = 0U; k < 1000U; k++) {
        const uint32_t t = k * 1000U;
        if (k > 0U) {
            ecu_frame_t bad = fw_chassis((uint8_t)((k + 8U) & 15U), 0, 0, 999, 0U);
            assert_int_equal(ecu_receive(&ecu, &bad, t), ECU_RX_BAD_COUNTER);
        }
        genuine(k, t);                                    /* asserts ACCEPTED for both rows */
        assert_true(rx_inputs_valid(&ecu, t + 100U, 1U));
    }
    assert_int_equal(ecu.meas.travel, 100);              /* the genuine data, never 999 */
    assert_int_equal(e2e_flags(), 0U);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_COUNTER) != 0U);
}

/* Issue 14: "a masquerading sender sends the next counter before the genuine frame": 0 of 4,000
 * genuine frames accepted, ACTIVE on the attacker's data. The genuine frame now arrives as a
 * same-counter frame with other contents: a sequence conflict, E2E ERROR at the next step. */
static void test_masquerade_is_a_sequence_conflict(void **state)
{
    (void)state;
    for (uint32_t k = 0U; k < 30U; k++) {
        genuine(k, k * 1000U);
        assert_true(rx_inputs_valid(&ecu, (k * 1000U) + 100U, 1U));
    }
    const uint32_t k = 30U;
    const uint32_t t = k * 1000U;
    ecu_frame_t fake = fw_chassis((uint8_t)(k & 15U), 0, 0, -1000, 0U);
    assert_int_equal(ecu_receive(&ecu, &fake, t), ECU_RX_ACCEPTED);   /* first: indistinguishable */
    ecu_frame_t real = fw_chassis((uint8_t)(k & 15U), 0, 0, 100, 0U);
    assert_int_equal(ecu_receive(&ecu, &real, t), ECU_RX_BAD_COUNTER);
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_SEQ_CONFLICT) != 0U);
    ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
    assert_int_equal(ecu_receive(&ecu, &a, t), ECU_RX_ACCEPTED);
    assert_false(rx_inputs_valid(&ecu, t + 100U, 1U));
    assert_int_equal(e2e_flags(), ECU_FAULT_CHS_E2E);      /* which input failed */
    /* the attacker keeps it up: ERROR throughout */
    for (uint32_t j = 31U; j < 100U; j++) {
        ecu_frame_t f1 = fw_chassis((uint8_t)(j & 15U), 0, 0, -1000, 0U);
        ecu_frame_t f2 = fw_chassis((uint8_t)(j & 15U), 0, 0, 100, 0U);
        ecu_frame_t f3 = fw_actuator((uint8_t)(j & 15U), 0, 0, 0U);
        (void)ecu_receive(&ecu, &f1, j * 1000U);
        (void)ecu_receive(&ecu, &f2, j * 1000U);
        (void)ecu_receive(&ecu, &f3, j * 1000U);
        assert_false(rx_inputs_valid(&ecu, (j * 1000U) + 100U, 1U));
    }
    /* attacker gone: VALID again once the tally has drained (RX_TALLY_TRIP in-sequence frames) */
    uint32_t valid_at = 0U;
    for (uint32_t j = 100U; (j < 200U) && (valid_at == 0U); j++) {
        genuine(j, j * 1000U);
        if (rx_inputs_valid(&ecu, (j * 1000U) + 100U, 1U)) {
            valid_at = j;
        }
    }
    assert_int_equal(valid_at, 103U);
}

/* A masquerader leading the genuine stream by `lead` counters (its frame first, valid CRC, other
 * data), found on the bus (tests/hil/test_attacks.py, masquerade_lead): in the window (lead 1, 2)
 * its frames were accepted and every genuine one rejected as a jump, ACTIVE on its data. Now the
 * genuine frame, behind the newest counter, is a sequence conflict: E2E ERROR on the first step,
 * no attacker value used with valid inputs. Lead 3 is out of the window: the genuine stream wins
 * (as +8 before each genuine frame). */
static void test_leading_masquerade_is_a_sequence_conflict(void **state)
{
    (void)state;
    for (uint8_t lead = 1U; lead <= 3U; lead++) {
        assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
        for (uint32_t k = 0U; k < 30U; k++) {
            genuine(k, k * 1000U);
            assert_true(rx_inputs_valid(&ecu, (k * 1000U) + 100U, 1U));
        }
        uint32_t used_fake = 0U;
        uint32_t first_invalid = 0U;
        for (uint32_t k = 30U; k < 130U; k++) {
            const uint32_t t = k * 1000U;
            ecu_frame_t fake = fw_chassis((uint8_t)((k + lead) & 15U), 0, 0, -1000, 0U);
            (void)ecu_receive(&ecu, &fake, t);
            ecu_frame_t c = fw_chassis((uint8_t)(k & 15U), 0, 0, 100, 0U);
            ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
            (void)ecu_receive(&ecu, &c, t);
            assert_int_equal(ecu_receive(&ecu, &a, t), ECU_RX_ACCEPTED);
            const bool ok = rx_inputs_valid(&ecu, t + 100U, 1U);
            if (!ok && (first_invalid == 0U)) {
                first_invalid = k;
            }
            used_fake += (ok && (ecu.meas.travel == -1000)) ? 1U : 0U;
        }
        assert_int_equal(used_fake, 0U);
        if (lead < 3U) {
            assert_int_equal(first_invalid, 30U);
            assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_SEQ_CONFLICT) != 0U);
            assert_int_equal(e2e_flags(), ECU_FAULT_CHS_E2E);
        } else {
            assert_int_equal(first_invalid, 0U);
            assert_int_equal(e2e_flags(), 0U);
        }
    }
}

/* One genuine row stream with counter step `step` per frame and a frame every `every` periods,
 * the other row nominal; the step index at which the chassis row's E2E state went to ERROR
 * (0 = never within n steps). */
static uint32_t chassis_error_after(uint8_t step, uint32_t every, uint32_t n)
{
    uint32_t seq = 0U;
    for (uint32_t k = 0U; k < n; k++) {
        const uint32_t t = k * 1000U;
        if ((k % every) == 0U) {
            ecu_frame_t c = fw_chassis((uint8_t)(seq & 15U), 0, 0, 0, 0U);
            assert_int_equal(ecu_receive(&ecu, &c, t), ECU_RX_ACCEPTED);
            seq += step;
        }
        ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
        assert_int_equal(ecu_receive(&ecu, &a, t), ECU_RX_ACCEPTED);
        (void)rx_inputs_valid(&ecu, t + 100U, 1U);
        if (ecu.rx[ECU_RX_CHASSIS].e2e_error) {
            assert_int_equal(e2e_flags(), ECU_FAULT_CHS_E2E);
            return k;
        }
    }
    return 0U;
}

/* Issue 14: "counter +2/+3 forever, 2 of 3 frames lost forever, a sender at 1/3 rate: ACTIVE
 * forever". Each now goes to E2E ERROR within its stated bound (docs/firmware-core.md); the
 * campaign's 100 ms of every 2nd frame lost stays tolerated. */
static void test_partial_loss_and_low_rate_escalate(void **state)
{
    (void)state;
    const uint32_t plus2 = chassis_error_after(2U, 1U, 1000U);    /* half the samples lost */
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    const uint32_t plus3 = chassis_error_after(3U, 1U, 1000U);    /* 2 of 3 lost (counter) */
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    const uint32_t lost23 = chassis_error_after(3U, 3U, 1000U);   /* 2 of 3 lost on the bus */
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    const uint32_t rate13 = chassis_error_after(1U, 3U, 1000U);   /* sender at 1/3 rate */
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    const uint32_t half = chassis_error_after(2U, 2U, 100U);      /* campaign: every 2nd, 100 ms */
    print_message("E2E ERROR after: +2 %u, +3 %u, 2/3 lost %u, 1/3 rate %u steps; 1/2 for 100 ms: %u\n",
                  plus2, plus3, lost23, rate13, half);
    assert_true((plus2 > 100U) && (plus2 <= 210U));
    assert_true((plus3 > 0U) && (plus3 <= 120U));
    assert_true((lost23 > 0U) && (lost23 <= 120U));
    assert_true((rate13 > 0U) && (rate13 <= 120U));
    assert_int_equal(half, 0U);
}

/* Frames bunched by scheduling jitter (0 or 2 in a step, 10,000 steps) never trip the rate
 * share; a sender at 3x the rate (a second in-sequence sender or a babbling one) does. */
static void test_rate_tolerates_jitter_not_a_fast_sender(void **state)
{
    (void)state;
    uint32_t seq = 0U;
    uint32_t pending = 0U;
    for (uint32_t k = 0U; k < 10000U; k++) {
        const uint32_t t = k * 1000U;
        pending++;
        const uint32_t n = (((k * 2654435761U) >> 16) & 1U) ? pending : 0U;   /* sent late or not */
        for (uint32_t j = 0U; j < n; j++) {
            ecu_frame_t c = fw_chassis((uint8_t)(seq & 15U), 0, 0, 0, 0U);
            assert_int_equal(ecu_receive(&ecu, &c, t), ECU_RX_ACCEPTED);
            seq++;
        }
        pending -= n;
        if (pending > 2U) {                     /* the sender never runs more than 2 behind */
            pending = 0U;
        }
        ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
        assert_int_equal(ecu_receive(&ecu, &a, t), ECU_RX_ACCEPTED);
        (void)rx_inputs_valid(&ecu, t + 100U, 1U);
        assert_false(ecu.rx[ECU_RX_CHASSIS].e2e_error);
    }
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    uint32_t tripped = 0U;
    seq = 0U;
    for (uint32_t k = 0U; (k < 1000U) && (tripped == 0U); k++) {
        const uint32_t t = k * 1000U;
        for (uint32_t j = 0U; j < 3U; j++) {
            ecu_frame_t c = fw_chassis((uint8_t)(seq & 15U), 0, 0, 0, 0U);
            (void)ecu_receive(&ecu, &c, t);
            seq++;
        }
        ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
        (void)ecu_receive(&ecu, &a, t);
        (void)rx_inputs_valid(&ecu, t + 100U, 1U);
        tripped = ecu.rx[ECU_RX_CHASSIS].e2e_error ? k : 0U;
    }
    print_message("E2E ERROR for a sender at 3x rate after %u steps\n", tripped);
    assert_true((tripped > 0U) && (tripped <= 70U));
}

/* Issue 14: "replay of old valid frames: 53 stale frames accepted, then ... blamed on the
 * actuator". Replayed old frames between the genuine ones: a replay is either outside the counter
 * window (rejected, the genuine stream goes on), or in it and then the genuine frame conflicts
 * with it: the chassis input is reported, never the actuator. No replayed value is used after
 * the first conflict. */
static void test_replay_is_rejected_or_blamed_on_its_input(void **state)
{
    (void)state;
    ecu_frame_t rec[16];
    for (uint32_t k = 0U; k < 16U; k++) {
        rec[k] = fw_chassis((uint8_t)k, 0, 0, (int16_t)(500 + (int16_t)k), 0U);
        genuine(k, k * 1000U);
        (void)rx_inputs_valid(&ecu, (k * 1000U) + 100U, 1U);
    }
    uint32_t used_replay = 0U;
    bool conflict = false;
    for (uint32_t k = 16U; k < 2000U; k++) {
        const uint32_t t = k * 1000U;
        const ecu_rx_result_t r = ecu_receive(&ecu, &rec[(k * 7U) % 16U], t);   /* replay */
        ecu_frame_t c = fw_chassis((uint8_t)(k & 15U), 0, 0, 100, 0U);
        ecu_frame_t a = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
        (void)ecu_receive(&ecu, &c, t);
        assert_int_equal(ecu_receive(&ecu, &a, t), ECU_RX_ACCEPTED);
        conflict = conflict || ((ecu_fault_flags(&ecu) & ECU_FAULT_SEQ_CONFLICT) != 0U);
        const bool ok = rx_inputs_valid(&ecu, t + 100U, 1U);
        if ((r == ECU_RX_ACCEPTED) && ok && (ecu.meas.travel != 100)) {
            used_replay++;
        }
        assert_true((e2e_flags() & ECU_FAULT_ACT_E2E) == 0U);
    }
    assert_int_equal(used_replay, 0U);
    assert_true(conflict);
}

static void test_reject_count_saturates(void **state)
{
    (void)state;
    ecu_frame_t f = fw_chassis(0U, 0, 0, 0, 0U);
    f.dlc = 2U;
    ecu.reject_count = 254U;
    (void)ecu_receive(&ecu, &f, 0U);
    (void)ecu_receive(&ecu, &f, 0U);
    (void)ecu_receive(&ecu, &f, 0U);
    assert_int_equal(ecu.reject_count, 255);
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
        cmocka_unit_test_setup(test_stamp_ahead_of_the_step_is_not_fresh, setup),
        cmocka_unit_test_setup(test_stamp_behind_the_row_is_a_clock_fault, setup),
        cmocka_unit_test_setup(test_injected_jump_per_period_does_not_win, setup),
        cmocka_unit_test_setup(test_masquerade_is_a_sequence_conflict, setup),
        cmocka_unit_test_setup(test_leading_masquerade_is_a_sequence_conflict, setup),
        cmocka_unit_test_setup(test_partial_loss_and_low_rate_escalate, setup),
        cmocka_unit_test_setup(test_rate_tolerates_jitter_not_a_fast_sender, setup),
        cmocka_unit_test_setup(test_replay_is_rejected_or_blamed_on_its_input, setup),
    };
    return cmocka_run_group_tests_name("rx", tests, NULL, NULL);
}
