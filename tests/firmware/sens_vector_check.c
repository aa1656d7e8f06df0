/*
 * sens_vector_check.c - replay a sensor-monitor vector (the CSVs of tests/vectors/sens, written by
 * plant_sim.control.sens_vectors from the bit-exact golden model) through the core's monitor
 * (firmware/core/sens.c) and require every output bit for bit: the status, the faulty mask and
 * each channel's reasons. The estimator's bias estimates are the vector's inputs (post b_s, b_u).
 * Built per parameter set with that set's generated sens_config.h on the include path. Test code:
 * stdio ok.
 *
 * usage: sens_vector_check FILE.csv   -> exit 0 when identical, 1 on the first difference
 */
#include <stdio.h>
#include <stdlib.h>
#include "csv_rows.h"
#include "sens.h"
#include "sens_config.h"

#define N_IN   (1 + 3 + 2)
#define N_OUT  (2 + 3)
#define N_COLS (N_IN + N_OUT)

int main(int argc, char **argv)
{
    static const sens_config_t cfg = SENS_CONFIG_INIT;
    FILE *fp = csv_open(argc, argv);
    if (fp == NULL) {
        return 2;
    }
    sens_state_t s;
    est_state_t est = { 0 };
    if (sens_init(&cfg, &s) != SENS_OK) {
        fprintf(stderr, "%s: sens_init refused the generated configuration\n", argv[1]);
        fclose(fp);
        return 2;
    }
    char line[512];
    long rows = 0, fault_rows = 0;
    int bad = 0;
    while ((bad == 0) && (fgets(line, (int)sizeof line, fp) != NULL)) {
        if (csv_skip(line)) {
            continue;
        }
        long long v[N_COLS];
        if (csv_parse_row(line, v, N_COLS) != 0) {
            fprintf(stderr, "%s: bad row: %s", argv[1], line);
            fclose(fp);
            return 2;
        }
        const est_meas_t y = { (int16_t)v[1], (int16_t)v[2], (int16_t)v[3] };
        est.post[EST_Z_BS] = (q16_16_t)v[4];
        est.post[EST_Z_BS + 1U] = (q16_16_t)v[5];
        uint8_t mask = 0U;
        const sens_status_t st = sens_step(&cfg, &s, &y, &est, &mask);
        const long long got[N_OUT] = { (long long)st, (long long)mask, (long long)s.why[0], (long long)s.why[1],
                                       (long long)s.why[2] };
        for (int i = 0; i < N_OUT; i++) {
            if (got[i] != v[N_IN + i]) {
                fprintf(stderr, "  k=%lld column %d: C %lld, golden %lld\n", v[0], N_IN + i, got[i], v[N_IN + i]);
                bad = 1;
            }
        }
        fault_rows += (st == SENS_FAULT) ? 1 : 0;
        rows++;
    }
    fclose(fp);
    printf("%s: %ld rows (%ld with a fault), C sens_step == golden bit for bit: %s\n", argv[1], rows, fault_rows,
           ((bad == 0) && (rows > 0)) ? "PASS" : "FAIL");
    return ((bad == 0) && (rows > 0)) ? 0 : 1;
}
