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

/* Read a vector CSV and repeat it up to 10 s; frames of its sensor readings (the last five
 * columns) sealed like the plant does (not measured). */
static int bench_load(const char *path)
{
    static int rows[BENCH_STEPS][5];
    FILE *fp = fopen(path, "r");
    char line[512];
    int n = 0;
    if (fp == NULL) {
        perror(path);
        return -1;
    }
    while ((n < BENCH_STEPS) && (fgets(line, (int)sizeof line, fp) != NULL)) {
        long k;
        double x[4], f, r, u;
        if ((line[0] != '#') && (line[0] != 'k') &&
            (sscanf(line, "%ld,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%d,%d,%d,%d,%d", &k, &x[0], &x[1], &x[2], &x[3], &f,
                    &r, &u, &rows[n][0], &rows[n][1], &rows[n][2], &rows[n][3], &rows[n][4]) == 13)) {
            n++;
        }
    }
    fclose(fp);
    if (n == 0) {
        return -1;
    }
    for (int k = 0; k < BENCH_STEPS; k++) {
        const int *y = rows[k % n];
        struct suspension_plant_chassis_t c = { .chs_counter = (uint8_t)(k & 15), .chs_body_accel = (int16_t)y[0],
            .chs_wheel_accel = (int16_t)y[1], .chs_travel = (int16_t)y[2] };
        struct suspension_plant_actuator_t a = { .act_counter = (uint8_t)(k & 15), .act_pressure_a = (uint16_t)y[3],
            .act_pressure_b = (uint16_t)y[4] };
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
