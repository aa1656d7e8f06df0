/*
 * tick.h - RIG_Tick, the lockstep rig's step trigger (dbc/suspension.dbc): its 16-bit TICK_Index
 * and the lockstep step clock, for every port that runs lockstep (linux vecu, stm32f446 with
 * PORT_LOCKSTEP). RIG_Tick is not in the core's RX table (ecu_port.h): the port consumes it and
 * calls ecu_step() at the clock's time.
 */
#ifndef TICK_H
#define TICK_H

#include <stdint.h>
#include <stdbool.h>
#include "ecu_port.h"

/* *idx <- TICK_Index of f when f is a RIG_Tick frame (ID and DLC of the DBC); false otherwise
 * (also for NULL arguments), *idx untouched. */
bool ecu_tick_index(const ecu_frame_t *f, uint16_t *idx);

/*
 * The lockstep step clock of a port: the core's time from RIG_Tick, monotonic by construction
 * (ecu.h, "Time"), never the tick index alone. A tick d = 1..32767 ahead of the previous one
 * advances the clock by d periods; a repeat or a tick behind it (a restarted plant, a duplicate,
 * a forged RIG_Tick) advances it by one period only and is reported as ECU_TICK_BACK, which the
 * port passes on with ecu_clock_fault() before it steps. Later ticks count from the new index.
 */
typedef struct {
    uint16_t index;                  /* TICK_Index of the newest tick */
    uint32_t now_us;                 /* core time of the newest tick's step */
    bool started;                    /* a tick arrived since ecu_tick_clock_init */
} ecu_tick_clock_t;

typedef enum {
    ECU_TICK_FIRST = 0,              /* first tick: clock starts at index * period */
    ECU_TICK_NEXT = 1,               /* one period ahead */
    ECU_TICK_GAP = 2,                /* 2..32767 periods ahead (ticks lost) */
    ECU_TICK_BACK = 3                /* repeat or behind: clock + 1 period, a clock fault */
} ecu_tick_event_t;

/* Reset c (no tick yet); a NULL c is ignored. */
void ecu_tick_clock_init(ecu_tick_clock_t *c);

/* Advance c to tick idx; *now_us <- the step time (c->now_us). NULL arguments: ECU_TICK_BACK,
 * nothing written. */
ecu_tick_event_t ecu_tick_clock(ecu_tick_clock_t *c, uint16_t idx, uint32_t *now_us);

#endif /* TICK_H */
