/*
 * fuzz_rx.c - libFuzzer target on the virtual ECU's frame-receive path: the socket-side checks
 * (vecu_frame_from_raw, RIG_Tick parsing/extension) and the core's ecu_receive()/ecu_step(),
 * driven by an arbitrary byte string interpreted as a sequence of operations:
 *
 *   op % 5 == 0  raw read:  n (1 byte) then n bytes as returned by read() -> vecu_frame_from_raw
 *   op % 5 == 1  frame:     id selector, dlc, 8 data bytes, "fix CRC" bit -> ecu_receive
 *                           (with the fix bit, byte 0 gets the correct E2E CRC, so the fuzzer
 *                           reaches the counter, plausibility and sensor-fault checks)
 *   op % 5 == 2  step:      16-bit time advance in us (0..65535, may be 0 or huge) -> ecu_step
 *   op % 5 == 3  health:    overflow/passive/bus-off bits -> ecu_set_can_health
 *   op % 5 == 4  tick:      2 bytes -> ecu_tick_extend, then a step at that tick's time
 *
 * Invariants (abort() = a finding): valve command within +/-v_max, 0 V whenever the state is
 * INIT or FAILSAFE, state in 0..3, ecu_step never writes more frames than the capacity, every
 * emitted frame has DLC <= 8 and an 11-bit ID, and a correct CRC (E2E of our own frames).
 * Build: clang -fsanitize=fuzzer,address,undefined (mk/hil.mk, target hil-fuzz).
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <linux/can.h>

#include "crc8.h"
#include "ctl_config.h"
#include "ecu.h"
#include "tick.h"
#include "vecu_frame.h"

static const ecu_config_t cfg = CTL_CONFIG_INIT;

static void check_tx(const ecu_t *ecu, const ecu_frame_t *tx, uint8_t n, uint8_t cap)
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
    if (mv > cfg.v_max_mv || mv < -cfg.v_max_mv) {
        abort();
    }
    uint8_t s = ecu_state(ecu);
    if (s > 3U) {
        abort();
    }
    if ((s == (uint8_t)ECU_STATE_INIT || s == (uint8_t)ECU_STATE_FAILSAFE) && mv != 0) {
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ecu_t ecu;
    if (ecu_init(&ecu, &cfg) != ECU_OK) {
        abort();   /* the generated configuration must always be accepted */
    }
    uint32_t now = 0;
    uint32_t tick_ext = 0;
    size_t i = 0;
    while (i < size) {
        uint8_t op = data[i++];
        switch (op % 5U) {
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
                (void)ecu_receive(&ecu, &f, now);
            }
            free(buf);
            i += n;
            break;
        }
        case 1: {
            if (size - i < 11U) {
                return 0;
            }
            static const uint32_t ids[8] = {0x101U, 0x102U, 0x101U, 0x102U, 0x080U, 0x300U, 0x7F0U, 0x7FFU};
            ecu_frame_t f;
            uint8_t sel = data[i];
            f.id = (sel & 0x80U) ? (uint32_t)(((uint32_t)data[i + 1] << 3) & 0x7FFU) : ids[sel & 7U];
            f.dlc = (uint8_t)(data[i + 1] % 9U);
            memcpy(f.data, &data[i + 2], 8);
            if ((data[i + 10] & 1U) && f.dlc >= 1U) {
                f.data[0] = ecu_crc8_e2e((uint16_t)f.id, &f.data[1], (uint8_t)(f.dlc - 1U));
            }
            (void)ecu_receive(&ecu, &f, now);
            i += 11U;
            break;
        }
        case 2: {
            if (size - i < 2U) {
                return 0;
            }
            uint32_t d = (uint32_t)data[i] | ((uint32_t)data[i + 1] << 8);
            i += 2U;
            if (d & 0x8000U) {
                d = (d & 0x7FFFU) * 1000U;   /* large jumps, including multi-second gaps */
            }
            now += d;
            ecu_frame_t tx[ECU_TX_MAX];
            uint8_t cap = (uint8_t)(op >> 6);   /* 0..3: exercise small and NULL-free capacities */
            if (cap > ECU_TX_MAX) {
                cap = ECU_TX_MAX;
            }
            uint8_t n = ecu_step(&ecu, now, tx, cap);
            check_tx(&ecu, tx, n, cap);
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
                tick_ext = ecu_tick_extend(tick_ext, idx);
                now = tick_ext * 1000U;
                ecu_frame_t tx[ECU_TX_MAX];
                uint8_t n = ecu_step(&ecu, now, tx, ECU_TX_MAX);
                check_tx(&ecu, tx, n, ECU_TX_MAX);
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
