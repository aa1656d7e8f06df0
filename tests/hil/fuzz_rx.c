/*
 * fuzz_rx.c - libFuzzer target on the virtual ECU's frame-receive path: the socket-side checks
 * (vecu_frame_from_raw, RIG_Tick parsing and the lockstep clock) and the core's
 * ecu_receive()/ecu_step(), driven by an arbitrary byte string interpreted as a sequence of
 * operations on a clock the fuzzer moves both ways:
 *
 *   op % 6 == 0  raw read:  n (1 byte) then n bytes as returned by read() -> vecu_frame_from_raw,
 *                           then ecu_receive stamped now
 *   op % 6 == 1  frame:     id selector, dlc, 8 data bytes, a byte whose bit 0 is "fix CRC" (byte 0
 *                           gets the correct E2E CRC, so the fuzzer reaches the counter, E2E,
 *                           plausibility and sensor checks; for PLANT_Auth: "fix tag", bytes
 *                           0..3 get the window's correct tag for its freshness, so the fuzzer
 *                           reaches AUTH_OK) and bits 1..7 a signed stamp offset (-64..63) x
 *                           100 us from now (63: 600 s ahead) -> ecu_receive, or PLANT_Auth ->
 *                           the aggregated MAC's verifier (auth.h) as vecu --auth-key runs it:
 *                           every frame the core accepted joins its window
 *   op % 6 == 2  step:      16-bit time advance in us (0..65535, bit 15: x 1000) -> ecu_step
 *   op % 6 == 3  health:    overflow/passive/bus-off bits -> ecu_set_can_health
 *   op % 6 == 4  tick:      2 bytes TICK_Index -> ecu_tick_clock (ecu_clock_fault when it goes
 *                           back, as vecu does), then a step at the clock's time
 *   op % 6 == 5  clock back: 16-bit amount (as op 2) subtracted from now -> ecu_step
 *
 * Oracles (abort() = a finding), after every step, on the frames the step sent:
 *   freshness  ACTIVE only if each RX row had a frame ecu_receive() returned ECU_RX_ACCEPTED for,
 *              stamped at most timeout_us before the step's time and not after it (uint32 ages,
 *              the core's own time; a stamp ahead is an age >= 2^31, never fresh);
 *   passive    not ACTIVE: CMD_StrutActive 0 and CMD_ForceRef 0; INIT and FAILSAFE command 0 V;
 *              DEGRADED only ramps: |CMD_Voltage| never grows and never changes sign. (In ACTIVE
 *              the ride scheduler's passive path may command the flow-follow voltage.)
 *   limits     |CMD_Voltage| <= v_max, CMD_Voltage = ecu_valve_mv(); state in 0..3; at most
 *              cap frames, DLC 2..8, 11-bit IDs, our own E2E CRC correct.
 *   auth       a PLANT_Auth that fails (AUTH_FAIL, AUTH_REPLAY) or a MISSING verdict leaves the
 *              verifier blocked; a step run while blocked (ecu_auth_fault before it, as vecu
 *              does) is never ACTIVE; a PLANT_Auth with the window's correct tag and a fresh
 *              freshness verifies (AUTH_OK) and unblocks.
 * Build: clang -fsanitize=fuzzer,address,undefined (mk/hil.mk, target hil-fuzz).
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <linux/can.h>

#include "crc8.h"
#include "ctl_config.h"
#include "ecu.h"
#include "auth.h"
#include "mac.h"
#include "suspension.h"
#include "tick.h"
#include "vecu_frame.h"

static const ecu_config_t cfg = CTL_CONFIG_INIT;

#define STAMP_FAR_AHEAD_US (600000000U)   /* op 1 offset 63: the "600 s in the future" */

/* Steps per state over the whole run, printed at exit: the oracles are only as good as the share
 * of steps they see in ACTIVE and DEGRADED. */
static uint64_t steps_in[4];

__attribute__((destructor)) static void print_coverage(void)
{
    fprintf(stderr, "fuzz_rx: steps checked by the oracles: INIT %llu, ACTIVE %llu, DEGRADED %llu, "
                    "FAILSAFE %llu\n", (unsigned long long)steps_in[0], (unsigned long long)steps_in[1],
            (unsigned long long)steps_in[2], (unsigned long long)steps_in[3]);
}

/* What the fuzzer itself saw accepted, per RX row: the freshness oracle's reference. */
typedef struct {
    bool accepted[ECU_RX_ROWS];
    uint32_t stamp_us[ECU_RX_ROWS];
    int16_t prev_mv;                  /* CMD_Voltage of the previous ValveCmd */
} shadow_t;

/* the aggregated MAC's verifier of this run (vecu --auth-key), with a fixed test key */
static auth_rx_t arx;
static const uint8_t auth_key[MAC_KEY_BYTES] = { 0x3aU, 0x91U, 0x5cU, 0x07U, 0xe2U, 0x44U, 0xb8U, 0x6dU };

/* A PLANT_Auth to the verifier; fix: its tag made the window's correct one for its freshness. */
static void auth_frame(ecu_frame_t *f, bool fix)
{
    const bool was_known = arx.fresh_known;
    const uint16_t last = arx.fresh;
    struct suspension_plant_auth_t m;
    const bool fits = (f->dlc == SUSPENSION_PLANT_AUTH_LENGTH)
                      && (suspension_plant_auth_unpack(&m, f->data, f->dlc) == 0);
    if (fix && fits) {
        mac_state_t t = arx.mac;
        const uint8_t fr[2] = { (uint8_t)(m.pau_freshness & 0xFFU), (uint8_t)(m.pau_freshness >> 8) };
        mac_update(&t, fr, 2U);
        m.pau_tag = mac_final(&t);
        (void)suspension_plant_auth_pack(f->data, &m, f->dlc);
    }
    const auth_result_t r = auth_rx_check(&arx, f, NULL);
    if ((r == AUTH_FAIL || r == AUTH_REPLAY) && !auth_rx_blocked(&arx)) {
        abort();   /* a failure that does not block */
    }
    if (fix && fits) {
        const uint16_t ahead = (uint16_t)(m.pau_freshness - last);
        const bool fresh = !was_known || (ahead >= 1U && ahead <= 0x7FFFU);
        if (fresh && (r != AUTH_OK || auth_rx_blocked(&arx))) {
            abort();   /* the window's own tag, fresh, not verified */
        }
    }
}

static void receive(ecu_t *ecu, shadow_t *sh, const ecu_frame_t *f, uint32_t stamp_us)
{
    if (f->id == SUSPENSION_PLANT_AUTH_FRAME_ID) {      /* vecu: to the verifier, not the core */
        ecu_frame_t a = *f;
        auth_frame(&a, false);
        return;
    }
    const ecu_rx_result_t rr = ecu_receive(ecu, f, stamp_us);
    if (rr == ECU_RX_ACCEPTED || rr == ECU_RX_SENSOR_FAULT) {
        (void)auth_rx_frame(&arx, f);
    }
    if (rr == ECU_RX_ACCEPTED) {
        uint8_t rows = 0U;
        const ecu_rx_policy_t *tab = ecu_rx_table(&rows);
        for (uint8_t r = 0U; r < rows; r++) {
            if (tab[r].id == f->id) {
                sh->accepted[r] = true;
                sh->stamp_us[r] = stamp_us;
            }
        }
    }
}

static void oracle_fresh(const ecu_t *ecu, const shadow_t *sh, uint32_t now_us)
{
    if (ecu_state(ecu) != (uint8_t)ECU_STATE_ACTIVE) {
        return;
    }
    uint8_t rows = 0U;
    const ecu_rx_policy_t *tab = ecu_rx_table(&rows);
    for (uint8_t r = 0U; r < rows; r++) {
        const uint32_t age = now_us - sh->stamp_us[r];
        if (!sh->accepted[r] || age > tab[r].timeout_us) {
            abort();   /* ACTIVE without a frame accepted within the timeout of the step's time */
        }
    }
}

static void check_tx(const ecu_t *ecu, shadow_t *sh, const ecu_frame_t *tx, uint8_t n, uint8_t cap,
                     uint32_t now_us)
{
    if (n > cap) {
        abort();
    }
    for (uint8_t i = 0; i < n; i++) {
        if (tx[i].dlc > 8U || tx[i].id > 0x7FFU || tx[i].dlc < 2U) {
            abort();
        }
        if (ecu_crc8_e2e((uint16_t)tx[i].id, &tx[i].data[1], (uint8_t)(tx[i].dlc - 1U)) != tx[i].data[0]) {
            abort();
        }
    }
    int16_t mv = ecu_valve_mv(ecu);
    if (mv > cfg.valve.v_max_mv || mv < -cfg.valve.v_max_mv) {
        abort();
    }
    uint8_t s = ecu_state(ecu);
    if (s > 3U) {
        abort();
    }
    if ((s == (uint8_t)ECU_STATE_INIT || s == (uint8_t)ECU_STATE_FAILSAFE) && mv != 0) {
        abort();
    }
    oracle_fresh(ecu, sh, now_us);
    steps_in[s]++;
    if (n >= 1U) {
        struct suspension_ecu_valve_cmd_t m;
        if (tx[0].id != SUSPENSION_ECU_VALVE_CMD_FRAME_ID ||
            suspension_ecu_valve_cmd_unpack(&m, tx[0].data, tx[0].dlc) != 0 || m.cmd_voltage != mv) {
            abort();
        }
        if (s != (uint8_t)ECU_STATE_ACTIVE) {
            const int32_t prev = sh->prev_mv;
            const int32_t cur = m.cmd_voltage;
            if (m.cmd_strut_active != 0U || m.cmd_force_ref != 0) {
                abort();   /* a command while not ACTIVE */
            }
            if ((cur > 0 && (prev < cur)) || (cur < 0 && (prev > cur))) {
                abort();   /* DEGRADED may only ramp toward 0 */
            }
        }
        sh->prev_mv = m.cmd_voltage;
    } else {
        sh->prev_mv = mv;
    }
}

/* A step as vecu --auth-key runs it: ecu_auth_fault first while the verifier is blocked; such a
 * step is never ACTIVE. */
static uint8_t auth_step(ecu_t *ecu, uint32_t now_us, ecu_frame_t *tx, uint8_t cap)
{
    const bool blocked = auth_rx_blocked(&arx);
    if (blocked) {
        ecu_auth_fault(ecu);
    }
    const uint8_t n = ecu_step(ecu, now_us, tx, cap);
    if (blocked && ecu_state(ecu) == (uint8_t)ECU_STATE_ACTIVE) {
        abort();   /* ACTIVE on inputs the MAC did not verify */
    }
    return n;
}

/* 16-bit amount of ops 2 and 5: microseconds, bit 15 set: (low 15 bits) x 1 ms. */
static uint32_t amount_us(const uint8_t *p)
{
    uint32_t d = (uint32_t)p[0] | ((uint32_t)p[1] << 8);
    if (d & 0x8000U) {
        d = (d & 0x7FFFU) * 1000U;   /* large jumps, including multi-second gaps */
    }
    return d;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ecu_t ecu;
    if (ecu_init(&ecu, &cfg) != ECU_OK) {
        abort();   /* the generated configuration must always be accepted */
    }
    shadow_t sh;
    memset(&sh, 0, sizeof sh);
    auth_rx_init(&arx, auth_key);
    ecu_tick_clock_t clk;
    ecu_tick_clock_init(&clk);
    uint32_t now = 0;
    size_t i = 0;
    while (i < size) {
        uint8_t op = data[i++];
        switch (op % 6U) {
        case 0: {
            if (i >= size) {
                return 0;
            }
            size_t n = data[i++];
            if (n > size - i) {
                n = size - i;
            }
            /* exact-size heap copy so ASan catches any read past what read() returned */
            uint8_t *buf = (uint8_t *)malloc(n ? n : 1U);
            if (buf == NULL) {
                return 0;
            }
            memcpy(buf, &data[i], n);
            ecu_frame_t f;
            if (vecu_frame_from_raw(buf, (ssize_t)n, &f) == VECU_RAW_OK) {
                if (f.dlc > 8U || f.id > 0x7FFU) {
                    abort();
                }
                receive(&ecu, &sh, &f, now);
            }
            free(buf);
            i += n;
            break;
        }
        case 1: {
            if (size - i < 11U) {
                return 0;
            }
            static const uint32_t ids[8] = {0x101U, 0x102U, 0x101U, 0x102U, 0x080U, SUSPENSION_PLANT_AUTH_FRAME_ID,
                                            0x7F0U, 0x7FFU};
            ecu_frame_t f;
            uint8_t sel = data[i];
            f.id = (sel & 0x80U) ? (uint32_t)(((uint32_t)data[i + 1] << 3) & 0x7FFU) : ids[sel & 7U];
            f.dlc = (uint8_t)(data[i + 1] % 9U);
            memcpy(f.data, &data[i + 2], 8);
            const bool fix = (data[i + 10] & 1U) != 0U;
            if (f.id == SUSPENSION_PLANT_AUTH_FRAME_ID) {
                auth_frame(&f, fix);
                i += 11U;
                break;
            }
            if (fix && f.dlc >= 1U) {
                f.data[0] = ecu_crc8_e2e((uint16_t)f.id, &f.data[1], (uint8_t)(f.dlc - 1U));
            }
            const int32_t off = (int32_t)(int8_t)data[i + 10] / 2;
            const uint32_t stamp = (off == 63) ? now + STAMP_FAR_AHEAD_US : now + (uint32_t)(off * 100);
            receive(&ecu, &sh, &f, stamp);
            i += 11U;
            break;
        }
        case 2:
        case 5: {
            if (size - i < 2U) {
                return 0;
            }
            const uint32_t d = amount_us(&data[i]);
            i += 2U;
            now = ((op % 6U) == 2U) ? now + d : now - d;
            ecu_frame_t tx[ECU_TX_MAX];
            uint8_t cap = (uint8_t)(op >> 6);   /* 0..3: exercise small and NULL-free capacities */
            if (cap > ECU_TX_MAX) {
                cap = ECU_TX_MAX;
            }
            uint8_t n = auth_step(&ecu, now, tx, cap);
            check_tx(&ecu, &sh, tx, n, cap, now);
            break;
        }
        case 3: {
            if (i >= size) {
                return 0;
            }
            ecu_can_health_t h;
            h.rx_overflow = (data[i] & 1U) != 0U;
            h.error_passive = (data[i] & 2U) != 0U;
            h.bus_off_count = (uint8_t)(data[i] >> 2);
            ecu_set_can_health(&ecu, &h);
            i++;
            break;
        }
        default: {
            if (size - i < 2U) {
                return 0;
            }
            ecu_frame_t f;
            f.id = VECU_RIG_TICK_ID;
            f.dlc = 2U;
            f.data[0] = data[i];
            f.data[1] = data[i + 1];
            i += 2U;
            uint16_t idx = 0;
            if (ecu_tick_index(&f, &idx)) {
                /* as vecu: the lockstep clock stays monotonic, a tick back is reported */
                if (ecu_tick_clock(&clk, idx, &now) == ECU_TICK_BACK) {
                    ecu_clock_fault(&ecu);
                }
                ecu_frame_t tx[ECU_TX_MAX];
                uint8_t n = auth_step(&ecu, now, tx, ECU_TX_MAX);
                check_tx(&ecu, &sh, tx, n, ECU_TX_MAX, now);
            }
            break;
        }
        }
    }
    /* NULL arguments must be refused, never dereferenced */
    (void)ecu_receive(&ecu, NULL, now);
    (void)ecu_step(&ecu, now + 1000U, NULL, 0U);
    return 0;
}
