/*
 * rx.c - input validation: the RX policy table (default-deny), DLC, CRC-8 with data ID,
 * alive counter (repeat/gap/jump with wrap mod 16), sensor-fault bit, plausibility (the DBC's
 * signal minimum/maximum), timeout.
 * Order of checks: ID, DLC, CRC, counter, sensor bit, plausibility (cheapest first; the counter
 * is only trusted once the CRC has matched).
 */
#include <stddef.h>
#include "rx.h"
#include "crc8.h"
#include "suspension.h"

#define RX_COUNTER_MASK (0x0FU)
#define RX_AGE_FUTURE   (0x80000000U)   /* ages at or above 2^31 us are timestamps ahead of now */

/* Row timing from the DBC's GenMsgCycleTime: timeout = 3 lost frames + 0.5 ms jitter. */
#define RX_PERIOD_US(ms)  ((uint32_t)(ms) * 1000U)
#define RX_TIMEOUT_US(ms) ((3U * RX_PERIOD_US(ms)) + 500U)

/* The policy; max_delta_counter 3: up to 2 lost frames in a row are tolerated (flagged as a gap). */
static const ecu_rx_policy_t rx_table[ECU_RX_ROWS] = {
    { .id = SUSPENSION_PLANT_CHASSIS_FRAME_ID,
      .dlc = SUSPENSION_PLANT_CHASSIS_LENGTH,
      .data_id = (uint16_t)SUSPENSION_PLANT_CHASSIS_FRAME_ID,
      .period_us = RX_PERIOD_US(SUSPENSION_PLANT_CHASSIS_CYCLE_TIME_MS),
      .timeout_us = RX_TIMEOUT_US(SUSPENSION_PLANT_CHASSIS_CYCLE_TIME_MS),
      .max_delta_counter = 3U },
    { .id = SUSPENSION_PLANT_ACTUATOR_FRAME_ID,
      .dlc = SUSPENSION_PLANT_ACTUATOR_LENGTH,
      .data_id = (uint16_t)SUSPENSION_PLANT_ACTUATOR_FRAME_ID,
      .period_us = RX_PERIOD_US(SUSPENSION_PLANT_ACTUATOR_CYCLE_TIME_MS),
      .timeout_us = RX_TIMEOUT_US(SUSPENSION_PLANT_ACTUATOR_CYCLE_TIME_MS),
      .max_delta_counter = 3U }
};

/* Per-row sensor-fault bit (the timeout bits live in rx_inputs_valid). */
static const uint16_t rx_sensor_flag[ECU_RX_ROWS] = { ECU_FAULT_CHS_SENSOR, ECU_FAULT_ACT_SENSOR };

const ecu_rx_policy_t *ecu_rx_table(uint8_t *rows)
{
    if (rows != NULL) {
        *rows = (uint8_t)ECU_RX_ROWS;
    }
    return rx_table;
}

void rx_reset(ecu_t *ecu)
{
    for (uint8_t i = 0U; i < (uint8_t)ECU_RX_ROWS; i++) {
        ecu->rx[i].last_valid_us = 0U;
        ecu->rx[i].last_counter = 0U;
        ecu->rx[i].seen = false;
        ecu->rx[i].sensor_fault = false;
    }
}

/* Row index for a CAN ID, or ECU_RX_ROWS when the ID is not listed. */
static uint8_t rx_find(uint32_t id)
{
    uint8_t row = (uint8_t)ECU_RX_ROWS;
    for (uint8_t i = 0U; i < (uint8_t)ECU_RX_ROWS; i++) {
        if (rx_table[i].id == id) {
            row = i;
        }
    }
    return row;
}

static void rx_reject(ecu_t *ecu, uint16_t flag)
{
    ecu->fault_flags |= flag;
    if (ecu->reject_count < UINT16_MAX) {
        ecu->reject_count++;
    }
}

/*
 * Alive counter. delta = (new - last) mod 16: 1 ok; 2..max_delta ok but frames were lost (gap);
 * 0 = repeat (rejected, reference kept); > max_delta = jump (rejected, reference resynchronised
 * so the next in-sequence frame is accepted again). The first frame after init/timeout syncs.
 */
static ecu_rx_result_t rx_check_counter(ecu_t *ecu, uint8_t row, uint8_t counter)
{
    ecu_rx_state_t *st = &ecu->rx[row];
    ecu_rx_result_t res = ECU_RX_ACCEPTED;
    if (st->seen) {
        const uint8_t delta = (uint8_t)((uint8_t)(counter - st->last_counter) & RX_COUNTER_MASK);
        if (delta == 0U) {
            res = ECU_RX_BAD_COUNTER;
        } else if (delta > rx_table[row].max_delta_counter) {
            res = ECU_RX_BAD_COUNTER;
            st->last_counter = counter;
        } else {
            if (delta > 1U) {
                ecu->fault_flags |= ECU_FAULT_COUNTER_GAP;
            }
        }
    }
    return res;
}

/* Plausibility: every signal within its DBC minimum/maximum (the generated *_is_in_range). */
static bool rx_chassis_plausible(const struct suspension_plant_chassis_t *m)
{
    bool ok = suspension_plant_chassis_chs_susp_defl_is_in_range(m->chs_susp_defl);
    ok = suspension_plant_chassis_chs_body_vel_is_in_range(m->chs_body_vel) && ok;
    ok = suspension_plant_chassis_chs_tire_defl_is_in_range(m->chs_tire_defl) && ok;
    return ok;
}

static bool rx_actuator_plausible(const struct suspension_plant_actuator_t *m)
{
    bool ok = suspension_plant_actuator_act_wheel_vel_is_in_range(m->act_wheel_vel);
    ok = suspension_plant_actuator_act_force_is_in_range(m->act_force) && ok;
    return ok;
}

/* Decode PLANT_Chassis into x1..x3 if plausible. */
static ecu_rx_result_t rx_chassis(ecu_t *ecu, const uint8_t *data)
{
    struct suspension_plant_chassis_t m;
    ecu_rx_result_t res = ECU_RX_ACCEPTED;
    (void)suspension_plant_chassis_unpack(&m, data, (size_t)SUSPENSION_PLANT_CHASSIS_LENGTH);
    if (m.chs_sensor_fault != 0U) {
        res = ECU_RX_SENSOR_FAULT;
    } else if (!rx_chassis_plausible(&m)) {
        res = ECU_RX_IMPLAUSIBLE;
    } else {
        ecu->x_counts[0] = m.chs_susp_defl;
        ecu->x_counts[1] = m.chs_body_vel;
        ecu->x_counts[2] = m.chs_tire_defl;
        ecu->chs_counter = m.chs_counter;
    }
    return res;
}

/* Decode PLANT_Actuator into x4 and F if plausible. */
static ecu_rx_result_t rx_actuator(ecu_t *ecu, const uint8_t *data)
{
    struct suspension_plant_actuator_t m;
    ecu_rx_result_t res = ECU_RX_ACCEPTED;
    (void)suspension_plant_actuator_unpack(&m, data, (size_t)SUSPENSION_PLANT_ACTUATOR_LENGTH);
    if (m.act_sensor_fault != 0U) {
        res = ECU_RX_SENSOR_FAULT;
    } else if (!rx_actuator_plausible(&m)) {
        res = ECU_RX_IMPLAUSIBLE;
    } else {
        ecu->x_counts[3] = m.act_wheel_vel;
        ecu->f_counts = m.act_force;
    }
    return res;
}

/* Frame passed ID/DLC/CRC/counter: decode, then update the row's freshness. */
static ecu_rx_result_t rx_accept(ecu_t *ecu, uint8_t row, const ecu_frame_t *frame, uint32_t now_us)
{
    ecu_rx_state_t *st = &ecu->rx[row];
    const ecu_rx_result_t res = (row == (uint8_t)ECU_RX_CHASSIS) ? rx_chassis(ecu, frame->data)
                                                                  : rx_actuator(ecu, frame->data);
    st->last_counter = (uint8_t)(frame->data[1] & RX_COUNTER_MASK);
    if (res == ECU_RX_IMPLAUSIBLE) {
        rx_reject(ecu, ECU_FAULT_IMPLAUSIBLE);
    } else {
        /* valid frame (possibly announcing a sensor fault): the row is alive */
        st->seen = true;
        st->last_valid_us = now_us;
        st->sensor_fault = (res == ECU_RX_SENSOR_FAULT);
        if (st->sensor_fault) {
            ecu->fault_flags |= rx_sensor_flag[row];
        }
    }
    return res;
}

ecu_rx_result_t ecu_receive(ecu_t *ecu, const ecu_frame_t *frame, uint32_t now_us)
{
    ecu_rx_result_t res;
    if ((ecu == NULL) || (frame == NULL) || (ecu->cfg == NULL)) {
        res = ECU_RX_NULL;
    } else {
        const uint8_t row = rx_find(frame->id);
        if (row >= (uint8_t)ECU_RX_ROWS) {
            res = ECU_RX_IGNORED;
        } else if (frame->dlc != rx_table[row].dlc) {
            res = ECU_RX_BAD_DLC;
            rx_reject(ecu, ECU_FAULT_DLC);
        } else if (ecu_crc8_e2e(rx_table[row].data_id, &frame->data[1], (uint8_t)(frame->dlc - 1U)) !=
                   frame->data[0]) {
            res = ECU_RX_BAD_CRC;
            rx_reject(ecu, ECU_FAULT_CRC);
        } else {
            res = rx_check_counter(ecu, row, (uint8_t)(frame->data[1] & RX_COUNTER_MASK));
            if (res == ECU_RX_ACCEPTED) {
                res = rx_accept(ecu, row, frame, now_us);
            } else {
                rx_reject(ecu, ECU_FAULT_COUNTER);
            }
        }
    }
    return res;
}

bool rx_inputs_valid(ecu_t *ecu, uint32_t now_us)
{
    static const uint16_t rx_timeout_flag[ECU_RX_ROWS] = { ECU_FAULT_CHS_TIMEOUT, ECU_FAULT_ACT_TIMEOUT };
    bool ok = true;
    for (uint8_t i = 0U; i < (uint8_t)ECU_RX_ROWS; i++) {
        ecu_rx_state_t *st = &ecu->rx[i];
        /* unsigned difference: correct across the 2^32 us wrap. A frame stamped after now_us
         * (port read the clock before draining its queue) gives an age >= 2^31: fresh, not old. */
        const uint32_t age_us = (uint32_t)(now_us - st->last_valid_us);
        if (st->seen && (age_us < RX_AGE_FUTURE) && (age_us > rx_table[i].timeout_us)) {
            st->seen = false;
        }
        if (!st->seen) {
            ecu->fault_flags |= rx_timeout_flag[i];
            ok = false;
        } else if (st->sensor_fault) {
            ecu->fault_flags |= rx_sensor_flag[i];
            ok = false;
        } else {
            /* fresh and fault-free */
        }
    }
    return ok;
}
