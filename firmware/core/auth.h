/*
 * auth.h - the aggregated MAC of the ECU's bus (SecOC-style, docs/firmware-core.md "SecOC"):
 * every 20 ms each sender sends one 6-byte frame, a 32-bit HalfSipHash-2-4 tag (mac.h) over every
 * frame it sent in the window (ID low byte, ID high byte, the DLC payload bytes, in order) and
 * then the 16-bit freshness value of the window: PLANT_Auth for PLANT_Chassis and PLANT_Actuator,
 * ECU_Auth for ECU_ValveCmd (dbc/suspension.dbc). Pure, no I/O, no heap, no ecu_t: the port runs
 * it outside the control step (after ecu_step in the same loop turn, or in idle time) and tells
 * the core the verdict with ecu_auth_fault() (ecu.h).
 *
 * Verification (auth_rx_*): the port passes every frame ecu_receive() accepted (integrity and
 * sequence valid: ECU_RX_ACCEPTED or ECU_RX_SENSOR_FAULT) to auth_rx_frame, in arrival order, and
 * every PLANT_Auth frame to auth_rx_check. The verdict of a PLANT_Auth:
 *   AUTH_REPLAY      its freshness is not 1..32767 ahead (mod 2^16) of the last verified one:
 *                    a replayed or repeated PLANT_Auth; the window goes on (the frame closes
 *                    nothing); blocked
 *   AUTH_OK          the tag matches the frames accepted since the previous PLANT_Auth:
 *                    unblocked, its freshness is the new reference
 *   AUTH_FAIL        the tag does not match although no frame of the window was lost (every
 *                    row has at least a window's frames): frames the plant did not send were
 *                    accepted (a masquerade), or the tag is forged; blocked
 *   AUTH_UNVERIFIED  no match, but a row has fewer frames than a window holds (frames lost,
 *                    rejected, or the ECU started mid-window): nothing can be said
 * Every verdict but AUTH_REPLAY starts a new window. auth_rx_frame returns AUTH_MISSING (and
 * blocks) when the frames of RX_AUTH_MISS_WINDOWS windows (rx_policy.h) have arrived without a
 * verified one (a stripped PLANT_Auth, or windows kept unverifiable). While auth_rx_blocked()
 * the port calls ecu_auth_fault() before every step: the step's inputs are void, the supervisor
 * ramps to 0 V with the strut passive, and it qualifies again only after a verified window.
 * Before the first verified window any freshness is ahead.
 *
 * Generation (auth_tx_*): the port passes every ECU_ValveCmd it sent to auth_tx_frame and, on
 * the step after a PLANT_Auth that was not a replay, sends auth_tx_seal's ECU_Auth with that
 * PLANT_Auth's freshness (the plant's window counter is the freshness of both directions).
 *
 * Cost: HalfSipHash compresses a 4-byte word in 2 rounds (~14 ALU operations each), so a plant
 * window (20 x (10 + 8) bytes) is ~90 words, an ECU window (20 x 9 bytes) ~45 (docs).
 */
#ifndef AUTH_H
#define AUTH_H

#include <stdint.h>
#include <stdbool.h>
#include "ecu_port.h"
#include "mac.h"

#define AUTH_ROWS (2U)              /* PLANT_Chassis, PLANT_Actuator (ECU_RX_CHASSIS, ECU_RX_ACTUATOR) */

typedef enum {
    AUTH_OK = 0,
    AUTH_UNVERIFIED = 1,
    AUTH_FAIL = 2,
    AUTH_REPLAY = 3,
    AUTH_MISSING = 4,
    AUTH_NONE = 5,                  /* auth_rx_frame: the frame was absorbed, no verdict */
    AUTH_BAD_FRAME = 6              /* not a frame of the call (ID, DLC) or a NULL argument */
} auth_result_t;

typedef struct {
    uint8_t key[MAC_KEY_BYTES];
    mac_state_t mac;                /* the running window */
    uint16_t count[AUTH_ROWS];      /* frames absorbed per row in the window (saturating) */
    uint32_t since_ok;              /* frames absorbed since the last verified window */
    uint16_t fresh;                 /* freshness of the last verified window */
    bool fresh_known;
    bool blocked;
} auth_rx_t;

typedef struct {
    uint8_t key[MAC_KEY_BYTES];
    mac_state_t mac;                /* the running window of the frames sent */
} auth_tx_t;

/* Reset a for key[0..7] (a copy is kept): no window verified yet, not blocked. */
void auth_rx_init(auth_rx_t *a, const uint8_t key[MAC_KEY_BYTES]);

/* Absorb a frame ecu_receive accepted (PLANT_Chassis or PLANT_Actuator: AUTH_BAD_FRAME for any
 * other); AUTH_MISSING when it completes RX_AUTH_MISS_WINDOWS windows without a verified one,
 * else AUTH_NONE. */
auth_result_t auth_rx_frame(auth_rx_t *a, const ecu_frame_t *f);

/* The verdict of a PLANT_Auth frame (above); *freshness <- its freshness value (may be NULL). */
auth_result_t auth_rx_check(auth_rx_t *a, const ecu_frame_t *f, uint16_t *freshness);

/* True from a failure (AUTH_FAIL, AUTH_REPLAY, AUTH_MISSING) until a window verifies. */
bool auth_rx_blocked(const auth_rx_t *a);

/* Reset t for key[0..7] (a copy is kept), an empty window. */
void auth_tx_init(auth_tx_t *t, const uint8_t key[MAC_KEY_BYTES]);

/* Absorb a frame the ECU sent (ECU_ValveCmd; false and nothing absorbed for any other). */
bool auth_tx_frame(auth_tx_t *t, const ecu_frame_t *f);

/* *out <- ECU_Auth over the window with `freshness`; a new window starts. */
void auth_tx_seal(auth_tx_t *t, uint16_t freshness, ecu_frame_t *out);

#endif /* AUTH_H */
