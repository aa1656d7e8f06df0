/*
 * ctl.h - control law of docs/control-law.md in fixed point: LQR reference, reference model,
 * TDC force loop, open-loop inverse, saturation with anti-windup. No supervisor logic here.
 */
#ifndef CTL_H
#define CTL_H

#include <stdint.h>
#include <stdbool.h>
#include "ecu.h"

/* Piston velocity vrel = x2 - x4 in counts of 1e-4 m/s (x2: 1e-4 m/s, x4: 2e-4 m/s). Exact. */
int32_t ctl_vrel(int16_t x2_counts, int16_t x4_counts);

/*
 * Step 1: r = sat(-K.x, +/-force_limit), Q16.16 N. x in CAN counts.
 * Accumulator: |k| < 2^31, |x| <= 2^15, 4 terms -> |sum| < 2^48 in Q(k_frac) N, no overflow.
 * *sat <- true when the limit clipped r.
 */
q16_16_t ctl_lqr(const ecu_config_t *cfg, const int16_t x_counts[4], bool *sat);

/* Initial state of control-law.md: xm = F, F(-1) = F, vrel(-1) = vrel, u_a = ua_mv, and the
 * oscillation monitor from scratch (no de-tune). */
void ctl_init(ecu_tdc_state_t *s, int16_t f_counts, int32_t vrel, q16_16_t ua_mv);

/* An input fault in this period (ecu_t.rx_fault): the oscillation monitor's trips within its
 * memory after it are provisional (ecu.h, ecu_monitor_config_t). */
void ctl_input_fault(ecu_tdc_state_t *s);

/* The same for a new active episode of an initialised state: the monitor's history restarts,
 * its de-tune level is kept (it belongs to the actuator, not to the episode); the scheduler
 * restarts active with no history (a switch allowed at once). */
void ctl_reset(ecu_tdc_state_t *s, int16_t f_counts, int32_t vrel, q16_16_t ua_mv);

/*
 * Steps 2..6 for one period in cfg->mode (TDC or open loop): returns u_a(k) = sat(u(k),
 * +/-v_max) in Q16.16 mV and advances s (xm, F(k-1), vrel(k-1), u_a(k-1)); in TDC mode also
 * the oscillation monitor (s->detune) and, first, the mode scheduler (s->strut_active): while
 * it asks for the passive path the result is the flow-follow voltage sat((c/b) vrel) (the valve
 * passes the piston's own flow, the strut is nearly force-free) and the loop's memory follows
 * the inputs; the same for the first cfg->bypass_close_periods periods after ctl_reset and after
 * each switch back to active (the bypass shutting); the loop then starts bumpless from it. After
 * a road step's trip, until the dwell's age reaches cfg->sched.sched_step_zero_age, the passive
 * path's result is 0 V instead (the estimate's vrel is off by the edge).
 * Before all that, for the first cfg->sched.sched_settle periods after ctl_reset (scheduler on):
 * passive at 0 V, the loop's memory following the inputs, the scheduler not run.
 * *sat <- true when the valve limit clipped u of the active loop (never on the passive path).
 */
q16_16_t ctl_force_loop(const ecu_config_t *cfg, ecu_tdc_state_t *s, q16_16_t r_n,
                        int16_t f_counts, int32_t vrel, bool *sat);

/* The mode scheduler's road-step detector (docs/control-law.md, "Mode scheduler"): call once per
 * period before ctl_force_loop with the newest tyre deflection x3 (CHS_TireDefl counts).
 * s->road_step <- |x3 - x3 of the last call| > cfg->sched.sched_step_tc (false on the first call
 * after ctl_reset / ctl_init); the next ctl_force_loop's scheduler then goes passive at once. */
void ctl_observe_tyre(const ecu_config_t *cfg, ecu_tdc_state_t *s, int16_t x3_counts);

/* The road-step detector's second cue: call after ctl_observe_tyre with the estimator's
 * wheel-accel innovation of the same period (est_state_t.innov[1], Q16.16 counts). A value below
 * -cfg->sched.sched_wheel_innov (the wheel falling free off a pothole's edge, which the estimated
 * x3 shows ~8 periods late) sets s->road_step while the filtered |innovation| of the periods
 * before (s->cue_rough, updated here every call while there is a gate) is below sched_cue_rough (0 = no gate: a lone
 * edge on a smooth road, not a rough road's lift-off); sched_wheel_innov = 0 leaves it alone. */
void ctl_observe_wheel(const ecu_config_t *cfg, ecu_tdc_state_t *s, int32_t innov_q16);

/* The bypass request of the last ctl_force_loop: true = keep the bypass closed (strut active),
 * false = open it (passive path; ctl_force_loop returned 0 V). */
bool ctl_strut_active(const ecu_tdc_state_t *s);

#endif /* CTL_H */
