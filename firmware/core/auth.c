/*
 * auth.c - the aggregated MAC's window verification and generation (auth.h). The window sizes
 * come from the DBC's cycle times (generated suspension.h), the miss bound from rx_policy.h.
 */
#include <stddef.h>
#include "auth.h"
#include "suspension.h"
#include "rx_policy.h"

/* frames of each row in one PLANT_Auth window */
#define AUTH_CHS_PER_WINDOW (SUSPENSION_PLANT_AUTH_CYCLE_TIME_MS / SUSPENSION_PLANT_CHASSIS_CYCLE_TIME_MS)
#define AUTH_ACT_PER_WINDOW (SUSPENSION_PLANT_AUTH_CYCLE_TIME_MS / SUSPENSION_PLANT_ACTUATOR_CYCLE_TIME_MS)
#define AUTH_MISS_FRAMES (RX_AUTH_MISS_WINDOWS * (AUTH_CHS_PER_WINDOW + AUTH_ACT_PER_WINDOW))
#define AUTH_AHEAD_MAX (0x7FFFU)    /* freshness accepted 1..this ahead of the last verified */

static void copy_key(uint8_t dst[MAC_KEY_BYTES], const uint8_t src[MAC_KEY_BYTES])
{
    for (uint8_t i = 0U; i < MAC_KEY_BYTES; i++) {
        dst[i] = src[i];
    }
}

/* The MAC's view of a frame: ID low byte, ID high byte, the payload. */
static void absorb(mac_state_t *m, const ecu_frame_t *f)
{
    uint8_t id[2];
    id[0] = (uint8_t)(f->id & 0xFFU);
    id[1] = (uint8_t)((f->id >> 8U) & 0xFFU);
    mac_update(m, id, 2U);
    mac_update(m, f->data, (uint32_t)f->dlc);
}

/* The tag of the window so far with `freshness` appended (the window itself goes on). */
static uint32_t window_tag(const mac_state_t *m, uint16_t freshness)
{
    mac_state_t t;
    t = *m;
    uint8_t fr[2];
    fr[0] = (uint8_t)(freshness & 0xFFU);
    fr[1] = (uint8_t)(freshness >> 8U);
    mac_update(&t, fr, 2U);
    return mac_final(&t);
}

static void rx_new_window(auth_rx_t *a)
{
    mac_init(&a->mac, a->key);
    a->count[0] = 0U;
    a->count[1] = 0U;
}

void auth_rx_init(auth_rx_t *a, const uint8_t key[MAC_KEY_BYTES])
{
    if ((a != NULL) && (key != NULL)) {
        copy_key(a->key, key);
        rx_new_window(a);
        a->since_ok = 0U;
        a->fresh = 0U;
        a->fresh_known = false;
        a->blocked = false;
    }
}

auth_result_t auth_rx_frame(auth_rx_t *a, const ecu_frame_t *f)
{
    auth_result_t r = AUTH_BAD_FRAME;
    if ((a != NULL) && (f != NULL) && (f->dlc <= ECU_FRAME_MAX_DLC)) {
        uint8_t row = AUTH_ROWS;
        if (f->id == SUSPENSION_PLANT_CHASSIS_FRAME_ID) {
            row = 0U;
        } else if (f->id == SUSPENSION_PLANT_ACTUATOR_FRAME_ID) {
            row = 1U;
        } else {
            /* not a frame the plant's tag covers */
        }
        if (row < AUTH_ROWS) {
            absorb(&a->mac, f);
            if (a->count[row] < UINT16_MAX) {
                a->count[row]++;
            }
            r = AUTH_NONE;
            if (a->since_ok < AUTH_MISS_FRAMES) {
                a->since_ok++;
                if (a->since_ok == AUTH_MISS_FRAMES) {
                    a->blocked = true;
                    r = AUTH_MISSING;
                }
            }
        }
    }
    return r;
}

auth_result_t auth_rx_check(auth_rx_t *a, const ecu_frame_t *f, uint16_t *freshness)
{
    auth_result_t r = AUTH_BAD_FRAME;
    struct suspension_plant_auth_t m;
    if ((a != NULL) && (f != NULL) && (f->id == SUSPENSION_PLANT_AUTH_FRAME_ID)
        && (f->dlc == SUSPENSION_PLANT_AUTH_LENGTH)
        && (suspension_plant_auth_unpack(&m, f->data, (size_t)f->dlc) == 0)) {
        const uint16_t ahead = (uint16_t)(m.pau_freshness - a->fresh);
        if (freshness != NULL) {
            *freshness = m.pau_freshness;
        }
        if (a->fresh_known && ((ahead == 0U) || (ahead > AUTH_AHEAD_MAX))) {
            a->blocked = true;
            r = AUTH_REPLAY;
        } else {
            if (window_tag(&a->mac, m.pau_freshness) == m.pau_tag) {
                a->fresh = m.pau_freshness;
                a->fresh_known = true;
                a->blocked = false;
                a->since_ok = 0U;
                r = AUTH_OK;
            } else if ((a->count[0] >= AUTH_CHS_PER_WINDOW) && (a->count[1] >= AUTH_ACT_PER_WINDOW)) {
                a->blocked = true;
                r = AUTH_FAIL;
            } else {
                r = AUTH_UNVERIFIED;
            }
            rx_new_window(a);
        }
    }
    return r;
}

bool auth_rx_blocked(const auth_rx_t *a)
{
    return (a != NULL) && a->blocked;
}

void auth_tx_init(auth_tx_t *t, const uint8_t key[MAC_KEY_BYTES])
{
    if ((t != NULL) && (key != NULL)) {
        copy_key(t->key, key);
        mac_init(&t->mac, t->key);
    }
}

bool auth_tx_frame(auth_tx_t *t, const ecu_frame_t *f)
{
    const bool ok = (t != NULL) && (f != NULL) && (f->id == SUSPENSION_ECU_VALVE_CMD_FRAME_ID)
                    && (f->dlc <= ECU_FRAME_MAX_DLC);
    if (ok) {
        absorb(&t->mac, f);
    }
    return ok;
}

void auth_tx_seal(auth_tx_t *t, uint16_t freshness, ecu_frame_t *out)
{
    if ((t != NULL) && (out != NULL)) {
        struct suspension_ecu_auth_t m;
        m.eau_tag = window_tag(&t->mac, freshness);
        m.eau_freshness = freshness;
        out->id = SUSPENSION_ECU_AUTH_FRAME_ID;
        out->dlc = SUSPENSION_ECU_AUTH_LENGTH;
        (void)suspension_ecu_auth_pack(out->data, &m, (size_t)SUSPENSION_ECU_AUTH_LENGTH);
        mac_init(&t->mac, t->key);
    }
}
