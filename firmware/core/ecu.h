/*
 * ecu.h - public API of the active-suspension ECU core (fixed-point LQR + TDC force loop,
 * input validation, supervisor). Pure C11, no I/O, no heap, no floats, no recursion.
 *
 * Contract with the float golden model: docs/control-law.md. Bus contract: dbc/suspension.dbc.
 * Port interface types: ecu_port.h. Fixed-point helpers and Q-format types: fxp.h.
 *
 * Usage (one instance per ECU; all state lives in the ecu_t the port allocates statically):
 *
 *     #include "ecu.h"
 *     #include "ctl_config.h"                     generated: CTL_CONFIG_INIT initialiser
 *     static ecu_t ecu;
 *     static const ecu_config_t cfg = CTL_CONFIG_INIT;
 *     if (ecu_init(&ecu, &cfg) != ECU_OK) { keep the valve at 0 V, do not call ecu_step }
 *     on every CAN frame:   (void)ecu_receive(&ecu, &frame, now_us);
 *     every 1 ms:           n = ecu_step(&ecu, now_us, tx, ECU_TX_MAX);  send tx[0..n-1];
 *                           valve <- ecu_valve_mv(&ecu); bypass solenoid <- ecu_strut_active(&ecu)
 *
 * Units of the configuration (all integers; write them with plant_sim/control/header.py):
 *   - the bus carries the strut's sensor readings (PLANT_Chassis: body and wheel acceleration,
 *     travel; PLANT_Actuator: the two chamber pressures), never the state: every step the state
 *     estimator (est.h, its gains in ecu_config_t.est) turns them into x_hat, in the core's state
 *     counts, and the force Ap (pA - pB) (est_force_n, rounded to whole N for the TDC loop);
 *   - LQR gains act on the state counts (plant_sim/control/tuning/state_counts.toml): k[i] is N
 *     per count of x_i in Q(31-k_frac).k_frac, i.e. k_n_per_count[i] = K_i[SI] * scale_i * 2^k_frac,
 *     where scale = {1e-5 m, 1e-4 m/s, 1e-6 m, 2e-4 m/s} for x1..x4.
 *   - forces are Q16.16 N, voltages Q16.16 mV (1 count of CMD_Voltage = 1 mV),
 *   - ratios T/tau and the pole estimate phi_hat are Q2.30 (1.0 = 2^30),
 *   - piston velocity vrel = x2 - x4 is carried in counts of 1e-4 m/s (vrel = x2c - 2*x4c, exact).
 *
 * Thread safety: ecu_receive() and ecu_step() must not run concurrently on one ecu_t (a port
 * that receives in an ISR queues frames and drains them before ecu_step, or masks the CAN IRQ).
 */
#ifndef ECU_H
#define ECU_H

#include <stdint.h>
#include <stdbool.h>
#include "ecu_port.h"
#include "fxp.h"
#include "est.h"
#include "sens.h"
#include "suspension_flags.h"

/* ---- return codes -------------------------------------------------------------------- */
typedef enum {
    ECU_OK = 0,
    ECU_ERR_NULL = 1,          /* a pointer argument was NULL */
    ECU_ERR_CONFIG = 2,        /* a configuration value out of its documented range */
    ECU_ERR_UNSTABLE = 3       /* TDC gains outside the discrete stability bound */
} ecu_status_t;

/* Result of ecu_receive() for one frame. */
typedef enum {
    ECU_RX_ACCEPTED = 0,       /* valid; its signals are the newest data */
    ECU_RX_IGNORED = 1,        /* ID not in the RX table (default-deny); not counted */
    ECU_RX_BAD_DLC = 2,
    ECU_RX_BAD_CRC = 3,
    ECU_RX_BAD_COUNTER = 4,    /* repeat (delta 0) or jump beyond max_delta_counter */
    ECU_RX_IMPLAUSIBLE = 5,    /* a signal outside its plausibility limit */
    ECU_RX_SENSOR_FAULT = 6,   /* integrity ok, but the sender flags its sensor faulty */
    ECU_RX_NULL = 7
} ecu_rx_result_t;

/* ---- supervisor ----------------------------------------------------------------------- */
/*
 * Values equal ST_State in the DBC. Transitions (evaluated once per ecu_step):
 *   INIT     -> ACTIVE    inputs valid continuously for qual_us (controller initialised then)
 *   ACTIVE   -> DEGRADED  inputs invalid: a row timed out (no valid frame for timeout_us), its
 *                         newest frame carries the sensor-fault bit, or the sensor monitor (sens.h)
 *                         found a strut sensor faulty (latched until ecu_init: no way back)
 *   DEGRADED -> FAILSAFE  fail-safe ramp reached 0 V (at most v_max_mv/ramp_mv_per_step steps)
 *   DEGRADED -> ACTIVE    inputs valid again for qual_us before the ramp ended (bumpless:
 *                         the controller restarts from the ramped voltage)
 *   FAILSAFE -> ACTIVE    inputs valid continuously for qual_us (controller re-initialised,
 *                         u_a = 0, xm = F)
 * In INIT and FAILSAFE the valve command is 0 V (passive damper). A single bad frame does not
 * leave ACTIVE: the step uses the previous valid sample until the row's timeout expires.
 * Worst case from last valid data to 0 V: timeout_us + 1 ms + v_max_mv/ramp_mv_per_step ms.
 *
 * Time (ecu_step's now_us and ecu_receive's stamps) must run forward. The core checks it: a step
 * not after the previous one (ECU_FAULT_CLOCK_BACK), a frame stamped after the step that uses it
 * or before its row's newest frame (ECU_FAULT_STAMP_AHEAD) and a port-reported jump
 * (ecu_clock_fault, ECU_FAULT_TICK_BACK) each forget every affected row and make that step's
 * inputs invalid: ACTIVE -> DEGRADED at once, and qualification starts again from fresh frames.
 * Steps less than half a period apart are flagged (ECU_FAULT_STEP_EARLY) as late ones are.
 *
 * Strut bypass (CMD_StrutActive, ecu_strut_active()): the normally-open bypass valve between the
 * chambers is the strut's passive path. Every step:
 *     strut_active = (state == ACTIVE) && ctl_strut_active(&tdc)
 * i.e. INIT, DEGRADED (the ramp runs with the bypass already open), FAILSAFE and the
 * OSC_PERSISTS latch (which leaves ACTIVE) de-energise the solenoid from the step the state is
 * entered; ACTIVE energises it (bypass closed) unless the ride scheduler of the control law
 * asks for the passive path (tdc.strut_active = false, ctl.c). The loop starts on the step the bypass
 * is commanded closed, from the passive force (xm = F, F(-1) = F): while the bypass closes the
 * time-delay estimate takes its leak as unknown dynamics.
 */
typedef enum {
    ECU_STATE_INIT = 0,
    ECU_STATE_ACTIVE = 1,
    ECU_STATE_DEGRADED = 2,
    ECU_STATE_FAILSAFE = 3
} ecu_state_t;

/* Force-loop mode (config) and ST_LoopMode value reported. */
typedef enum {
    ECU_MODE_TDC = 0,
    ECU_MODE_OPEN_LOOP = 1,
    ECU_MODE_PASSIVE = 2       /* reported only: valve not controlled (INIT/DEGRADED/FAILSAFE) */
} ecu_mode_t;

/* ---- fault flags ------------------------------------------------------------------------
 * ECU_FAULT_<NAME> masks of the 32-bit fault word (ecu_fault_flags(), the ST_Flt* signals of
 * ECU_Status, latched since the previous one): generated from the DBC into suspension_flags.h,
 * with each flag's meaning. */

/* ---- RX policy table --------------------------------------------------------------------- */
#define ECU_RX_CHASSIS   (0U)       /* row index of PLANT_Chassis */
#define ECU_RX_ACTUATOR  (1U)       /* row index of PLANT_Actuator */
#define ECU_RX_ROWS      (2U)

/* The table ecu_receive() enforces (for hardware acceptance filters); *rows <- ECU_RX_ROWS. */
const ecu_rx_policy_t *ecu_rx_table(uint8_t *rows);

/* ---- configuration --------------------------------------------------------------------
 * Grouped by concern. Each group has one range table in ecu.c (ecu_config_check): a value out of
 * its range makes ecu_init return ECU_ERR_CONFIG, and ecu_config_check names the field as
 * ECU_CFG_<GROUP>_<FIELD> (group in the top nibble). Plausibility limits are not configuration:
 * their one table is the DBC's signal minimum/maximum (rx.c checks the generated *_is_in_range).
 */
#define ECU_STEP_PERIOD_US (1000U)  /* T = 1 ms for both loops */

/* LQR: r = sat(-sum k[i]*x_i, +/-force_limit); x in CAN counts (see top of file). */
typedef struct {
    int32_t k_n_per_count[4];       /* Q(31-k_frac).k_frac N per count */
    uint8_t k_frac;                 /* 16..30 */
    q16_16_t force_limit_n;         /* (0, 32767] N */
} ecu_lqr_config_t;

/* The valve and the force loop that drives it. */
typedef struct {
    int32_t v_max_mv;               /* (0, 10000] mV: CMD_Voltage range */
    uint8_t mode;                   /* ecu_mode_t: ECU_MODE_TDC or ECU_MODE_OPEN_LOOP */
} ecu_valve_config_t;

/* TDC (docs/control-law.md steps 2..6):
 * u(k) = u_a(k-1) + g*(-phi_hat*(F(k)-F(k-1)) + dxm(k) + (T/tau_e)*e(k) + cT*(dv(k) + lead*(dv(k)-dv(k-1))))
 * with dv(k) = vrel(k)-vrel(k-1): the piston term follows the predicted velocity vrel + lead*dv */
typedef struct {
    q2_30_t t_over_tau_m;           /* T/tau_m in (0, 1] */
    q2_30_t t_over_tau_e;           /* T/tau_e in (0, 1] */
    q16_16_t g_mv_per_n;            /* g = 1/(B_hat*T) > 0, mV per N */
    q16_16_t ct_n_per_vcount;       /* c_hat*T, N per (1e-4 m/s) of vrel; 0 = compensation off */
    q16_16_t gamma_max_n_per_v;     /* largest effective one-period plant gain gamma/(1+phi)
                                     * over the parameter range, N/V */
    q2_30_t phi_hat;                /* one-period actuator pole in the time-delay estimate,
                                     * [0, 1] (1 = integrating actuator: the previous law) */
    q2_30_t piston_lead;            /* piston-velocity prediction in periods, [0, 1]; 0 = none */
} ecu_tdc_config_t;

/* TDC oscillation monitor (docs/control-law.md, "Oscillation monitor"). An event is a sign
 * change of du = u_a(k) - u_a(k-1) with |du(k)| and |du(k-1)| above osc_du_thr_mv, or a
 * period in which u_a has been at or beyond +osc_swing_mv and at or beyond -osc_swing_mv
 * within the last osc_window periods (a swing across the valve range). share <- share +
 * (event - share) * 2^-osc_shift; share > osc_trip halves the feedback part of the bracket
 * (the piston term stays, it is a feed-forward in volts), at most osc_max_level times,
 * latched until ecu_init; a trip at the last level sets osc_persists (ECU_FAULT_OSC_PERSISTS:
 * the supervisor goes passive). osc_max_level = 0 turns the monitor off.
 * The verdict needs clean inputs: a trip with an input fault (ecu_t.rx_fault: a lost sample,
 * a rejected frame of a row, a frame-rate event) within the monitor's memory, the last
 * 2^(osc_shift+2) periods, still halves the feedback (at most osc_max_level times, never
 * osc_persists) but that level is provisional: not ECU_FAULT_DETUNED, and dropped back to the
 * clean trips' level once the inputs have been clean for the same number of periods. */
typedef struct {
    q16_16_t osc_du_thr_mv;         /* > 0 */
    q16_16_t osc_swing_mv;          /* (0, v_max], Q16.16 mV */
    q2_30_t osc_trip;               /* (0, 1) */
    uint8_t osc_window;             /* 1..64 periods */
    uint8_t osc_shift;              /* 1..10 */
    uint8_t osc_max_level;          /* 0..8 */
} ecu_monitor_config_t;

/* Mode scheduler (docs/control-law.md, "Mode scheduler"; TDC mode only): active (bypass
 * closed) or passive (bypass open, the valve following the piston's flow, ol_piston * vrel).
 * Demand d = |vrel + sched_leak * r| in vcounts,
 * the valve flow that holds r at this piston velocity (steady continuity) as a piston velocity.
 * event = d > sched_slow_vc; share <- share + (event - share) * 2^-sched_shift;
 * active -> passive when d > sched_fast_vc, or share > sched_off_share with at least
 * sched_dwell periods in the mode; passive -> active when share < sched_on_share after
 * sched_dwell periods. sched_enabled = false: always active (the sched_* fields are then unused).
 * Activation (every ACTIVE entry and every passive -> active switch): for bypass_close_periods
 * periods, the time the bypass takes to shut, the valve follows the piston's flow and the loop's
 * memory follows the inputs; the loop then starts bumpless. 0 = the loop starts at once. */
typedef struct {
    bool sched_enabled;
    q16_16_t sched_leak_vc_per_n;   /* L/(Ap^2 kas) in vcounts per N, Q16.16, [0, 2^24] */
    /* thresholds in whole vcounts: up to 2^31 counts, beyond any vrel (< 2^17 counts) */
    int32_t sched_slow_vc;          /* vcounts (1e-4 m/s), > 0 */
    int32_t sched_fast_vc;          /* vcounts (1e-4 m/s), > 0 */
    uint8_t sched_shift;            /* 1..12 */
    q2_30_t sched_off_share;        /* (0, 1) */
    q2_30_t sched_on_share;         /* [0, sched_off_share) */
    uint16_t sched_dwell;           /* periods, 0..65535 */
    int32_t sched_step_tc;          /* road step: passive at once when |x3(k) - x3(k-1)| exceeds
                                     * this many CHS_TireDefl counts, and each further step
                                     * restarts the passive dwell; > 0 */
    int32_t sched_wheel_innov;      /* road step also when the estimator's wheel-accel innovation
                                     * is below -this (Q16.16 CHS_WheelAccel counts): the wheel's
                                     * free fall off a falling edge; 0 = off, [0, 2^30] */
    uint16_t sched_settle;          /* periods after each ctl_reset on the passive path at 0 V
                                     * (the estimate settling), then the activation; 0..65535 */
    uint8_t sched_zero_shift;       /* force zero: over the first sched_settle estimator steps
                                     * after est_init (the strut force-free: INIT, then the
                                     * settling), f_zero <- f_zero + (F - f_zero) 2^-shift (the
                                     * first step: F); 0 = off, else 1..12 */
    int32_t sched_cue_rough;        /* the wheel cue only while the filtered |innovation| (before
                                     * this period) is below this, Q16.16 counts: a lone edge on a
                                     * smooth road, not a rough road's lift-off; 0 = no gate,
                                     * [0, 2^30] */
    uint8_t sched_cue_shift;        /* that filter: r <- r - r 2^-shift + |e| 2^-shift, 1..10 */
    uint16_t sched_step_age;        /* a road step restarts the dwell at this age (passive for
                                     * sched_dwell - this periods after it); 0 = the whole dwell,
                                     * [0, sched_dwell] */
    int32_t sched_contact_innov;    /* the tyre back on the road: a wheel innovation above +this
                                     * (Q16.16 counts) while passive after a road step's trip
                                     * ends the window early (below); 0 = off, [0, 2^30] */
    uint16_t sched_contact_age;     /* ... the dwell's age then is at least this (passive for at
                                     * most sched_dwell - this periods more), [0, sched_dwell] */
    uint16_t sched_step_zero_age;   /* a road step's trip holds the valve at 0 V (not the follow)
                                     * until the dwell's age reaches this; sched_step_age = none,
                                     * [sched_step_age, sched_dwell] */
    uint8_t bypass_close_periods;   /* periods, 0..255 */
} ecu_sched_config_t;

/* Open loop: u = ol_gain*r + ol_piston*vrel (ol_piston is also the passive path's flow follow). */
typedef struct {
    q16_16_t ol_gain_mv_per_n;      /* a_hat/b_hat in mV per N, [0, 2^24] */
    q16_16_t ol_piston_mv_per_vcount; /* c_hat/b_hat in mV per (1e-4 m/s), [0, 2^24]; 0 = off */
} ecu_open_loop_config_t;

/* Supervisor (see "supervisor" above). */
typedef struct {
    uint32_t qual_us;               /* valid-data qualification time, [1 period, 10 s] */
    int32_t ramp_mv_per_step;       /* fail-safe ramp slope, (0, v_max_mv] mV per step */
} ecu_supervisor_config_t;

typedef struct {
    ecu_lqr_config_t lqr;
    ecu_valve_config_t valve;
    ecu_tdc_config_t tdc;
    ecu_monitor_config_t monitor;
    ecu_sched_config_t sched;
    ecu_open_loop_config_t open_loop;
    ecu_supervisor_config_t supervisor;
    est_config_t est;               /* the state estimator (est.h), generated with the LQR */
    sens_config_t sens;             /* the sensor-health monitor (sens.h), generated with the LQR */
} ecu_config_t;

/* ecu_config_check() result: ECU_CFG_OK or the first field out of its range, in table order
 * (the group in the top nibble: ECU_CFG_GROUP(field) is one of the ECU_CFG_GROUP_* values). */
#define ECU_CFG_GROUP(field)  ((uint16_t)(field) >> 12U)
#define ECU_CFG_GROUP_LQR        (1U)
#define ECU_CFG_GROUP_VALVE      (2U)
#define ECU_CFG_GROUP_TDC        (3U)
#define ECU_CFG_GROUP_MONITOR    (4U)
#define ECU_CFG_GROUP_SCHED      (5U)
#define ECU_CFG_GROUP_OPEN_LOOP  (6U)
#define ECU_CFG_GROUP_SUPERVISOR (7U)
#define ECU_CFG_GROUP_EST        (8U)
#define ECU_CFG_GROUP_SENS       (9U)
typedef enum {
    ECU_CFG_OK = 0x0000,
    ECU_CFG_NULL = 0x0001,                      /* cfg was NULL */
    ECU_CFG_LQR_K_FRAC = 0x1001,
    ECU_CFG_LQR_FORCE_LIMIT_N = 0x1002,
    ECU_CFG_VALVE_V_MAX_MV = 0x2001,
    ECU_CFG_VALVE_MODE = 0x2002,
    ECU_CFG_TDC_T_OVER_TAU_M = 0x3001,
    ECU_CFG_TDC_T_OVER_TAU_E = 0x3002,
    ECU_CFG_TDC_G_MV_PER_N = 0x3003,
    ECU_CFG_TDC_CT_N_PER_VCOUNT = 0x3004,
    ECU_CFG_TDC_GAMMA_MAX_N_PER_V = 0x3005,
    ECU_CFG_TDC_PHI_HAT = 0x3006,
    ECU_CFG_TDC_PISTON_LEAD = 0x3007,
    ECU_CFG_MONITOR_OSC_DU_THR_MV = 0x4001,
    ECU_CFG_MONITOR_OSC_SWING_MV = 0x4002,
    ECU_CFG_MONITOR_OSC_TRIP = 0x4003,
    ECU_CFG_MONITOR_OSC_WINDOW = 0x4004,
    ECU_CFG_MONITOR_OSC_SHIFT = 0x4005,
    ECU_CFG_MONITOR_OSC_MAX_LEVEL = 0x4006,
    ECU_CFG_SCHED_LEAK_VC_PER_N = 0x5001,       /* the sched_* rows apply when sched_enabled */
    ECU_CFG_SCHED_SLOW_VC = 0x5002,
    ECU_CFG_SCHED_FAST_VC = 0x5003,
    ECU_CFG_SCHED_SHIFT = 0x5004,
    ECU_CFG_SCHED_OFF_SHARE = 0x5005,
    ECU_CFG_SCHED_ON_SHARE = 0x5006,
    ECU_CFG_SCHED_STEP_TC = 0x5007,
    ECU_CFG_SCHED_WHEEL_INNOV = 0x5008,
    ECU_CFG_SCHED_ZERO_SHIFT = 0x5009,
    ECU_CFG_SCHED_CUE_ROUGH = 0x500A,
    ECU_CFG_SCHED_CUE_SHIFT = 0x500B,
    ECU_CFG_SCHED_STEP_AGE = 0x500C,
    ECU_CFG_SCHED_CONTACT_INNOV = 0x500D,
    ECU_CFG_SCHED_CONTACT_AGE = 0x500E,
    ECU_CFG_SCHED_STEP_ZERO_AGE = 0x500F,
    ECU_CFG_OPEN_LOOP_OL_GAIN_MV_PER_N = 0x6001,
    ECU_CFG_OPEN_LOOP_OL_PISTON_MV_PER_VCOUNT = 0x6002,
    ECU_CFG_SUPERVISOR_QUAL_US = 0x7001,
    ECU_CFG_SUPERVISOR_RAMP_MV_PER_STEP = 0x7002,
    ECU_CFG_EST_COEFFS = 0x8001,                /* est_check: an accumulator could overflow */
    ECU_CFG_SENS_THRESHOLDS = 0x9001            /* sens_check: a threshold out of its range */
} ecu_cfg_field_t;

/* ---- state (allocate statically; fields are private to the core) ------------------------- */
/* Per-row receive state: freshness and the E2E state machine (rx.c, docs/firmware-core.md). */
typedef struct {
    uint32_t last_valid_us;         /* time of the newest accepted frame */
    uint8_t last_counter;           /* alive counter of the newest accepted frame */
    uint8_t last_crc;               /* byte 0 of that frame: a same-counter frame with another
                                     * CRC is a sequence conflict (second sender) */
    bool seen;                      /* a valid frame arrived since init / the last timeout */
    bool sensor_fault;              /* newest valid frame had its sensor-fault bit set */
    /* E2E state machine: VALID, or ERROR (e2e_error) until the tallies drain */
    bool e2e_error;
    uint8_t wrong_tally;            /* +1 per repeated or jumped counter, -1 per in-sequence frame */
    uint8_t rx_in_step;             /* frames with an accepted counter since the last step */
    uint16_t loss_share;            /* filtered share of lost samples (counter steps), Q0.16 */
    int8_t rate_bucket;             /* frames received minus periods elapsed, held in +/-2 */
    uint16_t rate_share;            /* filtered share of steps that overflowed the bucket */
} ecu_rx_state_t;

typedef struct {
    q16_16_t xm_n;                  /* reference-model state xm(k) */
    q16_16_t f_prev_n;              /* F(k-1) */
    int32_t vrel_prev;              /* vrel(k-1), counts of 1e-4 m/s */
    int32_t dv_prev;                /* vrel(k-1) - vrel(k-2), counts */
    q16_16_t ua_mv;                 /* u_a(k-1): applied, saturated, ramped */
    /* oscillation monitor */
    q16_16_t du_prev_mv;            /* u_a(k-1) - u_a(k-2) */
    q2_30_t osc_share;              /* filtered event share, [0, 1] */
    uint8_t pos_age;                /* periods since u_a >= +osc_swing_mv (saturates) */
    uint8_t neg_age;                /* periods since u_a <= -osc_swing_mv (saturates) */
    uint8_t detune;                 /* halvings of the feedback applied; kept by ctl_reset */
    uint8_t detune_kept;            /* the actuator's level: halvings from trips with clean
                                     * inputs (latched until ctl_init; ECU_FAULT_DETUNED) */
    uint16_t clean_age;             /* loop periods since the last input fault
                                     * (ctl_input_fault), saturating */
    bool osc_persists;              /* tripped again at detune = osc_max_level with clean inputs;
                                     * kept by ctl_reset */
    /* mode scheduler (restarted by ctl_init and ctl_reset) */
    bool strut_active;              /* the core's bypass request: true = bypass closed, the strut
                                     * runs active; false = bypass open (passive path), the
                                     * valve following the piston's flow.
                                     * Read it with ctl_strut_active(); the supervisor ANDs it
                                     * with ACTIVE for the bypass command. */
    q2_30_t sched_share;            /* filtered demand-event share, [0, 1] */
    uint16_t sched_age;             /* periods since the last switch (saturates at 65535) */
    uint8_t close_age;              /* periods since the bypass was commanded shut (saturates) */
    int16_t x3_prev;                /* tyre deflection of the last ctl_observe_tyre, counts */
    bool x3_valid;                  /* x3_prev holds an observation since ctl_reset */
    bool road_step;                 /* the last observation was a road step (sched_step_tc or
                                     * sched_wheel_innov) */
    uint32_t cue_rough;             /* filtered |wheel innovation|, Q16.16 counts (<= 2^31) */
    bool contact;                   /* the last observation's innovation > sched_contact_innov */
    bool step_armed;                /* passive since a road step's trip, no re-contact yet */
    bool step_window;               /* passive since a road step's trip, until active again or
                                     * the age sched_step_zero_age: the valve at 0 V, not the
                                     * follow */
    uint16_t settle_age;            /* periods on the settling path since ctl_reset (saturates
                                     * at sched_settle) */
} ecu_tdc_state_t;

typedef struct {
    const ecu_config_t *cfg;
    ecu_rx_state_t rx[ECU_RX_ROWS];
    est_meas_t meas;                /* newest valid PLANT_Chassis readings (the parts' counts) */
    uint16_t p_a_counts;            /* newest valid ACT_PressureA, ACT_PressureB (counts) */
    uint16_t p_b_counts;
    est_state_t est;                /* the state estimator */
    sens_state_t sens;              /* the sensor-health monitor */
    uint8_t sens_mask;              /* its latched verdict: faulty channels (bit SENS_CH_*) */
    uint8_t sens_reason;            /* ST_SensMon of its first verdict */
    uint8_t sens_counter;           /* CHS_Counter of the readings it checked last */
    uint8_t sens_act_counter;       /* ACT_Counter of the pressures it checked last (0xFF: none) */
    int16_t x_counts[4];            /* x_hat of the last step with valid inputs (state counts) */
    int16_t f_counts;               /* Ap (pA - pB) - f_zero_n of that step, whole N */
    q16_16_t f_zero_n;              /* the pressure difference's offset, learnt force-free */
    uint16_t f_zero_age;            /* estimator steps since est_init (saturates at sched_settle) */
    uint8_t chs_counter;            /* CHS_Counter of the newest valid chassis frame */
    ecu_tdc_state_t tdc;
    q16_16_t r_n;                   /* LQR reference of the last step */
    q16_16_t u_mv;                  /* applied valve voltage of the last step (fine) */
    bool strut_active;              /* CMD_StrutActive of the last step: bypass solenoid energised */
    uint8_t state;                  /* ecu_state_t */
    bool qualifying;                /* inputs valid since qual_start_us */
    uint32_t qual_start_us;
    uint32_t last_step_us;
    bool stepped;                   /* ecu_step ran at least once */
    bool inputs_void;               /* rows forgotten since the last step (a clock fault, a
                                     * bus-off): that step's inputs are invalid */
    bool rx_fault;                  /* an input fault since the last step (a lost sample, a
                                     * rejected frame of a row, a frame-rate event): the
                                     * oscillation monitor's verdict is provisional */
    uint32_t step_count;
    uint8_t cmd_counter;
    uint8_t status_counter;
    uint32_t fault_flags;           /* latched since last ECU_Status */
    uint8_t reject_count;           /* saturating (ST_RejectCount is 8 bits) */
    uint8_t fault_count;            /* entries into DEGRADED/FAILSAFE, saturating */
    ecu_can_health_t health;
} ecu_t;

/* ---- calls ------------------------------------------------------------------------------ */

/* The range tables of every group, in order: ECU_CFG_OK, ECU_CFG_NULL or the first field out of
 * its range. ecu_init() returns ECU_ERR_CONFIG exactly when this is not ECU_CFG_OK. */
ecu_cfg_field_t ecu_config_check(const ecu_config_t *cfg);

/*
 * Validate cfg and reset ecu to INIT (valve 0 V). cfg must outlive ecu (it is kept by pointer).
 * Rejects with ECU_ERR_UNSTABLE when gamma_max*g*(2*phi_hat + T/tau_e) >= 2 (docs/control-law.md).
 */
ecu_status_t ecu_init(ecu_t *ecu, const ecu_config_t *cfg);

/* Validate one received frame against the RX table and keep its signals if valid. */
ecu_rx_result_t ecu_receive(ecu_t *ecu, const ecu_frame_t *frame, uint32_t now_us);

/*
 * One 1 ms control period: timeouts, supervisor, LQR, TDC (or open loop), saturation,
 * fail-safe ramp; packs ECU_ValveCmd into tx[0] and, every 10th step (the first step included),
 * ECU_Status into tx[1]. Returns the number of frames written (<= cap). With cap 0 or tx NULL
 * the control step still runs (ECU_FAULT_TX_CAP is latched).
 */
uint8_t ecu_step(ecu_t *ecu, uint32_t now_us, ecu_frame_t *tx, uint8_t cap);

/* Report CAN controller health (copied into the next ECU_Status). */
void ecu_set_can_health(ecu_t *ecu, const ecu_can_health_t *health);

/* Applied valve voltage of the last step, mV (rounded; what CMD_Voltage carried). */
int16_t ecu_valve_mv(const ecu_t *ecu);

/* Applied valve voltage of the last step at full internal resolution (Q16.16 mV). */
q16_16_t ecu_valve_q16_mv(const ecu_t *ecu);

/* LQR force reference of the last step (Q16.16 N; 0 when not ACTIVE). */
q16_16_t ecu_force_ref_q16_n(const ecu_t *ecu);

/* Bypass solenoid command of the last step (what CMD_StrutActive carried): true = energised,
 * bypass closed, active strut; false = de-energised, bypass open, passive path (the safe state;
 * also before the first step and for a NULL or rejected ecu). */
bool ecu_strut_active(const ecu_t *ecu);

/* Supervisor state (ecu_state_t value). */
uint8_t ecu_state(const ecu_t *ecu);

/* Fault flags latched since the last ECU_Status (not cleared by this call). */
uint32_t ecu_fault_flags(const ecu_t *ecu);

/*
 * The port's time base jumped: its step trigger went back or repeated (tick.h: a RIG_Tick index
 * behind the previous one), or its clock was reset. Latches ECU_FAULT_TICK_BACK, forgets every
 * row and makes the next step's inputs invalid (qualification restarts from there).
 */
void ecu_clock_fault(ecu_t *ecu);

/*
 * The aggregated MAC of the plant's frames failed or is blocked (auth.h: auth_rx_blocked):
 * latches ECU_FAULT_AUTH and makes the next step's inputs invalid (the rows and their E2E state
 * are kept: no row is blamed). The port calls it before every step while blocked, so the
 * supervisor leaves ACTIVE on the next step (strut passive, ramp to 0 V), restarts the
 * qualification on every blocked step and so qualifies again only after a verified window.
 */
void ecu_auth_fault(ecu_t *ecu);

#endif /* ECU_H */
