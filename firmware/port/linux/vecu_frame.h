/*
 * vecu_frame.h - the virtual ECU's socket-side frame checks, kept apart from main() so the
 * libFuzzer target (tests/hil/fuzz_rx.c) drives exactly the code the running ECU uses.
 */
#ifndef VECU_FRAME_H
#define VECU_FRAME_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include "ecu.h"

#include "suspension.h"

#define VECU_RIG_TICK_ID SUSPENSION_RIG_TICK_FRAME_ID   /* RIG_Tick: lockstep plumbing, never on a vehicle */

typedef enum {
    VECU_RAW_OK = 0,        /* classic 11-bit data frame, copied into *out */
    VECU_RAW_SHORT = 1,     /* read size is not CAN_MTU (truncated, CAN FD or garbage) */
    VECU_RAW_EFF = 2,       /* extended identifier */
    VECU_RAW_RTR = 3,       /* remote request */
    VECU_RAW_ERR = 4,       /* error frame */
    VECU_RAW_DLC = 5        /* can_dlc > 8 */
} vecu_raw_result_t;

/* Check a buffer returned by read()/recvmsg() of n bytes and convert it. Never reads past n. */
vecu_raw_result_t vecu_frame_from_raw(const void *buf, ssize_t n, ecu_frame_t *out);

/* The controller error classes vecu asks the kernel for (CAN_RAW_ERR_FILTER). */
#define VECU_ERR_MASK (CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED)

/* An error frame the kernel itself reported for this socket: not written by another socket
 * (raw.c sets MSG_DONTROUTE on frames that came from a local socket; a controller's reports have
 * none), of the error-frame length, and of a class vecu asked for. A report may carry other
 * classes beside it (drivers send CAN_ERR_CRTL | CAN_ERR_CNT with the error counters since Linux
 * 6.0, and PROT / BUSERROR bits with a bus error): those do not make it forged. */
bool vecu_error_from_kernel(const struct can_frame *cf, int msg_flags);

/* Apply a kernel error report to *health (bus-off count, error passive / active, overflow);
 * true when it changed what the ECU is told. */
bool vecu_error_apply(const struct can_frame *cf, ecu_can_health_t *health);

#endif /* VECU_FRAME_H */
