/*
 * tick.c - RIG_Tick decoding and the lockstep step clock (see tick.h).
 */
#include <stddef.h>
#include "tick.h"
#include "ecu.h"
#include "suspension.h"

#define TICK_HALF_RANGE (0x8000U)   /* forward steps below this, back steps from it */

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

void ecu_tick_clock_init(ecu_tick_clock_t *c)
{
    if (c != NULL) {
        c->index = 0U;
        c->now_us = 0U;
        c->started = false;
    }
}

ecu_tick_event_t ecu_tick_clock(ecu_tick_clock_t *c, uint16_t idx, uint32_t *now_us)
{
    ecu_tick_event_t ev = ECU_TICK_BACK;
    if ((c != NULL) && (now_us != NULL)) {
        if (!c->started) {
            c->started = true;
            c->now_us = (uint32_t)idx * ECU_STEP_PERIOD_US;
            ev = ECU_TICK_FIRST;
        } else {
            const uint16_t fwd = (uint16_t)(idx - c->index);
            if ((fwd == 0U) || (fwd >= TICK_HALF_RANGE)) {
                c->now_us += ECU_STEP_PERIOD_US;
            } else {
                c->now_us += (uint32_t)fwd * ECU_STEP_PERIOD_US;
                ev = (fwd == 1U) ? ECU_TICK_NEXT : ECU_TICK_GAP;
            }
        }
        c->index = idx;
        *now_us = c->now_us;
    }
    return ev;
}
