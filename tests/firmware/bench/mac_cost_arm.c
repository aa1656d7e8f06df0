/*
 * mac_cost_arm.c - the aggregated MAC's cost on an emulated Cortex-M4 (scripts/mac_cost.sh: qemu
 * mps2-an386, -icount shift=0, SysTick at 25 MHz = 40 instructions per tick, as the PIL). One
 * 20 ms window of each direction, the core's own calls (firmware/core/auth.c) on the bus's frames:
 * 20 PLANT_Chassis + 20 PLANT_Actuator absorbed and one PLANT_Auth checked (the ECU's
 * verification), 20 ECU_ValveCmd absorbed and one ECU_Auth sealed (its generation). A benchmark:
 * it prints numbers, it asserts nothing but that the genuine window verifies.
 */
#include <stdint.h>
#include <stdio.h>
#include "auth.h"
#include "mac.h"
#include "suspension.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010UL)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014UL)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018UL)
#define INSNS_PER_TICK (40U)
#define WINDOW (20U)

static const uint8_t key[MAC_KEY_BYTES] = { 0x3aU, 0x91U, 0x5cU, 0x07U, 0xe2U, 0x44U, 0xb8U, 0x6dU };
static auth_rx_t rx;
static auth_tx_t tx;
static auth_tx_t plant;                 /* the plant's side, to make a PLANT_Auth that verifies */

static uint32_t ticks_since(uint32_t a)
{
    return (a - SYST_CVR) & 0xFFFFFFUL;
}

static ecu_frame_t frame(uint32_t id, uint8_t dlc, uint32_t k)
{
    ecu_frame_t f = { id, dlc, { 0U } };
    for (uint8_t i = 0U; i < dlc; i++) {
        f.data[i] = (uint8_t)((k * 7U) + i);
    }
    return f;
}

int main(void);

int main(void)
{
    SYST_RVR = 0xFFFFFFUL;
    SYST_CVR = 0UL;
    SYST_CSR = 5UL;
    auth_rx_init(&rx, key);
    auth_tx_init(&tx, key);
    uint32_t t_rx = 0U, t_tx = 0U;
    /* the plant's tag over the same frames (mac.h directly, as the node computes it) */
    mac_state_t pm;
    mac_init(&pm, key);
    for (uint32_t k = 0U; k < WINDOW; k++) {
        const ecu_frame_t c = frame(SUSPENSION_PLANT_CHASSIS_FRAME_ID, SUSPENSION_PLANT_CHASSIS_LENGTH, k);
        const ecu_frame_t a = frame(SUSPENSION_PLANT_ACTUATOR_FRAME_ID, SUSPENSION_PLANT_ACTUATOR_LENGTH, k);
        const uint8_t ic[2] = { (uint8_t)(c.id & 0xFFU), (uint8_t)(c.id >> 8U) };
        const uint8_t ia[2] = { (uint8_t)(a.id & 0xFFU), (uint8_t)(a.id >> 8U) };
        mac_update(&pm, ic, 2U);
        mac_update(&pm, c.data, c.dlc);
        mac_update(&pm, ia, 2U);
        mac_update(&pm, a.data, a.dlc);
        const uint32_t t0 = SYST_CVR;
        (void)auth_rx_frame(&rx, &c);
        (void)auth_rx_frame(&rx, &a);
        t_rx += ticks_since(t0);
        const ecu_frame_t v = frame(SUSPENSION_ECU_VALVE_CMD_FRAME_ID, SUSPENSION_ECU_VALVE_CMD_LENGTH, k);
        const uint32_t t1 = SYST_CVR;
        (void)auth_tx_frame(&tx, &v);
        t_tx += ticks_since(t1);
    }
    const uint8_t fr[2] = { 5U, 0U };
    mac_update(&pm, fr, 2U);
    struct suspension_plant_auth_t m = { .pau_tag = mac_final(&pm), .pau_freshness = 5U };
    ecu_frame_t af = { SUSPENSION_PLANT_AUTH_FRAME_ID, SUSPENSION_PLANT_AUTH_LENGTH, { 0U } };
    (void)suspension_plant_auth_pack(af.data, &m, SUSPENSION_PLANT_AUTH_LENGTH);
    const uint32_t t2 = SYST_CVR;
    const auth_result_t r = auth_rx_check(&rx, &af, NULL);
    const uint32_t t_check = ticks_since(t2);
    ecu_frame_t out;
    const uint32_t t3 = SYST_CVR;
    auth_tx_seal(&tx, 5U, &out);
    const uint32_t t_seal = ticks_since(t3);
    printf("mac_cost: insns (SysTick x %u, +-%u per reading), one 20 ms window each way\n",
           INSNS_PER_TICK, INSNS_PER_TICK);
    printf("verify: %lu frames absorbed: %lu (%lu per sample of 2 frames), PLANT_Auth check: %lu, verdict %s\n",
           (unsigned long)(2U * WINDOW), (unsigned long)(t_rx * INSNS_PER_TICK),
           (unsigned long)(t_rx * INSNS_PER_TICK / WINDOW), (unsigned long)(t_check * INSNS_PER_TICK),
           (r == AUTH_OK) ? "OK" : "NOT OK");
    printf("generate: %lu commands absorbed: %lu (%lu per step), ECU_Auth seal: %lu\n",
           (unsigned long)WINDOW, (unsigned long)(t_tx * INSNS_PER_TICK),
           (unsigned long)(t_tx * INSNS_PER_TICK / WINDOW), (unsigned long)(t_seal * INSNS_PER_TICK));
    const uint32_t total = (t_rx + t_tx + t_check + t_seal) * INSNS_PER_TICK;
    printf("total per 20 ms: %lu insns = %lu per 1 ms period on average; largest single call: %lu\n",
           (unsigned long)total, (unsigned long)(total / WINDOW), (unsigned long)(t_check * INSNS_PER_TICK));
    (void)plant;
    return (r == AUTH_OK) ? 0 : 1;
}
