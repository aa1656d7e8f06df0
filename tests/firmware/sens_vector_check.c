/*
 * sens_vector_check.c - replay a sensor-monitor vector (the CSVs of tests/vectors/sens, written by
 * plant_sim.control.sens_vectors from the bit-exact golden model) through the core's monitor
 * (firmware/core/sens.c) and require every output bit for bit: the status, the faulty mask and
 * each channel's reasons. The readings (est_meas_t's three and the two chamber pressures) and the
 * estimator's bias estimates (post b_s, b_u) are the vector's inputs.
 * Built per parameter set with that set's generated sens_config.h on the include path. Test code:
 * stdio ok.
 *
 * usage: sens_vector_check FILE.csv   -> exit 0 when identical, 1 on the first difference
 */
#include "csv_rows.h"
#include "sens.h"
#include "sens_config.h"

#define N_IN   (1 + 5 + 2)
#define N_OUT  (2 + (int)SENS_NCH)

static const sens_config_t cfg = SENS_CONFIG_INIT;
static sens_state_t s;
static est_state_t est;   /* only b_s, b_u: the vector's */

static int init(void)
{
    return (sens_init(&cfg, &s) == SENS_OK) ? 0 : 1;
}

/* inputs: k, 5 readings, b_s, b_u; outputs: status, faulty mask, each channel's reasons */
static int step(const long long *v, long long *got)
{
    const est_meas_t y = { (int16_t)v[1], (int16_t)v[2], (int16_t)v[3] };
    est.post[EST_Z_BS] = (q16_16_t)v[6];
    est.post[EST_Z_BS + 1U] = (q16_16_t)v[7];
    uint8_t mask = 0U;
    const sens_press_t p = { (uint16_t)v[4], (uint16_t)v[5], true };
    const sens_status_t st = sens_step(&cfg, &s, &y, &p, &est, &mask);
    got[0] = (long long)st;
    got[1] = (long long)mask;
    for (unsigned i = 0U; i < SENS_NCH; i++) {
        got[2U + i] = (long long)s.why[i];
    }
    return (st == SENS_FAULT) ? 1 : 0;
}

int main(int argc, char **argv)
{
    static const csv_check_t sens = { "sens_init", init, N_IN, N_OUT, step, "sens_step", "with a fault" };
    return csv_check_main(argc, argv, &sens);
}
