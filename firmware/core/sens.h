/*
 * sens.h - sensor-health monitor of the strut's sensors (docs/sensor-monitor.md): one call per
 * period on the readings the estimator gets (est_meas_t and the two chamber pressures, raw counts
 * of each part's LSB) and the estimator's state (read-only: its posterior accelerometer bias
 * estimates b_s, b_u). Per channel (SENS_CH_*), latched until sens_init:
 *
 *   stuck      stuck_repeats repeats of one reading off the rail (a healthy part's noise makes
 *              that improbable: the bound and its probability in sens_config.h)
 *   saturated  sat_repeats repeats of one reading at the rail (reading >= rail or <= rail_lo: the
 *              part clips there, so a saturated part repeats its rail reading; -rail for the
 *              accelerometers and the height sensor, 0 for the 0..range pressure transducers)
 *   drift      |b_s| (body) or |b_u| (wheel), Q16.16 counts, above bias_limit_q16 for
 *              drift_periods periods in a row (the height sensor has no bias state: no drift
 *              check); the pressures: pA + pB (a symmetric valve's chambers add up to the supply)
 *              off its reference (the mean of the first 2^psum_learn_log2 fresh sums: the ECU
 *              does not measure the supply) by more than psum_dev_q, or a reference outside
 *              psum_lo..psum_hi (the supply's regulation band), for drift_periods, a verdict on
 *              both pressure channels (the sum does not say which transducer moved)
 *   dropout    a lost part reads a constant: 0 (a digital part's all-zero word) is caught as
 *              stuck, the rail (an open analog input; a pressure transducer's 0) as saturated
 *
 * Thresholds: generated into firmware/generated/sens_config.h by plant_sim/control/sens_monitor.py
 * from [strut_sensors] and tuning/sensor_monitor.toml; never by hand. Golden model:
 * plant_sim/control/sens_golden.py, bit-identical (tests/vectors/sens).
 *
 * Wiring (ecu_step, after est_step of the same period): a SENS_FAULT makes the step's inputs
 * invalid (ACTIVE -> DEGRADED -> FAILSAFE as for any invalid input; the latch keeps them invalid
 * until ecu_init) and sets the sensor flag of the channel's side: body accelerometer and height
 * sensor ECU_FAULT_CHS_SENSOR, wheel accelerometer and the chamber pressures (PLANT_Actuator)
 * ECU_FAULT_ACT_SENSOR (docs/sensor-monitor.md).
 */
#ifndef SENS_H
#define SENS_H

#include <stdint.h>
#include <stdbool.h>
#include "est.h"

#define SENS_NCH       (5U)   /* channels: est_meas_t's order, then the chamber pressures */
#define SENS_NBIAS     (2U)   /* the first two have a bias state: z[EST_Z_BS], z[EST_Z_BS + 1] */
#define SENS_NDRIFT    (3U)   /* drift counters: b_s, b_u, the pressure sum */
#define SENS_CH_BODY   (0U)   /* body accelerometer */
#define SENS_CH_WHEEL  (1U)   /* wheel accelerometer */
#define SENS_CH_TRAVEL (2U)   /* height (travel) sensor */
#define SENS_CH_PRESS_A (3U)  /* chamber A pressure transducer */
#define SENS_CH_PRESS_B (4U)  /* chamber B pressure transducer */
#define SENS_DRIFT_PSUM (2U)  /* beyond[] of the pressure sum */
#define SENS_PSUM_LEARN_LOG2_MAX (12U)  /* the sum's reference window: at most 2^12 sums (int32 scaling) */

/* why a channel is faulty: bits of sens_state_t.why[ch] */
#define SENS_WHY_STUCK     (1U)
#define SENS_WHY_SATURATED (2U)
#define SENS_WHY_DRIFT     (4U)

typedef enum {
    SENS_OK = 0,           /* no channel faulty */
    SENS_FAULT = 1,        /* a channel is faulty (latched): *faulty has its bit */
    SENS_ERR_NULL = 2,     /* a pointer argument was NULL (nothing changed) */
    SENS_ERR_CONFIG = 3    /* a threshold outside its range (sens_init) */
} sens_status_t;

typedef struct {
    int16_t rail[SENS_NCH];             /* counts, 1..32767: reading >= rail is at the rail */
    int16_t rail_lo[SENS_NCH];          /* counts, < rail: reading <= rail_lo is at the rail */
    uint16_t stuck_repeats[SENS_NCH];   /* >= 1, off the rail */
    uint16_t sat_repeats[SENS_NCH];     /* >= 1, at the rail */
    int32_t bias_limit_q16[SENS_NBIAS]; /* Q16.16 counts of the accelerometer's LSB, > 0 */
    int32_t psum_lo;                    /* the learned pA + pB reference of a healthy pair: psum_lo.. */
    int32_t psum_hi;                    /* ..psum_hi counts, 0 <= psum_lo <= psum_hi (the supply's band) */
    int32_t psum_dev_q;                 /* |pA + pB - reference| limit, 2^-psum_learn_log2 counts, >= 0 */
    uint8_t psum_learn_log2;            /* the reference: the mean of 2^n fresh sums, n 0..12 */
    uint16_t drift_periods;             /* >= 1 */
} sens_config_t;

/* The chamber pressures of one period (the counts est_force_n reads). fresh: from a PLANT_Actuator
 * frame not checked before; a reading held over a lost frame is no repeat of the part's, so
 * without it the pressure channels are not read this period (their latched reasons stay). */
typedef struct {
    uint16_t p_a_counts;
    uint16_t p_b_counts;
    bool fresh;
} sens_press_t;

typedef struct {
    int32_t last[SENS_NCH];        /* the previous readings */
    uint16_t repeats[SENS_NCH];    /* repeats of last in a row */
    uint16_t beyond[SENS_NDRIFT];  /* periods beyond the drift limit in a row: b_s, b_u, pressure sum */
    uint8_t why[SENS_NCH];         /* SENS_WHY_* found so far (latched) */
    int32_t psum_acc;              /* the sum of the first psum_n fresh pressure sums */
    uint16_t psum_n;               /* fresh sums learned, up to 2^psum_learn_log2 */
    bool started;                  /* last valid */
} sens_state_t;

/* cfg's ranges (rail 1..32767 and rail_lo below it, counts >= 1, limits > 0, 0 <= psum_lo <= psum_hi,
 * psum_dev_q >= 0, psum_learn_log2 <= 12): SENS_OK,
 * SENS_ERR_CONFIG or SENS_ERR_NULL (ecu_config_check runs it). */
sens_status_t sens_check(const sens_config_t *cfg);

/* Check cfg's ranges (sens_check) and start s with nothing seen. */
sens_status_t sens_init(const sens_config_t *cfg, sens_state_t *s);

/*
 * One period: y the readings, p the chamber pressures (sens_press_t), est the estimator's state
 * after this period's est_step (its post).
 * *faulty <- the mask of faulty channels (bit SENS_CH_*), latched. Returns SENS_FAULT when the
 * mask is not 0, SENS_OK otherwise, SENS_ERR_NULL on a NULL argument (nothing changed).
 */
sens_status_t sens_step(const sens_config_t *cfg, sens_state_t *s, const est_meas_t *y,
                        const sens_press_t *p, const est_state_t *est, uint8_t *faulty);

#endif /* SENS_H */
