/*
 * vector_runner.h - drives the portable core with golden-vector inputs and prints every output
 * bit of every step. The SAME source runs on the host (pil_host.c, gcc) and on the emulated
 * Cortex-M4 (pil_arm.c, qemu mps2-an386 + semihosting), so the two outputs can be compared
 * byte for byte (tools/pil.sh). Not part of the flash image.
 *
 * Output, one line per step (whole ECU: frames -> ecu_receive -> ecu_step -> frames):
 *     k,rx_result_chs,rx_result_act,state,r_q16,u_q16,valve_mv,fault_flags,<tx frames as id:hex>
 * and, for golden vectors, the bare control law (ctl_lqr + ctl_force_loop from k = 0, exactly as
 * the golden model and tests/firmware/vector_check.c run it):  ,L<r_q16>,<u_q16>
 * A "# golden vs control law" line reports the largest difference to the vector's r and u.
 * Lines starting with "#t " carry timing (ARM only) and are excluded from the comparison;
 * all other "#" lines (vector names, summaries) are compared too.
 */
#ifndef VECTOR_RUNNER_H
#define VECTOR_RUNNER_H

#include <stdint.h>
#include <stdio.h>
#include "ecu_port.h"

/* Optional cycle counter (ARM: SysTick). NULL on the host. Returns a free-running count. */
typedef uint32_t (*vr_clock_fn)(void);

typedef struct {
    vr_clock_fn clock;            /* NULL: no timing */
    uint32_t clock_mask;          /* counter width mask (SysTick: 0xFFFFFF) */
    int clock_down;               /* 1: counter counts down */
    uint32_t units_per_insn_div;  /* informative only, printed with the timing lines */
} vr_timing_t;

/* Run one golden-vector CSV (docs/control-law.md format). Returns 0 on success. */
int vr_run_csv(const char *path, FILE *out, const vr_timing_t *timing);

/* Run one estimator vector (tests/vectors/est, plant_sim.control.est_vectors): est_force_n +
 * est_step per row with the set's est_config.h, one line per step
 *     k,status,x_hat[4],z+[8]
 * and a count of the values that differ from the vector's golden columns (0 required). Timing
 * (ARM): "#t est" for est_force_n + est_step. Returns 0 when every value matches. */
int vr_run_est_csv(const char *path, FILE *out, const vr_timing_t *timing);

/* Run one sensor-monitor vector (tests/vectors/sens, plant_sim.control.sens_vectors): sens_step
 * per row with the set's sens_config.h (the vector's b_s, b_u as the estimator's posterior), one
 * line per step  k,status,faulty,why[3]  and a count of the values that differ from the vector's
 * golden columns (0 required). Timing (ARM): "#t sens" for sens_step. Returns 0 when every value
 * matches. */
int vr_run_sens_csv(const char *path, FILE *out, const vr_timing_t *timing);

/* Run the built-in integer scenario (no vectors needed): ramps, saturation, bad CRC, counter
 * jump, actuator dropout (DEGRADED -> FAILSAFE -> requalification). Returns 0 on success. */
int vr_run_synthetic(FILE *out, const vr_timing_t *timing);

/* Frames of step k of that scenario; returns 0 when the actuator frame is not sent. */
int vr_synthetic_frames(uint32_t k, ecu_frame_t *chs, ecu_frame_t *act);

#endif /* VECTOR_RUNNER_H */
