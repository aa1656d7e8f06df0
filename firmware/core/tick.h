/*
 * tick.h - RIG_Tick, the lockstep rig's step trigger (dbc/suspension.dbc): its 16-bit TICK_Index
 * and the unwrap to a 32-bit step count, for every port that runs lockstep (linux vecu, stm32f446
 * with PORT_LOCKSTEP). RIG_Tick is not in the core's RX table (ecu_port.h): the port consumes it
 * and calls ecu_step() at t = count * ECU_STEP_PERIOD_US.
 */
#ifndef TICK_H
#define TICK_H

#include <stdint.h>
#include <stdbool.h>
#include "ecu_port.h"

/* *idx <- TICK_Index of f when f is a RIG_Tick frame (ID and DLC of the DBC); false otherwise
 * (also for NULL arguments), *idx untouched. */
bool ecu_tick_index(const ecu_frame_t *f, uint16_t *idx);

/* The 32-bit tick count nearest prev_count whose low 16 bits are idx: a step of 0..32767 ticks
 * goes forward, 32768..65535 goes back by 65536 - step (a restarted plant or a repeat); mod 2^32. */
uint32_t ecu_tick_extend(uint32_t prev_count, uint16_t idx);

#endif /* TICK_H */
