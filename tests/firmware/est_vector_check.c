/*
 * est_vector_check.c - replay an estimator vector (the CSVs of tests/vectors/est, written by
 * plant_sim.control.est_vectors from the bit-exact golden model) through the fixed-point
 * estimator (firmware/core/est.c) and require every output bit for bit: the status, x_hat in the
 * LQR's counts and the posterior z+ (Q16.16 raw). Built per parameter set with that set's
 * generated est_config.h on the include path. Test code: stdio ok.
 *
 * usage: est_vector_check FILE.csv   -> exit 0 when identical, 1 on the first difference
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "csv_rows.h"
#include "est.h"
#include "est_config.h"

#define N_COLS (1 + 5 + 1 + 4 + 8)

int main(int argc, char **argv)
{
    static const est_config_t cfg = EST_CONFIG_INIT;
    FILE *fp = csv_open(argc, argv);
    if (fp == NULL) {
        return 2;
    }
    est_state_t s;
    if (est_init(&cfg, &s) != EST_OK) {
        fprintf(stderr, "%s: est_init refused the generated configuration\n", argv[1]);
        fclose(fp);
        return 2;
    }
    char line[1024];
    long rows = 0, sat_rows = 0;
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
        const q16_16_t f = est_force_n(&cfg, (uint16_t)v[4], (uint16_t)v[5]);
        int16_t x[EST_NX];
        const est_status_t st = est_step(&cfg, &s, &y, f, f, x);
        long long got[1 + EST_NX + EST_NZ];
        got[0] = (long long)st;
        for (unsigned i = 0U; i < EST_NX; i++) {
            got[1U + i] = (long long)x[i];
        }
        for (unsigned i = 0U; i < EST_NZ; i++) {
            got[1U + EST_NX + i] = (long long)s.post[i];
        }
        for (int i = 0; i < 1 + (int)EST_NX + (int)EST_NZ; i++) {
            if (got[i] != v[6 + i]) {
                fprintf(stderr, "  k=%lld column %d: C %lld, golden %lld\n", v[0], 6 + i, got[i], v[6 + i]);
                bad = 1;
            }
        }
        sat_rows += (st == EST_SATURATED) ? 1 : 0;
        rows++;
    }
    fclose(fp);
    printf("%s: %ld rows (%ld with a saturation), C est_step == golden bit for bit: %s\n", argv[1], rows,
           sat_rows, ((bad == 0) && (rows > 0)) ? "PASS" : "FAIL");
    return ((bad == 0) && (rows > 0)) ? 0 : 1;
}
