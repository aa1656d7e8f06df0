/*
 * frame_runner.c - end-to-end replay: each vector row's sensor readings (its last five columns,
 * counts) become a sealed PLANT_Chassis + PLANT_Actuator frame pair (like the plant node sends),
 * fed through ecu_receive/ecu_step (the core estimates the state from them); the decoded
 * ECU_ValveCmd of every step and the core's estimate are printed as
 * "k,state,force_ref_N,voltage_mV,x1c,x2c,x3c,x4c,F_N". run_vectors.py compares the estimate with
 * the vector's x_hat and F (bit for bit) and the commands with the float golden model started at
 * the activation step. A law-only vector (8 columns, no readings) exits 3.
 * Test code (stdio, doubles). usage: frame_runner FILE.csv
 */
#include <math.h>
#include <stdio.h>
#include "ecu.h"
#include "crc8.h"
#include "suspension.h"
#include "ctl_config.h"

int main(int argc, char **argv)
{
    static const ecu_config_t cfg = CTL_CONFIG_INIT;
    static ecu_t ecu;
    char line[512];
    long row = 0;
    if ((argc != 2) || (ecu_init(&ecu, &cfg) != ECU_OK)) {
        return 2;
    }
    FILE *fp = fopen(argv[1], "r");
    if (fp == NULL) {
        perror(argv[1]);
        return 2;
    }
    while (fgets(line, (int)sizeof line, fp) != NULL) {
        long k;
        double x[4], f, r, u;
        int ya, yw, yt;
        unsigned pa, pb;
        if ((line[0] == '#') || (line[0] == 'k')) {
            continue;
        }
        const int n_in = sscanf(line, "%ld,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%d,%d,%d,%u,%u", &k, &x[0], &x[1], &x[2],
                                &x[3], &f, &r, &u, &ya, &yw, &yt, &pa, &pb);
        if (n_in == 8) {
            fclose(fp);
            return 3;                       /* a law-only vector: no readings to send */
        }
        if (n_in != 13) {
            continue;
        }
        const uint8_t ctr = (uint8_t)(row & 15);
        struct suspension_plant_chassis_t c = { .chs_counter = ctr, .chs_body_accel = (int16_t)ya,
            .chs_wheel_accel = (int16_t)yw, .chs_travel = (int16_t)yt };
        struct suspension_plant_actuator_t a = { .act_counter = ctr, .act_pressure_a = (uint16_t)pa,
            .act_pressure_b = (uint16_t)pb };
        ecu_frame_t fc = { SUSPENSION_PLANT_CHASSIS_FRAME_ID, SUSPENSION_PLANT_CHASSIS_LENGTH, { 0U } };
        ecu_frame_t fa = { SUSPENSION_PLANT_ACTUATOR_FRAME_ID, SUSPENSION_PLANT_ACTUATOR_LENGTH, { 0U } };
        ecu_frame_t tx[ECU_TX_MAX];
        (void)suspension_plant_chassis_pack(fc.data, &c, SUSPENSION_PLANT_CHASSIS_LENGTH);
        fc.data[0] = ecu_crc8_e2e((uint16_t)SUSPENSION_PLANT_CHASSIS_FRAME_ID, &fc.data[1], SUSPENSION_PLANT_CHASSIS_LENGTH - 1U);
        (void)suspension_plant_actuator_pack(fa.data, &a, SUSPENSION_PLANT_ACTUATOR_LENGTH);
        fa.data[0] = ecu_crc8_e2e((uint16_t)SUSPENSION_PLANT_ACTUATOR_FRAME_ID, &fa.data[1], SUSPENSION_PLANT_ACTUATOR_LENGTH - 1U);
        const uint32_t t = (uint32_t)row * 1000U;
        if ((ecu_receive(&ecu, &fc, t) != ECU_RX_ACCEPTED) || (ecu_receive(&ecu, &fa, t) != ECU_RX_ACCEPTED)) {
            fprintf(stderr, "%s: row %ld rejected\n", argv[1], row);
            return 1;
        }
        const uint8_t n = ecu_step(&ecu, t + 200U, tx, (uint8_t)ECU_TX_MAX);
        struct suspension_ecu_valve_cmd_t m;
        if ((n < 1U) || (tx[0].dlc != SUSPENSION_ECU_VALVE_CMD_LENGTH) ||
            (tx[0].data[0] != ecu_crc8_e2e(0x0080U, &tx[0].data[1], (uint8_t)(tx[0].dlc - 1U))) ||
            (suspension_ecu_valve_cmd_unpack(&m, tx[0].data, tx[0].dlc) != 0)) {
            return 1;
        }
        /* CMD_StrutActive: the bypass is never closed outside ACTIVE, and the frame carries what
         * ecu_strut_active() says (inside ACTIVE the law's scheduler may ask for the passive path) */
        if (((m.cmd_strut_active != 0U) && (ecu_state(&ecu) != (uint8_t)ECU_STATE_ACTIVE)) ||
            (m.cmd_strut_active != (ecu_strut_active(&ecu) ? 1U : 0U))) {
            fprintf(stderr, "%s: row %ld CMD_StrutActive %u in state %u\n", argv[1], row,
                    (unsigned)m.cmd_strut_active, (unsigned)ecu_state(&ecu));
            return 1;
        }
        printf("%ld,%u,%d,%d,%d,%d,%d,%d,%d\n", k, (unsigned)ecu_state(&ecu), m.cmd_force_ref, m.cmd_voltage,
               ecu.x_counts[0], ecu.x_counts[1], ecu.x_counts[2], ecu.x_counts[3], ecu.f_counts);
        row++;
    }
    fclose(fp);
    return 0;
}
