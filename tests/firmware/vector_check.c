/*
 * vector_check.c - replay a golden vector (a tests/vectors CSV, docs/control-law.md) through the
 * fixed-point control law and compare r and u. Built once per configuration with that
 * configuration's generated ctl_config.h on the include path. Test code: stdio and doubles ok.
 *
 * usage: vector_check FILE.csv   -> prints max errors, exit 1 when a tolerance is exceeded:
 *   r: |r_fx - r_golden| <= 0.1% of force_limit
 *   u: |u_fx - u_golden| <= 1 LSB (1 mV) + 0.1% of v_max, for the CMD_Voltage value sent
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "ecu.h"
#include "ctl.h"
#include "ctl_config.h"

static const double x_scale[4] = { 1e-5, 1e-4, 1e-6, 2e-4 };

static int16_t to_counts(double v, double scale, double *roundtrip_err)
{
    const double c = v / scale;
    const double r = nearbyint(c);
    const double e = fabs(c - r);
    if (e > *roundtrip_err) {
        *roundtrip_err = e;
    }
    return (int16_t)r;
}

int main(int argc, char **argv)
{
    static const ecu_config_t cfg = CTL_CONFIG_INIT;
    if (argc != 2) {
        fprintf(stderr, "usage: %s FILE.csv\n", argv[0]);
        return 2;
    }
    FILE *fp = fopen(argv[1], "r");
    if (fp == NULL) {
        perror(argv[1]);
        return 2;
    }
    const double f_lim = (double)cfg.lqr.force_limit_n / 65536.0;
    const double v_max = (double)cfg.valve.v_max_mv / 1000.0;
    const double tol_r = 1e-3 * f_lim;
    const double tol_u = 1e-3 + 1e-3 * v_max;
    char line[512];
    ecu_tdc_state_t s;
    long rows = 0, bad = 0, k_max_r = -1, k_max_u = -1;
    double max_r = 0.0, max_u = 0.0, max_u_fine = 0.0, rt = 0.0;
    while (fgets(line, (int)sizeof line, fp) != NULL) {
        if ((line[0] == '#') || (line[0] == 'k') || (line[0] == '\n')) {
            continue;
        }
        long k;
        double x[4], f, r_g, u_g;
        if (sscanf(line, "%ld,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &k, &x[0], &x[1], &x[2], &x[3], &f,
                   &r_g, &u_g) != 8) {
            fprintf(stderr, "%s: bad row: %s", argv[1], line);
            fclose(fp);
            return 2;
        }
        int16_t xc[4];
        for (int i = 0; i < 4; i++) {
            xc[i] = to_counts(x[i], x_scale[i], &rt);
        }
        const int16_t fc = to_counts(f, 1.0, &rt);
        const int32_t vrel = ctl_vrel(xc[1], xc[3]);
        if (rows == 0) {
            ctl_init(&s, fc, vrel, 0);          /* initial state of the contract */
        }
        bool sat = false;
        const q16_16_t r = ctl_lqr(&cfg, xc, &sat);
        const q16_16_t u = ctl_force_loop(&cfg, &s, r, fc, vrel, &sat);
        const double er = fabs((double)r / 65536.0 - r_g);
        const double eu = fabs((double)fxp_q16_to_i16(u) / 1000.0 - u_g);   /* what the bus carries */
        const double eu_fine = fabs((double)u / 65536.0 / 1000.0 - u_g);
        if (er > max_r) { max_r = er; k_max_r = k; }
        if (eu > max_u) { max_u = eu; k_max_u = k; }
        if (eu_fine > max_u_fine) { max_u_fine = eu_fine; }
        if ((er > tol_r) || (eu > tol_u)) {
            if (bad < 5) {
                fprintf(stderr, "  k=%ld r=%.4f (golden %.4f) u=%.5f (golden %.5f)\n", k,
                        (double)r / 65536.0, r_g, (double)u / 65536.0e3, u_g);
            }
            bad++;
        }
        rows++;
    }
    fclose(fp);
    printf("%s: %ld rows, max |dr| = %.2e N (%.2e%% FS, k=%ld, tol %.3f), max |du| = %.2f mV "
           "(k=%ld, tol %.1f mV; before 1 mV rounding %.3f mV), input round-trip %.1e counts: %s\n",
           argv[1], rows, max_r, 100.0 * max_r / f_lim, k_max_r, tol_r, max_u * 1e3, k_max_u,
           tol_u * 1e3, max_u_fine * 1e3, rt, (bad == 0 && rows > 0) ? "PASS" : "FAIL");
    return (bad == 0 && rows > 0) ? 0 : 1;
}
