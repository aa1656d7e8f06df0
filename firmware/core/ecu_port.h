/*
 * ecu_port.h - the whole interface between the portable core and a port.
 *
 * A port (firmware/port/<target>) owns the CAN controller or socket, the clock and the
 * valve output. It calls the core; the core never calls the port. Per control period:
 *
 *     for each received frame:  ecu_receive(&ecu, &frame, now_us);
 *     every 1 ms (timer tick or lockstep RIG_Tick):
 *         n = ecu_step(&ecu, now_us, tx, ECU_TX_MAX);   send tx[0..n-1];
 *         apply ecu_valve_mv(&ecu) to the valve output.
 *
 * Time is always a parameter (microseconds, free-running, wraps at 2^32): tests fake the clock.
 * The core is implemented in firmware/core; this header only fixes the contract.
 */
#ifndef ECU_PORT_H
#define ECU_PORT_H

#include <stdint.h>

#define ECU_FRAME_MAX_DLC (8U)
#define ECU_TX_MAX        (2U)   /* frames ecu_step() may emit in one period */

typedef struct {
    uint32_t id;                      /* 11-bit standard identifier */
    uint8_t dlc;                      /* 0..8 */
    uint8_t data[ECU_FRAME_MAX_DLC];
} ecu_frame_t;

/* One row of the receive policy table: default-deny, anything not listed is rejected. */
typedef struct {
    uint32_t id;
    uint8_t dlc;
    uint16_t data_id;                 /* E2E data ID folded into the CRC */
    uint32_t period_us;               /* nominal period */
    uint32_t timeout_us;              /* no valid frame for this long -> timeout fault */
} ecu_rx_policy_t;

#endif /* ECU_PORT_H */
