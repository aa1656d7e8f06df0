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

/* The lockstep port loop as vecu runs it: frames stamped with the coming step's time, a step per
 * tick, a tick that goes back reported with ecu_clock_fault. */
typedef struct {
    ecu_t e;
    ecu_config_t cfg;
    ecu_tick_clock_t c;
    ecu_frame_t tx[ECU_TX_MAX];
    uint32_t now;
    uint32_t last_fresh;     /* stamp of the newest sensor frames */
} lockstep_t;

static void lockstep_init(lockstep_t *l)
{
    l->cfg = fw_cfg();
    assert_int_equal(ecu_init(&l->e, &l->cfg), ECU_OK);
    ecu_tick_clock_init(&l->c);
    l->now = 0U;
    l->last_fresh = 0U;
}

static void lockstep_tick(lockstep_t *l, uint16_t idx)
{
    if (ecu_tick_clock(&l->c, idx, &l->now) == ECU_TICK_BACK) {
        ecu_clock_fault(&l->e);
    }
    (void)ecu_step(&l->e, l->now, l->tx, ECU_TX_MAX);
}

/* Issue 14: "the tick index restarts at 0 (plant restart): ECU ACTIVE for 2,010 ticks with no
 * fresh sensor data". The plant restarts and sends ticks without sensor frames: the ECU is never
 * ACTIVE without a frame accepted within the timeout of the core's time. */
static void test_lockstep_plant_restart_is_not_fresh(void **state)
{
    (void)state;
    static lockstep_t l;
    const int16_t x[4] = { 0, 0, 0, 0 };
    lockstep_init(&l);
    for (uint32_t k = 1U; k <= 3000U; k++) {
        fw_feed(&l.e, k, l.c.now_us + 1000U, x, 0);
        l.last_fresh = l.c.now_us + 1000U;
        lockstep_tick(&l, (uint16_t)k);
    }
    assert_int_equal(ecu_state(&l.e), ECU_STATE_ACTIVE);
    uint32_t active_steps = 0U;
    for (uint32_t k = 0U; k < 2010U; k++) {                  /* restarted plant: ticks only */
        lockstep_tick(&l, (uint16_t)k);
        if (ecu_state(&l.e) == (uint8_t)ECU_STATE_ACTIVE) {
            active_steps++;
            assert_true((uint32_t)(l.now - l.last_fresh) <= 3500U);
        }
    }
    assert_int_equal(active_steps, 0U);
    assert_int_equal(ecu_state(&l.e), ECU_STATE_FAILSAFE);
}

static uint32_t lcg_next(uint32_t *s)
{
    *s = (*s * 1664525U) + 1013904223U;
    return *s >> 16;
}

/* Issue 14, the tick flood (tests/hil/test_attacks.py's tick_flood): forged RIG_Tick frames between
 * the genuine ones - the genuine next index sent first (a forged NEXT), a repeat of the last
 * genuine one, random indices - and a burst of queued forged ticks stepped back to back (the
 * catch-up of a loaded lockstep ECU). In lockstep the core's time is the tick clock: a forged
 * tick never makes two steps closer than a period (BACK adds one, a forward one leaps), so the
 * core runs ahead of the plant, never faster than its own clock, and what guards the ride is
 * freshness and the qualification: a forged tick goes back (TICK_BACK, the rows forgotten), leaps
 * ahead (STEP_LATE, timeouts) or, a forged NEXT, makes the genuine tick a repeat (TICK_BACK).
 * The ECU is never ACTIVE from the first forged tick until a qualification of genuine ticks after
 * the last one, never ACTIVE on a frame older than the timeout, and ACTIVE again after the flood.
 * Without ecu_clock_fault on a tick that goes back (the port's duty) this test fails: repeated
 * ticks alone would double the step rate while ACTIVE. */
static void test_lockstep_tick_flood_is_never_active_and_recovers(void **state)
{
    (void)state;
    static lockstep_t l;
    uint32_t seed = 14U;
    uint32_t forged = 0U;
    uint32_t back_at = 0U;
    lockstep_init(&l);
    const uint32_t qual_steps = l.cfg.supervisor.qual_us / 1000U;
    for (uint32_t k = 1U; k <= 3000U; k++) {
        const bool flood = (k >= 1000U) && (k < 1500U);
        uint32_t n_forged = flood ? (lcg_next(&seed) % 3U) : 0U;
        if (k == 1300U) {
            n_forged = 40U;                                  /* a queue stepped back to back */
        }
        const ecu_frame_t ch = fw_chassis((uint8_t)(k & 15U), 0, 0, 0, 0U);
        const ecu_frame_t ac = fw_actuator((uint8_t)(k & 15U), 0, 0, 0U);
        (void)ecu_receive(&l.e, &ch, l.c.now_us + 1000U);
        (void)ecu_receive(&l.e, &ac, l.c.now_us + 1000U);
        l.last_fresh = l.c.now_us + 1000U;
        for (uint32_t j = 0U; j < n_forged; j++) {
            const uint32_t pick = lcg_next(&seed) & 3U;
            const uint16_t idx = (pick == 0U) ? (uint16_t)k
                                 : ((pick == 1U) ? (uint16_t)(k - 1U) : (uint16_t)lcg_next(&seed));
            lockstep_tick(&l, idx);
            forged++;
            assert_int_not_equal(ecu_state(&l.e), ECU_STATE_ACTIVE);
        }
        lockstep_tick(&l, (uint16_t)k);
        if (ecu_state(&l.e) == (uint8_t)ECU_STATE_ACTIVE) {
            assert_true((uint32_t)(l.now - l.last_fresh) <= 3500U);
            /* not from the first forged tick until a qualification after the last one */
            assert_true((k < 1000U) || (k >= (1500U + qual_steps)));
            if ((k >= 1500U) && (back_at == 0U)) {
                back_at = k;
            }
        }
        if (k == 999U) {
            assert_int_equal(ecu_state(&l.e), ECU_STATE_ACTIVE);
        }
    }
    assert_true((back_at > 0U) && (back_at <= 1600U));       /* ACTIVE again after the flood */
    assert_true(forged > 500U);
    assert_int_equal(ecu_state(&l.e), ECU_STATE_ACTIVE);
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
