/*
 * auth_link.h - the port side of the aggregated MAC (auth.h), the same for every port (vecu
 * --auth-key, stm32f446): which frame goes where, when the core is told, when ECU_Auth is sent.
 * Pure, no I/O; the port sends the frames and counts the verdicts. Per loop turn, outside
 * ecu_step:
 *
 *     on every received frame:  v = auth_link_receive(&l, &ecu, &frame, now_us, &rx);
 *         a PLANT_Auth goes to the verifier (v = its verdict, auth.h; *rx = ECU_RX_IGNORED),
 *         any other frame to ecu_receive (*rx = its result) and, if the core accepted it
 *         (ECU_RX_ACCEPTED or ECU_RX_SENSOR_FAULT), into the window (v = AUTH_MISSING or
 *         AUTH_NONE);
 *     before each ecu_step:     (void)auth_link_before_step(&l, &ecu);  ecu_auth_fault while
 *         the verifier is blocked (true then);
 *     after the step's frames tx[0..n-1] are sent:
 *         if (auth_link_after_step(&l, tx, n, &af)) { send af (ECU_Auth) }
 *         the ECU_ValveCmd join the ECU's window; after a PLANT_Auth that was not a replay (OK,
 *         UNVERIFIED or FAIL) the next step's frames are followed by ECU_Auth with its freshness.
 */
#ifndef AUTH_LINK_H
#define AUTH_LINK_H

#include <stdint.h>
#include <stdbool.h>
#include "auth.h"
#include "ecu.h"

typedef struct {
    auth_rx_t rx;
    auth_tx_t tx;
    uint16_t reply_fresh;           /* freshness of the PLANT_Auth to answer */
    bool reply;                     /* a PLANT_Auth to answer after the next step */
} auth_link_t;

/* Reset l for key[0..7] (auth_rx_init, auth_tx_init), nothing to answer. */
void auth_link_init(auth_link_t *l, const uint8_t key[MAC_KEY_BYTES]);

/* One received frame (above). NULL arguments: AUTH_BAD_FRAME, *rx (if given) = ECU_RX_NULL. */
auth_result_t auth_link_receive(auth_link_t *l, ecu_t *ecu, const ecu_frame_t *f, uint32_t now_us,
                                ecu_rx_result_t *rx);

/* Before ecu_step: ecu_auth_fault(ecu) while blocked; true if it was called. */
bool auth_link_before_step(const auth_link_t *l, ecu_t *ecu);

/* After the step's frames: absorb the ECU_ValveCmd of tx[0..n-1]; true and *out = ECU_Auth when
 * a PLANT_Auth awaits its answer (answered once). */
bool auth_link_after_step(auth_link_t *l, const ecu_frame_t *tx, uint8_t n, ecu_frame_t *out);

#endif /* AUTH_LINK_H */
