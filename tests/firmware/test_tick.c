/* test_tick.c - RIG_Tick decoding and the lockstep step clock shared by the lockstep ports. */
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

static void test_tick_clock_is_monotonic(void **state)
{
    (void)state;
    ecu_tick_clock_t c;
    uint32_t now = 7U;
    ecu_tick_clock_init(&c);
    assert_int_equal(ecu_tick_clock(&c, 500U, &now), ECU_TICK_FIRST);
    assert_int_equal(now, 500000U);
    assert_int_equal(ecu_tick_clock(&c, 501U, &now), ECU_TICK_NEXT);
    assert_int_equal(now, 501000U);
    assert_int_equal(ecu_tick_clock(&c, 504U, &now), ECU_TICK_GAP);
    assert_int_equal(now, 504000U);
    assert_int_equal(ecu_tick_clock(&c, 504U, &now), ECU_TICK_BACK);     /* repeat */
    assert_int_equal(now, 505000U);
    assert_int_equal(ecu_tick_clock(&c, 0U, &now), ECU_TICK_BACK);       /* plant restart */
    assert_int_equal(now, 506000U);
    assert_int_equal(ecu_tick_clock(&c, 1U, &now), ECU_TICK_NEXT);       /* counts from 0 */
    assert_int_equal(now, 507000U);
    assert_int_equal(ecu_tick_clock(&c, 0x8001U, &now), ECU_TICK_BACK);  /* 32768 ahead = behind */
    assert_int_equal(now, 508000U);
    assert_int_equal(ecu_tick_clock(&c, 0xFFFFU, &now), ECU_TICK_GAP);   /* 32766 ahead: forward */
    assert_int_equal(now, 508000U + (0x7FFEU * 1000U));
    /* across the 16-bit wrap of the index */
    ecu_tick_clock_init(&c);
    (void)ecu_tick_clock(&c, 0xFFFFU, &now);
    assert_int_equal(ecu_tick_clock(&c, 0U, &now), ECU_TICK_NEXT);
    assert_int_equal(now, 0x10000U * 1000U);
    /* NULL arguments: a fault, nothing written */
    now = 3U;
    assert_int_equal(ecu_tick_clock(NULL, 1U, &now), ECU_TICK_BACK);
    assert_int_equal(ecu_tick_clock(&c, 1U, NULL), ECU_TICK_BACK);
    assert_int_equal(now, 3U);
    ecu_tick_clock_init(NULL);
}

/* Issue 14: "the tick index restarts at 0 (plant restart): ECU ACTIVE for 2,010 ticks with no
 * fresh sensor data". The lockstep port loop (as vecu runs it): frames stamped with the coming
 * step's time, a step per tick, a tick that goes back reported with ecu_clock_fault. The plant
 * restarts and sends ticks without sensor frames: the ECU is never ACTIVE without a frame
 * accepted within the timeout of the core's time. */
static void test_lockstep_plant_restart_is_not_fresh(void **state)
{
    (void)state;
    static ecu_t e;
    const ecu_config_t cfg = fw_cfg();
    const int16_t x[4] = { 0, 0, 0, 0 };
    ecu_tick_clock_t c;
    ecu_frame_t tx[ECU_TX_MAX];
    uint32_t now = 0U;
    uint32_t last_fresh = 0U;
    assert_int_equal(ecu_init(&e, &cfg), ECU_OK);
    ecu_tick_clock_init(&c);
    for (uint32_t k = 1U; k <= 3000U; k++) {
        fw_feed(&e, k, c.now_us + 1000U, x, 0);
        last_fresh = c.now_us + 1000U;
        (void)ecu_tick_clock(&c, (uint16_t)k, &now);
        (void)ecu_step(&e, now, tx, ECU_TX_MAX);
    }
    assert_int_equal(ecu_state(&e), ECU_STATE_ACTIVE);
    uint32_t active_steps = 0U;
    for (uint32_t k = 0U; k < 2010U; k++) {                  /* restarted plant: ticks only */
        if (ecu_tick_clock(&c, (uint16_t)k, &now) == ECU_TICK_BACK) {
            ecu_clock_fault(&e);
        }
        (void)ecu_step(&e, now, tx, ECU_TX_MAX);
        if (ecu_state(&e) == (uint8_t)ECU_STATE_ACTIVE) {
            active_steps++;
            assert_true((uint32_t)(now - last_fresh) <= 3500U);
        }
    }
    assert_int_equal(active_steps, 0U);
    assert_int_equal(ecu_state(&e), ECU_STATE_FAILSAFE);
}

/* Issue 14, the tick flood (tests/hil/test_attacks.py's tick_flood): forged RIG_Tick frames with
 * random indices between the genuine ones, some the genuine next index sent first (a forged
 * NEXT), a repeat of the last genuine one, and a burst of queued forged ticks answered back to back (the catch-up of a loaded
 * lockstep ECU). The lockstep port loop as vecu runs it. In lockstep the core's time is the tick
 * clock: a forged tick never makes two steps closer than a period (BACK adds one, a forward one
 * leaps), so the core runs ahead of the plant, never faster than its own clock, and what guards
 * the ride is freshness and the qualification: a forged tick goes back (TICK_BACK, the rows
 * forgotten), leaps ahead (STEP_LATE, timeouts) or, a forged NEXT, makes the genuine tick a
 * repeat (TICK_BACK). The ECU is never ACTIVE from the first forged tick until a qualification
 * of genuine ticks after the last one, never ACTIVE on a frame older than the timeout, and
 * ACTIVE again after the flood. Without ecu_clock_fault on a tick that goes back (the port's
 * duty) this test fails: repeated ticks alone would double the step rate while ACTIVE. */
static uint32_t lcg_next(uint32_t *s)
{
    *s = (*s * 1664525U) + 1013904223U;
    return *s >> 16;
}

static void tick_step(ecu_t *e, ecu_tick_clock_t *c, uint16_t idx, uint32_t *now, ecu_frame_t *tx)
{
    if (ecu_tick_clock(c, idx, now) == ECU_TICK_BACK) {
        ecu_clock_fault(e);
    }
    (void)ecu_step(e, *now, tx, ECU_TX_MAX);
}

static void test_lockstep_tick_flood_is_never_active_and_recovers(void **state)
{
    (void)state;
    static ecu_t e;
    const ecu_config_t cfg = fw_cfg();
    const int16_t x[4] = { 0, 0, 0, 0 };
    ecu_tick_clock_t c;
    ecu_frame_t tx[ECU_TX_MAX];
    uint32_t now = 0U;
    uint32_t last_fresh = 0U;
    uint32_t seed = 14U;
    uint32_t forged = 0U;
    uint32_t back_at = 0U;
    assert_int_equal(ecu_init(&e, &cfg), ECU_OK);
    ecu_tick_clock_init(&c);
    for (uint32_t k = 1U; k <= 3000U; k++) {
        const bool flood = (k >= 1000U) && (k < 1500U);
        uint32_t n_forged = flood ? (lcg_next(&seed) % 3U) : 0U;
        if (k == 1300U) {
            n_forged = 40U;                                  /* a queue answered back to back */
        }
        const ecu_frame_t ch = fw_chassis((uint8_t)(k & 15U), x[0], x[1], x[2], 0U);
        const ecu_frame_t ac = fw_actuator((uint8_t)(k & 15U), x[3], 0, 0U);
        (void)ecu_receive(&e, &ch, c.now_us + 1000U);     /* stamped with the coming step */
        (void)ecu_receive(&e, &ac, c.now_us + 1000U);
        last_fresh = c.now_us + 1000U;
        for (uint32_t j = 0U; j < n_forged; j++) {
            /* a forged NEXT (the genuine index, first), a repeat of the last one, or random */
            const uint32_t pick = lcg_next(&seed) & 3U;
            const uint16_t idx = (pick == 0U) ? (uint16_t)k
                                 : ((pick == 1U) ? (uint16_t)(k - 1U) : (uint16_t)lcg_next(&seed));
            tick_step(&e, &c, idx, &now, tx);
            forged++;
            assert_int_not_equal(ecu_state(&e), ECU_STATE_ACTIVE);
        }
        tick_step(&e, &c, (uint16_t)k, &now, tx);
        if (ecu_state(&e) == (uint8_t)ECU_STATE_ACTIVE) {
            assert_true((uint32_t)(now - last_fresh) <= 3500U);
            /* not from the first forged tick until a qualification after the last one */
            assert_true((k < 1000U) || (k >= (1500U + (cfg.supervisor.qual_us / 1000U))));
            if ((k >= 1500U) && (back_at == 0U)) {
                back_at = k;
            }
        }
        if (k == 999U) {
            assert_int_equal(ecu_state(&e), ECU_STATE_ACTIVE);
        }
    }
    assert_true((back_at > 0U) && (back_at <= 1600U));       /* ACTIVE again after the flood */
    assert_true(forged > 500U);
    assert_int_equal(ecu_state(&e), ECU_STATE_ACTIVE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_index_of_a_tick_frame), cmocka_unit_test(test_other_frames_are_not_ticks),
        cmocka_unit_test(test_tick_clock_is_monotonic),
        cmocka_unit_test(test_lockstep_plant_restart_is_not_fresh),
        cmocka_unit_test(test_lockstep_tick_flood_is_never_active_and_recovers),
    };
    return cmocka_run_group_tests_name("tick", tests, NULL, NULL);
}
