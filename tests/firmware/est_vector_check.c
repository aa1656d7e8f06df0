/*
 * est_vector_check.c - replay an estimator vector (the CSVs of tests/vectors/est, written by
 * plant_sim.control.est_vectors from the bit-exact golden model) through the fixed-point
 * estimator (firmware/core/est.c) and require every output bit for bit: the status, x_hat in the
 * LQR's counts and the posterior z+ (Q16.16 raw). Built per parameter set with that set's
 * generated est_config.h on the include path. Test code: stdio ok.
 *
 * usage: est_vector_check FILE.csv   -> exit 0 when identical, 1 on the first difference
 */
#include "csv_rows.h"
#include "est.h"
#include "est_config.h"

#define N_IN  (1 + 5)
#define N_OUT (1 + EST_NX + EST_NZ)

static const est_config_t cfg = EST_CONFIG_INIT;
static est_state_t s;

static int init(void)
{
    return (est_init(&cfg, &s) == EST_OK) ? 0 : 1;
}

/* inputs: k, 3 readings, p_a, p_b; outputs: status, x_hat, the posterior z+ */
static int step(const long long *v, long long *got)
{
    const est_meas_t y = { (int16_t)v[1], (int16_t)v[2], (int16_t)v[3] };
    const q16_16_t f = est_force_n(&cfg, (uint16_t)v[4], (uint16_t)v[5]);
    int16_t x[EST_NX];
    const est_status_t st = est_step(&cfg, &s, &y, f, f, x);
    got[0] = (long long)st;
    for (unsigned i = 0U; i < EST_NX; i++) {
        got[1U + i] = (long long)x[i];
    }
    for (unsigned i = 0U; i < EST_NZ; i++) {
        got[1U + EST_NX + i] = (long long)s.post[i];
    }
    return (st == EST_SATURATED) ? 1 : 0;
}

int main(int argc, char **argv)
{
    static const csv_check_t est = { "est_init", init, N_IN, N_OUT, step, "est_step", "with a saturation" };
    return csv_check_main(argc, argv, &est);
}
