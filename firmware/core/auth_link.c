/*
 * auth_link.c - the ports' shared use of the aggregated MAC (auth_link.h).
 */
#include <stddef.h>
#include "auth_link.h"
#include "suspension.h"

void auth_link_init(auth_link_t *l, const uint8_t key[MAC_KEY_BYTES])
{
    if ((l != NULL) && (key != NULL)) {
        auth_rx_init(&l->rx, key);
        auth_tx_init(&l->tx, key);
        l->reply_fresh = 0U;
        l->reply = false;
    }
}

auth_result_t auth_link_receive(auth_link_t *l, ecu_t *ecu, const ecu_frame_t *f, uint32_t now_us,
                                ecu_rx_result_t *rx)
{
    auth_result_t v = AUTH_BAD_FRAME;
    ecu_rx_result_t r = ECU_RX_NULL;
    if ((l != NULL) && (ecu != NULL) && (f != NULL)) {
        if (f->id == SUSPENSION_PLANT_AUTH_FRAME_ID) {
            uint16_t fresh = 0U;
            v = auth_rx_check(&l->rx, f, &fresh);
            r = ECU_RX_IGNORED;
            if ((v == AUTH_OK) || (v == AUTH_UNVERIFIED) || (v == AUTH_FAIL)) {
                l->reply = true;
                l->reply_fresh = fresh;
            }
        } else {
            r = ecu_receive(ecu, f, now_us);
            v = AUTH_NONE;
            if ((r == ECU_RX_ACCEPTED) || (r == ECU_RX_SENSOR_FAULT)) {
                v = auth_rx_frame(&l->rx, f);
            }
        }
    }
    if (rx != NULL) {
        *rx = r;
    }
    return v;
}

bool auth_link_before_step(const auth_link_t *l, ecu_t *ecu)
{
    const bool blocked = (ecu != NULL) && auth_rx_blocked((l != NULL) ? &l->rx : NULL);
    if (blocked) {
        ecu_auth_fault(ecu);
    }
    return blocked;
}

bool auth_link_after_step(auth_link_t *l, const ecu_frame_t *tx, uint8_t n, ecu_frame_t *out)
{
    bool send = false;
    if ((l != NULL) && (out != NULL)) {
        if (tx != NULL) {
            for (uint8_t i = 0U; i < n; i++) {
                (void)auth_tx_frame(&l->tx, &tx[i]);
            }
        }
        if (l->reply) {
            auth_tx_seal(&l->tx, l->reply_fresh, out);
            l->reply = false;
            send = true;
        }
    }
    return send;
}
