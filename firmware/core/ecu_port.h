/*
 * ecu_port.h - the types a port needs to talk to the portable core (see ecu.h for the calls).
 *
 * A port (firmware/port/<target>) owns the CAN controller or socket, the clock and the valve
 * output. It calls the core; the core never calls the port. Per control period:
 *
 *     for each received frame:  (void)ecu_receive(&ecu, &frame, now_us);
 *     every 1 ms (timer tick or lockstep RIG_Tick):
 *         n = ecu_step(&ecu, now_us, tx, ECU_TX_MAX);   send tx[0..n-1] in index order;
 *         apply ecu_valve_mv(&ecu) to the valve output and ecu_strut_active(&ecu) to the
 *         bypass solenoid (false = de-energised = bypass open: also the port's state at reset,
 *         in its fault handlers and whenever it does not step the core).
 *     whenever the CAN driver's health changes: ecu_set_can_health(&ecu, &health);
 *
 * Time is always a parameter (microseconds, free-running, wraps at 2^32; the core only ever
 * uses differences, so the wrap is harmless): tests fake the clock.
 *
 * RIG_Tick is lockstep-rig plumbing, not application data: it is NOT in the core's RX
 * table; a port that runs lockstep consumes it itself and calls ecu_step().
 */
#ifndef ECU_PORT_H
#define ECU_PORT_H

#include <stdint.h>
#include <stdbool.h>

#define ECU_FRAME_MAX_DLC (8U)
#define ECU_TX_MAX        (2U)   /* frames ecu_step() may emit in one period (ValveCmd, Status) */

/* A classic CAN 2.0A frame as the core sees it. */
typedef struct {
    uint32_t id;                      /* 11-bit standard identifier */
    uint8_t dlc;                      /* 0..8 */
    uint8_t data[ECU_FRAME_MAX_DLC];
} ecu_frame_t;

/*
 * One row of the receive policy table (ecu_rx_table()): default-deny, any ID not listed is
 * ignored by ecu_receive() and should be dropped by the port's hardware acceptance filter.
 * Every listed frame is E2E protected: byte 0 = CRC-8/SAE-J1850 over data_id lo, hi and bytes
 * 1..dlc-1; low nibble of byte 1 = 4-bit alive counter.
 */
typedef struct {
    uint32_t id;                      /* CAN ID to accept (exact match, 11 bit) */
    uint8_t dlc;                      /* required DLC; any other length is rejected */
    uint16_t data_id;                 /* E2E data ID folded into the CRC (= frame ID here) */
    uint32_t period_us;               /* nominal sender period */
    uint32_t timeout_us;              /* no valid frame for this long -> timeout fault */
    uint8_t max_delta_counter;        /* counter step accepted: 1 (none lost) .. this value */
} ecu_rx_policy_t;

/* CAN controller health, reported by the port; copied into ECU_Status. */
typedef struct {
    bool rx_overflow;                 /* a receive FIFO/socket overflow since last report */
    bool error_passive;               /* controller is error passive now */
    uint8_t bus_off_count;            /* bus-off events since start (core saturates at 7, ST_BusOffCount) */
} ecu_can_health_t;

#endif /* ECU_PORT_H */
