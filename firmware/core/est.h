/*
 * est.h - state estimator of the estimated-state controller (docs/estimator.md): a fixed-point
 * steady-state Kalman filter, current-estimator form, on the LQR's linear quarter car with the
 * measured strut force as a known input. One est_step per sample:
 *
 *   de-lag   y~ = y + c (y - y(k-1))              c = p/(1-p) of each sensor's first-order low-pass
 *   update   z+ = z- + M (y~ - C z- - D F - H d(z-))
 *   output   x_hat = z+[0..3] in the LQR's CAN counts (ctl_lqr's input)
 *   predict  z-(k+1) = z+ + (Phi - I) z+ + Gam F_in + E d(z+)   (structure below)
 *
 * d(z) = max(0, kt x3 + bt (x4 - w) - F0): the linear tyre's pull beyond the static load, which a
 * lifted tyre does not give (cfg->lift_off; 0 with it off).
 *
 * Filter state z = [x1, x2, x3, x4, b_s, b_u, f0, w] (EST_Z_* indices), every element Q16.16
 * counts: x1..x4 and w in the DBC scales of the LQR's state (1e-5 m, 1e-4 m/s, 1e-6 m, 2e-4 m/s;
 * w in x4's), b_s / b_u in the body / wheel accelerometer's LSB, f0 in N. Saturating at int32
 * (+-32768 counts, the DBC field of x1..x4).
 *
 * Coefficient formats (all int32, generated into firmware/generated/est_config.h by
 * plant_sim/control/est_header.py from plant_sim.control.estimator; never by hand):
 *   delag_q28      c = p/(1-p)                 Q4.28   (< 8: bandwidth > 18.7 Hz at 1 kHz)
 *   c_q28, d_q28, h_q28   measurement model    Q4.28   sensor counts per state count / per N
 *   m_q26          Kalman gain                 Q6.26   state counts per sensor count
 *   phi_q30        Phi - I of x (4 x 4)        Q2.30   state counts per state count
 *   gam_q30, e_q30 force / lift-off inputs     Q2.30   x counts per N
 *   kt_q24, bt_q24 tyre stiffness / damping    Q8.24   N per x3 / x4 count
 *   f0_static_n    static tyre load            Q16.16  N
 *   ap_lsb_q16     piston area x pressure LSB  Q16.16  N per pressure count
 * est_init rejects a configuration whose row sums could overflow the int64 accumulators
 * (bounds in est.c, per function).
 *
 * Structure of the filter (plant_sim.control.estimator; est_header refuses a design without it):
 * b_s, b_u and f0 are random walks (predicted unchanged), w is white (predicted 0), f0 acts on x
 * as the actuator force does (its column of Phi is Gam), and neither b_s, b_u nor w enters the
 * dynamics of x. The prediction therefore only propagates x, through the 4 x 4 Phi - I of x and
 * Gam (F_in + f0) + E d.
 */
#ifndef EST_H
#define EST_H

#include <stddef.h>
#include <stdint.h>
#include <stdbool.h>
#include "fxp.h"

#define EST_NZ (8U)       /* filter states */
#define EST_NY (3U)       /* measurements: body accel, wheel accel, travel */
#define EST_NX (4U)       /* the LQR's state, the first EST_NX of z */

/* indices into z */
#define EST_Z_X3 (2U)
#define EST_Z_X4 (3U)
#define EST_Z_BS (4U)     /* body accelerometer bias (the sensor monitor reads it) */
#define EST_Z_F0 (6U)
#define EST_Z_W  (7U)

typedef enum {
    EST_OK = 0,
    EST_SATURATED = 1,     /* the step ran; a value was clipped to its Q-format's range */
    EST_ERR_NULL = 2,      /* a pointer argument was NULL */
    EST_ERR_CONFIG = 3     /* a coefficient set whose accumulators could overflow */
} est_status_t;

typedef struct {
    int32_t delag_q28[EST_NY];
    int32_t c_q28[EST_NY][EST_NZ];
    int32_t d_q28[EST_NY];
    int32_t h_q28[EST_NY];
    int32_t m_q26[EST_NZ][EST_NY];
    int32_t phi_q30[EST_NX][EST_NX];
    int32_t gam_q30[EST_NX];
    int32_t e_q30[EST_NX];
    int32_t kt_q24;
    int32_t bt_q24;
    q16_16_t f0_static_n;
    int32_t ap_lsb_q16;
    bool lift_off;
} est_config_t;

/* One sample of the strut's sensors, raw counts of each part's LSB. */
typedef struct {
    int16_t body_accel;
    int16_t wheel_accel;
    int16_t travel;
} est_meas_t;

typedef struct {
    q16_16_t z[EST_NZ];        /* the prior z-(k) of the next step */
    q16_16_t post[EST_NZ];     /* the posterior z+(k) of the last step */
    int16_t y_prev[EST_NY];    /* the last readings (the sensors' filter states) */
    int32_t innov[EST_NY];     /* e(k) of the last step, Q16.16 sensor counts (0 after init) */
    bool started;              /* y_prev valid */
} est_state_t;

/* EST_OK when cfg's coefficients keep every accumulator in range (the bounds in est.c),
 * EST_ERR_CONFIG when not, EST_ERR_NULL for a NULL cfg. */
est_status_t est_check(const est_config_t *cfg);

/* Check cfg's accumulator bounds and start s at rest (z = 0, no previous reading). */
est_status_t est_init(const est_config_t *cfg, est_state_t *s);

/* The strut force Ap (pA - pB) in Q16.16 N from the two chamber pressure counts, saturated. */
q16_16_t est_force_n(const est_config_t *cfg, uint16_t p_a_counts, uint16_t p_b_counts);

/*
 * One period: update with y (and the measured force f_meas_n, Q16.16 N), x_hat_counts <- the
 * LQR's state in its CAN counts (rounded, saturated to int16), then predict with the known force
 * input f_in_n (Q16.16 N) held over the next period. Returns EST_SATURATED when any value was
 * clipped (the step still completes), EST_ERR_NULL on a NULL argument (nothing changed).
 */
est_status_t est_step(const est_config_t *cfg, est_state_t *s, const est_meas_t *y,
                      q16_16_t f_meas_n, q16_16_t f_in_n, int16_t x_hat_counts[EST_NX]);

#endif /* EST_H */
