/*
 * tick.c - RIG_Tick decoding and tick-index unwrap (see tick.h).
 */
#include <stddef.h>
#include "tick.h"
#include "suspension.h"

#define TICK_HALF_RANGE (0x8000U)   /* forward steps below this, back steps from it */
#define TICK_RANGE      (0x10000UL) /* TICK_Index is 16 bits */

bool ecu_tick_index(const ecu_frame_t *f, uint16_t *idx)
{
    bool ok = false;
    if ((f != NULL) && (idx != NULL) && (f->id == SUSPENSION_RIG_TICK_FRAME_ID) &&
        (f->dlc == SUSPENSION_RIG_TICK_LENGTH)) {
        struct suspension_rig_tick_t m;
        (void)suspension_rig_tick_unpack(&m, f->data, (size_t)SUSPENSION_RIG_TICK_LENGTH);
        *idx = m.tick_index;
        ok = true;
    }
    return ok;
}

uint32_t ecu_tick_extend(uint32_t prev_count, uint16_t idx)
{
    const uint16_t fwd = (uint16_t)(idx - (uint16_t)prev_count);   /* forward distance mod 2^16 */
    uint32_t r;
    if (fwd < TICK_HALF_RANGE) {
        r = prev_count + (uint32_t)fwd;
    } else {
        r = prev_count - (uint32_t)(TICK_RANGE - (uint32_t)fwd);
    }
    return r;
}
