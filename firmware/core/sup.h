/* sup.h - supervisor state machine (transitions documented at ecu_state_t in ecu.h). */
#ifndef SUP_H
#define SUP_H

#include <stdint.h>
#include <stdbool.h>
#include "ecu.h"

/* Start-of-step transitions from the input verdict; entering ACTIVE re-initialises the loop. */
void sup_transition(ecu_t *ecu, bool inputs_ok, uint32_t now_us);

/*
 * Valve voltage for this step in the current state, Q16.16 mV: ACTIVE runs the control law;
 * DEGRADED ramps the previous value toward 0 by ramp_mv_per_step and enters FAILSAFE at 0;
 * INIT/FAILSAFE give 0. Sets ecu->r_n, ecu->u_mv and ecu->strut_active (= state after this
 * step is ACTIVE and tdc.strut_active: the bypass solenoid command, CMD_StrutActive).
 */
void sup_output(ecu_t *ecu);

/* ST_LoopMode for the current state. */
uint8_t sup_loop_mode(const ecu_t *ecu);

#endif /* SUP_H */
