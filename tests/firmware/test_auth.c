/*
 * test_auth.c - the aggregated MAC (mac.c: HalfSipHash-2-4 on the reference's published vectors;
 * auth.c: window verification and generation) and the supervisor's answer to an auth failure
 * (ecu_auth_fault). The vectors are read from tests/vectors/mac/halfsiphash24_32.csv, the file the
 * Python implementation is checked against too (tests/python/test_secoc.py); found from the
 * repository root (make test-firmware) or from build/fw/cov (make coverage).
 */
#include <stdio.h>
#include <stdlib.h>
#include "fw_test.h"
#include "mac.h"
#include "auth.h"
#include "auth_link.h"
#include "rx_policy.h"

#define VECTORS "tests/vectors/mac/halfsiphash24_32.csv"
#define WINDOW (20U)       /* frames of each row per PLANT_Auth (the DBC's 20 ms over 1 ms) */

static const uint8_t key07[MAC_KEY_BYTES] = { 0U, 1U, 2U, 3U, 4U, 5U, 6U, 7U };
static const uint8_t rig_key[MAC_KEY_BYTES] = { 0x3aU, 0x91U, 0x5cU, 0x07U, 0xe2U, 0x44U, 0xb8U, 0x6dU };
static ecu_t ecu;

static int setup(void **state)
{
    (void)state;
    static ecu_config_t cfg;
    cfg = fw_cfg();
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    return 0;
}

static uint32_t tag_of(const uint8_t *msg, uint32_t n, uint32_t split)
{
    mac_state_t s;
    mac_init(&s, key07);
    mac_update(&s, msg, split);
    mac_update(&s, &msg[split], n - split);
    return mac_final(&s);
}

/* Every published vector (message 00 .. len-1 under key 00 .. 07), one-shot, byte by byte and
 * split at every point: the streaming state gives the reference's tag whatever the pieces. */
static void test_halfsiphash_reference_vectors(void **state)
{
    (void)state;
    FILE *fp = fopen(VECTORS, "r");
    if (fp == NULL) {
        fp = fopen("../../../" VECTORS, "r");
    }
    assert_non_null(fp);
    uint8_t msg[64];
    for (uint32_t i = 0U; i < 64U; i++) {
        msg[i] = (uint8_t)i;
    }
    char line[128];
    unsigned rows = 0U;
    while (fgets(line, (int)sizeof line, fp) != NULL) {
        unsigned len = 0U;
        char hex[16];
        if ((line[0] == '#') || (sscanf(line, "%u,%8s", &len, hex) != 2)) {
            continue;                                   /* comment or header */
        }
        uint8_t want[4];
        for (unsigned b = 0U; b < 4U; b++) {
            char two[3] = { hex[2U * b], hex[(2U * b) + 1U], '\0' };
            want[b] = (uint8_t)strtoul(two, NULL, 16);
        }
        const uint32_t tag_le = (uint32_t)want[0] | ((uint32_t)want[1] << 8U) | ((uint32_t)want[2] << 16U)
                                | ((uint32_t)want[3] << 24U);
        assert_true(len < 64U);
        for (uint32_t split = 0U; split <= len; split++) {
            assert_int_equal(tag_of(msg, len, split), tag_le);
        }
        mac_state_t s;
        mac_init(&s, key07);
        for (uint32_t i = 0U; i < len; i++) {
            mac_update(&s, &msg[i], 1U);
        }
        assert_int_equal(mac_final(&s), tag_le);
        rows++;
    }
    fclose(fp);
    assert_int_equal(rows, 64U);
}

/* ---- a plant as the rig's node runs it: its frames, its tag over them ---------------------- */
typedef struct {
    mac_state_t mac;
    uint16_t fresh;
    uint32_t k;
} plant_t;

static void plant_init(plant_t *p)
{
    mac_init(&p->mac, rig_key);
    p->fresh = 0U;
    p->k = 0U;
}

static void plant_absorb(plant_t *p, const ecu_frame_t *f)
{
    fw_mac_frame(&p->mac, f);
}

static ecu_frame_t plant_auth(plant_t *p)
{
    const ecu_frame_t f = fw_plant_auth(&p->mac, rig_key, p->fresh, 0U);
    p->fresh++;
    return f;
}

/* The port's loop turn (vecu's order): sample k's frames (accepted ones to the verifier), its
 * PLANT_Auth every WINDOW samples, ecu_auth_fault while blocked, the step. forge: the chassis
 * frame the ECU gets is a masquerader's (genuine one silenced: a perfect E2E stream), not the
 * plant's. Returns the last PLANT_Auth verdict of the turn (AUTH_NONE if none). */
static auth_result_t turn(plant_t *p, auth_rx_t *a, bool forge, bool send_auth)
{
    const int16_t x[4] = { 0, 0, 0, 0 };
    const uint32_t t = p->k * 1000U;
    ecu_frame_t c = fw_chassis_x((uint8_t)(p->k & 15U), x, 0U);
    ecu_frame_t act = fw_actuator_f((uint8_t)(p->k & 15U), 0, 0U);
    plant_absorb(p, &c);
    plant_absorb(p, &act);
    if (forge) {
        c = fw_chassis((uint8_t)(p->k & 15U), 100, 0, 0, 0U);       /* other data, valid CRC */
    }
    assert_int_equal(ecu_receive(&ecu, &c, t), ECU_RX_ACCEPTED);
    (void)auth_rx_frame(a, &c);
    assert_int_equal(ecu_receive(&ecu, &act, t), ECU_RX_ACCEPTED);
    (void)auth_rx_frame(a, &act);
    auth_result_t r = AUTH_NONE;
    if ((p->k % WINDOW) == (WINDOW - 1U)) {
        const ecu_frame_t af = plant_auth(p);
        if (send_auth) {
            r = auth_rx_check(a, &af, NULL);
        }
    }
    if (auth_rx_blocked(a)) {
        ecu_auth_fault(&ecu);
    }
    (void)fw_step_checked(&ecu, t + 100U);
    p->k++;
    return r;
}

/* Genuine windows verify; a masquerade (every chassis frame of a window forged, the E2E stream
 * perfect) fails at that window's PLANT_Auth: the step after it leaves ACTIVE with the strut
 * passive and ST_FltAuth, the inputs stay void until a window verifies, then the qualification
 * runs and the ECU is ACTIVE again. */
static void test_masquerade_window_fails_and_the_strut_goes_passive(void **state)
{
    (void)state;
    plant_t p;
    auth_rx_t a;
    plant_init(&p);
    auth_rx_init(&a, rig_key);
    for (uint32_t w = 0U; w < 3U; w++) {
        for (uint32_t i = 0U; i < WINDOW; i++) {
            const auth_result_t r = turn(&p, &a, false, true);
            assert_int_equal(r, (i == (WINDOW - 1U)) ? AUTH_OK : AUTH_NONE);
        }
    }
    assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);
    assert_true(ecu_strut_active(&ecu));
    uint32_t left = 0U;
    for (uint32_t i = 0U; i < WINDOW; i++) {
        const auth_result_t r = turn(&p, &a, true, true);
        if (i < (WINDOW - 1U)) {
            assert_int_equal(r, AUTH_NONE);
            assert_int_equal(ecu_state(&ecu), ECU_STATE_ACTIVE);    /* acted on: detected after the fact */
        } else {
            assert_int_equal(r, AUTH_FAIL);
            left = p.k;
        }
    }
    /* the window's PLANT_Auth came before this turn's step: that step already left ACTIVE */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_DEGRADED);
    assert_false(ecu_strut_active(&ecu));
    assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_AUTH) != 0U);
    /* the masquerader goes on: every window fails, never ACTIVE */
    for (uint32_t i = 0U; i < 3U * WINDOW; i++) {
        const auth_result_t r = turn(&p, &a, true, true);
        assert_true((r == AUTH_NONE) || (r == AUTH_FAIL));
        assert_false(ecu_strut_active(&ecu));
    }
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    /* genuine again: the first full window verifies, then the 20 ms qualification */
    uint32_t back = 0U;
    for (uint32_t i = 0U; (i < (3U * WINDOW)) && (back == 0U); i++) {
        (void)turn(&p, &a, false, true);
        if (ecu_state(&ecu) == (uint8_t)ECU_STATE_ACTIVE) {
            back = p.k;
        }
    }
    assert_false(auth_rx_blocked(&a));
    assert_true(back > left);
    assert_true(back <= left + (4U * WINDOW) + (2U * WINDOW) + 2U);
}

/* One sample's frames straight to the verifier (no ECU): the plant's tag covers both; lose_chs:
 * the chassis frame never reaches the verifier. Returns the worse of the two verdicts. */
static auth_result_t sample(plant_t *p, auth_rx_t *a, bool lose_chs)
{
    const ecu_frame_t c = fw_chassis((uint8_t)(p->k & 15U), 0, 0, 0, 0U);
    const ecu_frame_t act = fw_actuator((uint8_t)(p->k & 15U), 2048U, 2048U, 0U);
    plant_absorb(p, &c);
    plant_absorb(p, &act);
    const auth_result_t rc = lose_chs ? AUTH_NONE : auth_rx_frame(a, &c);
    const auth_result_t ra = auth_rx_frame(a, &act);
    p->k++;
    return (rc != AUTH_NONE) ? rc : ra;
}

/* A PLANT_Auth replayed (its freshness not ahead) is rejected and blocks; it closes no window,
 * so the genuine PLANT_Auth that follows verifies the window and unblocks. Freshness wraps. */
static void test_replayed_auth_frame_is_rejected_by_freshness(void **state)
{
    (void)state;
    plant_t p;
    auth_rx_t a;
    plant_init(&p);
    p.fresh = 0xFFFEU;                                  /* across the 16-bit wrap */
    auth_rx_init(&a, rig_key);
    ecu_frame_t old = { 0U, 0U, { 0U } };
    for (uint32_t w = 0U; w < 3U; w++) {
        for (uint32_t i = 0U; i < WINDOW; i++) {
            assert_int_equal(sample(&p, &a, false), AUTH_NONE);
        }
        old = plant_auth(&p);
        uint16_t fr = 0U;
        assert_int_equal(auth_rx_check(&a, &old, &fr), AUTH_OK);
        assert_int_equal(fr, (uint16_t)(p.fresh - 1U));
    }
    assert_int_equal(a.fresh, 0x0000U);                 /* 0xFFFE, 0xFFFF, 0x0000 verified */
    assert_int_equal(auth_rx_check(&a, &old, NULL), AUTH_REPLAY);   /* the newest, again */
    assert_true(auth_rx_blocked(&a));
    /* a genuine window after it still verifies: the replay closed nothing */
    for (uint32_t i = 0U; i < WINDOW; i++) {
        (void)sample(&p, &a, false);
    }
    const ecu_frame_t now = plant_auth(&p);
    assert_int_equal(auth_rx_check(&a, &now, NULL), AUTH_OK);
    assert_false(auth_rx_blocked(&a));
    /* a freshness 0x8000 or more ahead is behind: rejected */
    struct suspension_plant_auth_t m = { .pau_tag = 0U, .pau_freshness = (uint16_t)(a.fresh + 0x8000U) };
    ecu_frame_t far = now;
    (void)suspension_plant_auth_pack(far.data, &m, SUSPENSION_PLANT_AUTH_LENGTH);
    assert_int_equal(auth_rx_check(&a, &far, NULL), AUTH_REPLAY);
}

/* A window with a lost frame cannot be verified (AUTH_UNVERIFIED, not blocked); a stripped
 * PLANT_Auth blocks after RX_AUTH_MISS_WINDOWS windows of frames (AUTH_MISSING). */
static void test_lost_frames_are_unverified_and_a_stripped_mac_blocks(void **state)
{
    (void)state;
    plant_t p;
    auth_rx_t a;
    plant_init(&p);
    auth_rx_init(&a, rig_key);
    for (uint32_t i = 0U; i < WINDOW; i++) {
        (void)sample(&p, &a, i == 7U);                  /* one chassis frame lost */
    }
    const ecu_frame_t af = plant_auth(&p);
    assert_int_equal(auth_rx_check(&a, &af, NULL), AUTH_UNVERIFIED);
    assert_false(auth_rx_blocked(&a));
    auth_result_t r = AUTH_NONE;
    uint32_t frames = 0U;
    while (r == AUTH_NONE) {
        r = sample(&p, &a, false);
        frames += 2U;
    }
    assert_int_equal(r, AUTH_MISSING);
    /* 39 frames since the last verified window (none) were in the unverified one: the bound's
     * last frame is the chassis frame of the last sample */
    assert_int_equal(frames - 1U, (RX_AUTH_MISS_WINDOWS * 2U * WINDOW) - ((2U * WINDOW) - 1U));
    assert_true(auth_rx_blocked(&a));
    assert_int_equal(sample(&p, &a, false), AUTH_NONE);  /* reported once, still blocked */
    assert_true(auth_rx_blocked(&a));
}

/* The ECU's own tag: auth_tx_seal over the ValveCmd frames given, the freshness last; other
 * frames and NULLs are refused; the window restarts after the seal. */
static void test_ecu_auth_frame_is_the_tag_of_its_commands(void **state)
{
    (void)state;
    auth_tx_t t;
    auth_tx_init(&t, rig_key);
    mac_state_t ref;
    mac_init(&ref, rig_key);
    ecu_frame_t tx[ECU_TX_MAX];
    for (uint32_t k = 0U; k < WINDOW; k++) {
        const uint8_t n = ecu_step(&ecu, (k * 1000U) + 100U, tx, (uint8_t)ECU_TX_MAX);
        for (uint8_t i = 0U; i < n; i++) {
            const bool cmd = tx[i].id == SUSPENSION_ECU_VALVE_CMD_FRAME_ID;
            assert_int_equal(auth_tx_frame(&t, &tx[i]), cmd);
            if (cmd) {
                const uint8_t id[2] = { (uint8_t)(tx[i].id & 0xFFU), (uint8_t)(tx[i].id >> 8U) };
                mac_update(&ref, id, 2U);
                mac_update(&ref, tx[i].data, tx[i].dlc);
            }
        }
    }
    const uint8_t fr[2] = { 0x34U, 0x12U };
    mac_update(&ref, fr, 2U);
    ecu_frame_t out;
    auth_tx_seal(&t, 0x1234U, &out);
    struct suspension_ecu_auth_t m;
    assert_int_equal(out.id, SUSPENSION_ECU_AUTH_FRAME_ID);
    assert_int_equal(out.dlc, SUSPENSION_ECU_AUTH_LENGTH);
    assert_int_equal(suspension_ecu_auth_unpack(&m, out.data, out.dlc), 0);
    assert_int_equal(m.eau_freshness, 0x1234U);
    assert_int_equal(m.eau_tag, mac_final(&ref));
    /* an empty window: the tag of the freshness alone */
    ecu_frame_t out2;
    auth_tx_seal(&t, 0x1234U, &out2);
    mac_init(&ref, rig_key);
    mac_update(&ref, fr, 2U);
    assert_int_equal(suspension_ecu_auth_unpack(&m, out2.data, out2.dlc), 0);
    assert_int_equal(m.eau_tag, mac_final(&ref));
    assert_false(auth_tx_frame(NULL, &out));
    assert_false(auth_tx_frame(&t, NULL));
    ecu_frame_t long_cmd = tx[0];
    long_cmd.dlc = 9U;
    assert_false(auth_tx_frame(&t, &long_cmd));
    auth_tx_seal(NULL, 0U, &out);
    auth_tx_seal(&t, 0U, NULL);
    auth_tx_init(NULL, rig_key);
    auth_tx_init(&t, NULL);
}

/* Frames the verifier does not take, and NULLs. */
static void test_auth_rejects_what_is_not_its_frame(void **state)
{
    (void)state;
    auth_rx_t a;
    auth_rx_init(&a, rig_key);
    auth_rx_init(NULL, rig_key);
    auth_rx_init(&a, NULL);
    ecu_frame_t cmd = { SUSPENSION_ECU_VALVE_CMD_FRAME_ID, SUSPENSION_ECU_VALVE_CMD_LENGTH, { 0U } };
    assert_int_equal(auth_rx_frame(&a, &cmd), AUTH_BAD_FRAME);
    assert_int_equal(auth_rx_frame(NULL, &cmd), AUTH_BAD_FRAME);
    assert_int_equal(auth_rx_frame(&a, NULL), AUTH_BAD_FRAME);
    ecu_frame_t c = fw_chassis(0U, 0, 0, 0, 0U);
    c.dlc = 9U;
    assert_int_equal(auth_rx_frame(&a, &c), AUTH_BAD_FRAME);
    ecu_frame_t af = { SUSPENSION_PLANT_AUTH_FRAME_ID, SUSPENSION_PLANT_AUTH_LENGTH, { 0U } };
    assert_int_equal(auth_rx_check(NULL, &af, NULL), AUTH_BAD_FRAME);
    assert_int_equal(auth_rx_check(&a, NULL, NULL), AUTH_BAD_FRAME);
    af.dlc = 5U;
    assert_int_equal(auth_rx_check(&a, &af, NULL), AUTH_BAD_FRAME);
    af.dlc = SUSPENSION_PLANT_AUTH_LENGTH;
    af.id = SUSPENSION_ECU_AUTH_FRAME_ID;
    assert_int_equal(auth_rx_check(&a, &af, NULL), AUTH_BAD_FRAME);
    assert_false(auth_rx_blocked(NULL));
    ecu_auth_fault(NULL);
    static ecu_t unconfigured;
    ecu_auth_fault(&unconfigured);
    assert_int_equal(unconfigured.fault_flags, 0U);
}

/* The ports' shared loop turn (auth_link.h, vecu and stm32f446 call it): frames to the core and
 * the accepted ones into the window, PLANT_Auth to the verifier, ecu_auth_fault before the step
 * while blocked, ECU_Auth after the step that follows a PLANT_Auth, with its freshness. */
static void test_auth_link_runs_the_port_side_of_the_mac(void **state)
{
    (void)state;
    plant_t p;
    plant_t ecu_side;                               /* the node's reference tag of the commands */
    auth_link_t l;
    plant_init(&p);
    plant_init(&ecu_side);
    auth_link_init(&l, rig_key);
    ecu_frame_t tx[ECU_TX_MAX];
    ecu_frame_t af;
    uint32_t sent = 0U;
    for (uint32_t k = 0U; k < (4U * WINDOW); k++) {
        const bool forge = (k >= (2U * WINDOW)) && (k < (3U * WINDOW));
        const uint32_t t = k * 1000U;
        ecu_frame_t c = fw_chassis((uint8_t)(k & 15U), 0, 0, 0, 0U);
        const ecu_frame_t act = fw_actuator_f((uint8_t)(k & 15U), 0, 0U);
        plant_absorb(&p, &c);
        plant_absorb(&p, &act);
        if (forge) {
            c = fw_chassis((uint8_t)(k & 15U), 100, 0, 0, 0U);    /* a masquerader's, valid CRC */
        }
        ecu_rx_result_t r = ECU_RX_NULL;
        assert_int_equal(auth_link_receive(&l, &ecu, &c, t, &r), AUTH_NONE);
        assert_int_equal(r, ECU_RX_ACCEPTED);
        assert_int_equal(auth_link_receive(&l, &ecu, &act, t, NULL), AUTH_NONE);
        if ((k % WINDOW) == (WINDOW - 1U)) {
            const ecu_frame_t a = plant_auth(&p);
            assert_int_equal(auth_link_receive(&l, &ecu, &a, t, &r), forge ? AUTH_FAIL : AUTH_OK);
            assert_int_equal(r, ECU_RX_IGNORED);
        }
        /* blocked from the forged window's PLANT_Auth until the next window verifies */
        const bool blocked = (k >= ((3U * WINDOW) - 1U)) && (k < ((4U * WINDOW) - 1U));
        assert_int_equal(auth_link_before_step(&l, &ecu), blocked);
        (void)fw_step_checked(&ecu, t + 100U);
        tx[0] = fw_last_cmd;
        tx[1] = fw_chassis(0U, 0, 0, 0, 0U);                    /* not the ECU's: not absorbed */
        plant_absorb(&ecu_side, &fw_last_cmd);
        if (auth_link_after_step(&l, tx, 2U, &af)) {
            struct suspension_ecu_auth_t e;
            assert_int_equal(suspension_ecu_auth_unpack(&e, af.data, af.dlc), 0);
            assert_int_equal(e.eau_freshness, (uint16_t)(p.fresh - 1U));
            ecu_side.fresh = e.eau_freshness;
            const ecu_frame_t want = plant_auth(&ecu_side);     /* the same tag over the commands */
            assert_int_equal(e.eau_tag, (uint32_t)want.data[0] | ((uint32_t)want.data[1] << 8U)
                                        | ((uint32_t)want.data[2] << 16U) | ((uint32_t)want.data[3] << 24U));
            sent++;
        }
        if (blocked) {
            assert_false(ecu_strut_active(&ecu));
        }
        if (k == ((3U * WINDOW) - 1U)) {
            assert_true((ecu_fault_flags(&ecu) & ECU_FAULT_AUTH) != 0U);  /* on the step of the FAIL */
        }
    }
    assert_int_equal(sent, 4U);                     /* every PLANT_Auth answered once */
    assert_false(auth_rx_blocked(&l.rx));           /* the last window verified */
    /* NULLs */
    ecu_rx_result_t r = ECU_RX_ACCEPTED;
    assert_int_equal(auth_link_receive(NULL, &ecu, &af, 0U, &r), AUTH_BAD_FRAME);
    assert_int_equal(r, ECU_RX_NULL);
    assert_int_equal(auth_link_receive(&l, NULL, &af, 0U, NULL), AUTH_BAD_FRAME);
    assert_int_equal(auth_link_receive(&l, &ecu, NULL, 0U, NULL), AUTH_BAD_FRAME);
    assert_false(auth_link_before_step(NULL, &ecu));
    assert_false(auth_link_before_step(&l, NULL));
    assert_false(auth_link_after_step(NULL, tx, 0U, &af));
    assert_false(auth_link_after_step(&l, tx, 0U, NULL));
    assert_false(auth_link_after_step(&l, NULL, 1U, &af));
    auth_link_init(NULL, rig_key);
    auth_link_init(&l, NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_halfsiphash_reference_vectors),
        cmocka_unit_test_setup(test_masquerade_window_fails_and_the_strut_goes_passive, setup),
        cmocka_unit_test_setup(test_replayed_auth_frame_is_rejected_by_freshness, setup),
        cmocka_unit_test_setup(test_lost_frames_are_unverified_and_a_stripped_mac_blocks, setup),
        cmocka_unit_test_setup(test_ecu_auth_frame_is_the_tag_of_its_commands, setup),
        cmocka_unit_test_setup(test_auth_rejects_what_is_not_its_frame, setup),
        cmocka_unit_test_setup(test_auth_link_runs_the_port_side_of_the_mac, setup),
    };
    return cmocka_run_group_tests_name("auth", tests, NULL, NULL);
}
