/* bench_fixed.c - one control step of the fixed-point core under callgrind: per step, the two
 * sensor frames are validated (ecu_receive) and ecu_step runs LQR + TDC + supervisor + packing.
 * Collection is toggled around the step only and dumped once per step (combined dump file). */
#include "bench_common.h"
#include "ecu.h"
#include "ctl_config.h"

static ecu_t ecu;
static const ecu_config_t cfg = CTL_CONFIG_INIT;

int main(int argc, char **argv)
{
    ecu_frame_t tx[ECU_TX_MAX];
    long sum_mv = 0;
    if ((argc != 2) || (bench_load(argv[1]) < 0) || (ecu_init(&ecu, &cfg) != ECU_OK)) {
        return 2;
    }
    /* qualification (INIT -> ACTIVE) before the measured run */
    for (uint32_t k = 0U; k < 30U; k++) {
        (void)ecu_receive(&ecu, &bench_in[k].chs, k * 1000U);
        (void)ecu_receive(&ecu, &bench_in[k].act, k * 1000U);
        (void)ecu_step(&ecu, k * 1000U + 100U, tx, (uint8_t)ECU_TX_MAX);
    }
    CALLGRIND_DUMP_STATS_AT("setup");
    for (uint32_t k = 30U; k < (uint32_t)BENCH_STEPS; k++) {
        const uint32_t t = k * 1000U;
        CALLGRIND_TOGGLE_COLLECT;
        (void)ecu_receive(&ecu, &bench_in[k].chs, t);
        (void)ecu_receive(&ecu, &bench_in[k].act, t);
        const uint8_t n = ecu_step(&ecu, t + 100U, tx, (uint8_t)ECU_TX_MAX);
        CALLGRIND_TOGGLE_COLLECT;
        CALLGRIND_DUMP_STATS;
        sum_mv += ecu_valve_mv(&ecu) + (long)n;
    }
    printf("bench_fixed: state %u, checksum %ld, sizeof(ecu_t) = %zu bytes, sizeof(ecu_config_t) = %zu bytes\n",
           (unsigned)ecu_state(&ecu), sum_mv, sizeof(ecu_t), sizeof(ecu_config_t));
    return 0;
}
