/* bench_common.h - vector loading and sensor-frame preparation shared by both bench builds. */
#ifndef BENCH_COMMON_H
#define BENCH_COMMON_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <stdint.h>
#include <valgrind/callgrind.h>
#include "ecu_port.h"
#include "crc8.h"
#include "suspension.h"

#define BENCH_STEPS (10000)       /* 10 s at 1 kHz */

typedef struct {
    ecu_frame_t chs;
    ecu_frame_t act;
} bench_in_t;

static bench_in_t bench_in[BENCH_STEPS];

/* Read a vector CSV and repeat it up to 10 s; frames sealed like the plant does (not measured). */
static int bench_load(const char *path)
{
    static const double scale[4] = { 1e-5, 1e-4, 1e-6, 2e-4 };
    static double rows[BENCH_STEPS][5];
    FILE *fp = fopen(path, "r");
    char line[512];
    int n = 0;
    if (fp == NULL) {
        perror(path);
        return -1;
    }
    while ((n < BENCH_STEPS) && (fgets(line, (int)sizeof line, fp) != NULL)) {
        long k;
        double r, u;
        if ((line[0] != '#') && (line[0] != 'k') &&
            (sscanf(line, "%ld,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &k, &rows[n][0], &rows[n][1],
                    &rows[n][2], &rows[n][3], &rows[n][4], &r, &u) == 8)) {
            n++;
        }
    }
    fclose(fp);
    if (n == 0) {
        return -1;
    }
    for (int k = 0; k < BENCH_STEPS; k++) {
        const double *x = rows[k % n];
        struct suspension_plant_chassis_t c = { .chs_counter = (uint8_t)(k & 15),
            .chs_susp_defl = (int16_t)lround(x[0] / scale[0]), .chs_body_vel = (int16_t)lround(x[1] / scale[1]),
            .chs_tire_defl = (int16_t)lround(x[2] / scale[2]) };
        struct suspension_plant_actuator_t a = { .act_counter = (uint8_t)(k & 15),
            .act_wheel_vel = (int16_t)lround(x[3] / scale[3]), .act_force = (int16_t)lround(x[4]) };
        bench_in[k].chs.id = SUSPENSION_PLANT_CHASSIS_FRAME_ID;
        bench_in[k].chs.dlc = SUSPENSION_PLANT_CHASSIS_LENGTH;
        (void)suspension_plant_chassis_pack(bench_in[k].chs.data, &c, SUSPENSION_PLANT_CHASSIS_LENGTH);
        bench_in[k].chs.data[0] = ecu_crc8_e2e((uint16_t)SUSPENSION_PLANT_CHASSIS_FRAME_ID, &bench_in[k].chs.data[1],
                                               SUSPENSION_PLANT_CHASSIS_LENGTH - 1U);
        bench_in[k].act.id = SUSPENSION_PLANT_ACTUATOR_FRAME_ID;
        bench_in[k].act.dlc = SUSPENSION_PLANT_ACTUATOR_LENGTH;
        (void)suspension_plant_actuator_pack(bench_in[k].act.data, &a, SUSPENSION_PLANT_ACTUATOR_LENGTH);
        bench_in[k].act.data[0] = ecu_crc8_e2e((uint16_t)SUSPENSION_PLANT_ACTUATOR_FRAME_ID, &bench_in[k].act.data[1],
                                               SUSPENSION_PLANT_ACTUATOR_LENGTH - 1U);
    }
    return n;
}

#endif /* BENCH_COMMON_H */
