/*
 * vecu_frame.h - the virtual ECU's socket-side frame checks, kept apart from main() so the
 * libFuzzer target (tests/hil/fuzz_rx.c) drives exactly the code the running ECU uses.
 */
#ifndef VECU_FRAME_H
#define VECU_FRAME_H

#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>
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

#endif /* VECU_FRAME_H */
