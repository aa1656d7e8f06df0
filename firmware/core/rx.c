/*
 * rx.c - input validation: the RX policy table (default-deny), DLC, CRC-8 with data ID,
 * alive counter (repeat/gap/jump with wrap mod 16), sensor-fault bit, plausibility (the DBC's
 * signal minimum/maximum), timeout, time stamps, and the per-row E2E state machine.
 * Order of checks: ID, DLC, CRC, stamp order, counter, sensor bit, plausibility (cheapest first;
 * the counter is only trusted once the CRC has matched).
 *
 * E2E state machine per row (docs/firmware-core.md, "E2E policy"): VALID or ERROR. Three tallies
 * feed it: the wrong-counter tally (+1 per repeated or out-of-window counter, -1 per accepted
 * counter; a same-counter frame with other contents sets it to the trip value at once), the
 * lost-sample share (counter steps, filtered over 2^RX_SHARE_SHIFT samples) and the frame-rate
 * share (steps on which the row ran more than RX_RATE_SLACK frames ahead of or behind the periods
 * elapsed: frames bunched by jitter cancel out, a slow, lossy or second sender does not). ERROR when the tally reaches
 * RX_TALLY_TRIP or a share exceeds RX_SHARE_TRIP; VALID again when the tally is 0 and both shares
 * are below RX_SHARE_CLEAR. An out-of-window counter never moves the reference, so one injected
 * frame per period is rejected while the genuine stream keeps being accepted.
 */
#include <stddef.h>
#include "rx.h"
#include "crc8.h"
#include "suspension.h"
#include "suspension_plausibility.h"    /* generated: each frame's signals within the DBC min/max */
#include "rx_policy.h"                  /* generated: timeout and E2E escalation policy */

#define RX_COUNTER_MASK (0x0FU)
#define RX_AGE_FUTURE   (0x80000000U)   /* ages at or above 2^31 us are timestamps ahead of now */
#define RX_SHARE_FULL   (65535U)        /* share 1.0 in Q0.16 */

/* Row timing from the DBC's GenMsgCycleTime and the policy (rx_policy.h, generated). */
#define RX_PERIOD_US(ms)  ((uint32_t)(ms) * 1000U)
#define RX_TIMEOUT_US(ms) ((RX_TIMEOUT_PERIODS * RX_PERIOD_US(ms)) + RX_TIMEOUT_SLACK_US)

static const ecu_rx_policy_t rx_table[ECU_RX_ROWS] = {
    { .id = SUSPENSION_PLANT_CHASSIS_FRAME_ID,
      .dlc = SUSPENSION_PLANT_CHASSIS_LENGTH,
      .data_id = (uint16_t)SUSPENSION_PLANT_CHASSIS_FRAME_ID,
      .period_us = RX_PERIOD_US(SUSPENSION_PLANT_CHASSIS_CYCLE_TIME_MS),
      .timeout_us = RX_TIMEOUT_US(SUSPENSION_PLANT_CHASSIS_CYCLE_TIME_MS),
      .max_delta_counter = RX_MAX_DELTA_COUNTER },
    { .id = SUSPENSION_PLANT_ACTUATOR_FRAME_ID,
      .dlc = SUSPENSION_PLANT_ACTUATOR_LENGTH,
      .data_id = (uint16_t)SUSPENSION_PLANT_ACTUATOR_FRAME_ID,
      .period_us = RX_PERIOD_US(SUSPENSION_PLANT_ACTUATOR_CYCLE_TIME_MS),
      .timeout_us = RX_TIMEOUT_US(SUSPENSION_PLANT_ACTUATOR_CYCLE_TIME_MS),
      .max_delta_counter = RX_MAX_DELTA_COUNTER }
};

/* Per-row sensor-fault bit (the timeout bits live in rx_inputs_valid). */
static const uint32_t rx_sensor_flag[ECU_RX_ROWS] = { ECU_FAULT_CHS_SENSOR, ECU_FAULT_ACT_SENSOR };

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
        ecu->rx[i].last_crc = 0U;
        ecu->rx[i].seen = false;
        ecu->rx[i].sensor_fault = false;
        ecu->rx[i].e2e_error = false;
        ecu->rx[i].wrong_tally = 0U;
        ecu->rx[i].rx_in_step = 0U;
        ecu->rx[i].loss_share = 0U;
        ecu->rx[i].rate_bucket = 0;
        ecu->rx[i].rate_share = 0U;
    }
}

void rx_forget(ecu_t *ecu)
{
    for (uint8_t i = 0U; i < (uint8_t)ECU_RX_ROWS; i++) {
        ecu->rx[i].seen = false;
        ecu->rx[i].rx_in_step = 0U;
        ecu->rx[i].rate_bucket = 0;
    }
}

/* One sample of a share filter: share <- share + (event - share) * 2^-RX_SHARE_SHIFT. */
static uint16_t rx_share(uint16_t share, bool event)
{
    const uint32_t s = (uint32_t)share;
    uint32_t r;
    if (event) {
        r = s + ((RX_SHARE_FULL - s) >> RX_SHARE_SHIFT);
    } else {
        r = s - (s >> RX_SHARE_SHIFT);
    }
    return (uint16_t)r;
}

/* One step of the rate tally: the bucket takes frames - periods within +/-RX_RATE_SLACK; a step
 * that overflows it (either way) is an event of the rate share (returned). */
static bool rx_rate(ecu_rx_state_t *st, uint32_t periods)
{
    const int32_t b = (int32_t)st->rate_bucket + (int32_t)st->rx_in_step - (int32_t)periods;
    const int32_t held = (int32_t)fxp_clamp64((fxp_acc_t)b, (fxp_acc_t)RX_RATE_SLACK);
    const bool event = (held != b);
    st->rate_bucket = (int8_t)held;
    st->rate_share = rx_share(st->rate_share, event);
    return event;
}

static void rx_tally_up(ecu_rx_state_t *st)
{
    if (st->wrong_tally < RX_TALLY_TRIP) {
        st->wrong_tally++;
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

static void rx_reject(ecu_t *ecu, uint32_t flag)
{
    ecu->fault_flags |= flag;
    ecu->rx_fault = true;
    if (ecu->reject_count < UINT8_MAX) {
        ecu->reject_count++;
    }
}

/*
 * Alive counter. delta = (new - last) mod 16: 1 ok; 2..max_delta ok but frames were lost (gap);
 * 0 = repeat (rejected, reference kept; with other contents than the newest frame a sequence
 * conflict: two senders); 16-max_delta..15 = behind the newest (rejected, a sequence conflict:
 * a second sender leads this one); otherwise > max_delta = jump (rejected, reference kept: the genuine stream goes
 * on being accepted, a restarted sender resynchronises after the row's timeout). The first frame
 * after init/timeout syncs. Feeds the wrong-counter tally and the lost-sample share.
 */
static ecu_rx_result_t rx_check_counter(ecu_t *ecu, uint8_t row, const ecu_frame_t *frame)
{
    ecu_rx_state_t *st = &ecu->rx[row];
    ecu_rx_result_t res = ECU_RX_ACCEPTED;
    if (st->seen) {
        const uint8_t counter = (uint8_t)(frame->data[1] & RX_COUNTER_MASK);
        const uint8_t delta = (uint8_t)((uint8_t)(counter - st->last_counter) & RX_COUNTER_MASK);
        const uint8_t window = rx_table[row].max_delta_counter;
        if (delta == 0U) {
            res = ECU_RX_BAD_COUNTER;
            if (frame->data[0] != st->last_crc) {
                ecu->fault_flags |= ECU_FAULT_SEQ_CONFLICT;
                st->wrong_tally = (uint8_t)RX_TALLY_TRIP;
            } else {
                rx_tally_up(st);
            }
        } else if (delta >= (uint8_t)(RX_COUNTER_MASK + 1U - window)) {
            /* 1..window behind the newest accepted counter: one sender never goes back (CAN keeps
             * a sender's order), so a second sequence is running ahead of this one (a
             * masquerader leading the genuine stream): a sequence conflict */
            res = ECU_RX_BAD_COUNTER;
            ecu->fault_flags |= ECU_FAULT_SEQ_CONFLICT;
            st->wrong_tally = (uint8_t)RX_TALLY_TRIP;
        } else if (delta > window) {
            res = ECU_RX_BAD_COUNTER;
            rx_tally_up(st);
        } else {
            if (delta > 1U) {
                ecu->fault_flags |= ECU_FAULT_COUNTER_GAP;
                ecu->rx_fault = true;
            }
            for (uint8_t i = 1U; i < delta; i++) {
                st->loss_share = rx_share(st->loss_share, true);
            }
            st->loss_share = rx_share(st->loss_share, false);
            if (st->wrong_tally > 0U) {
                st->wrong_tally--;
            }
        }
    }
    return res;
}

/* Decode PLANT_Chassis into the accelerometer and travel readings if plausible. */
static ecu_rx_result_t rx_chassis(ecu_t *ecu, const uint8_t *data)
{
    struct suspension_plant_chassis_t m;
    ecu_rx_result_t res = ECU_RX_ACCEPTED;
    (void)suspension_plant_chassis_unpack(&m, data, (size_t)SUSPENSION_PLANT_CHASSIS_LENGTH);
    if (m.chs_sensor_fault != 0U) {
        res = ECU_RX_SENSOR_FAULT;
    } else if (!suspension_plant_chassis_plausible(&m)) {
        res = ECU_RX_IMPLAUSIBLE;
    } else {
        ecu->meas.body_accel = m.chs_body_accel;
        ecu->meas.wheel_accel = m.chs_wheel_accel;
        ecu->meas.travel = m.chs_travel;
        ecu->chs_counter = m.chs_counter;
    }
    return res;
}

/* Decode PLANT_Actuator into the chamber pressure readings if plausible. */
static ecu_rx_result_t rx_actuator(ecu_t *ecu, const uint8_t *data)
{
    struct suspension_plant_actuator_t m;
    ecu_rx_result_t res = ECU_RX_ACCEPTED;
    (void)suspension_plant_actuator_unpack(&m, data, (size_t)SUSPENSION_PLANT_ACTUATOR_LENGTH);
    if (m.act_sensor_fault != 0U) {
        res = ECU_RX_SENSOR_FAULT;
    } else if (!suspension_plant_actuator_plausible(&m)) {
        res = ECU_RX_IMPLAUSIBLE;
    } else {
        ecu->p_a_counts = m.act_pressure_a;
        ecu->p_b_counts = m.act_pressure_b;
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
    st->last_crc = frame->data[0];
    if (st->rx_in_step < UINT8_MAX) {
        st->rx_in_step++;
    }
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

/* A stamp before the row's newest accepted frame: the port's clock went back. The row is
 * forgotten (this frame resynchronises it) and the next step's inputs are invalid. */
static void rx_check_stamp(ecu_t *ecu, uint8_t row, uint32_t now_us)
{
    ecu_rx_state_t *st = &ecu->rx[row];
    if (st->seen && ((uint32_t)(now_us - st->last_valid_us) >= RX_AGE_FUTURE)) {
        ecu->fault_flags |= ECU_FAULT_STAMP_AHEAD;
        st->seen = false;
        ecu->inputs_void = true;
    }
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
            rx_check_stamp(ecu, row, now_us);
            res = rx_check_counter(ecu, row, frame);
            if (res == ECU_RX_ACCEPTED) {
                res = rx_accept(ecu, row, frame, now_us);
            } else {
                rx_reject(ecu, ECU_FAULT_COUNTER);
            }
        }
    }
    return res;
}

/* E2E state of a row after this step's tallies (hysteresis between trip and clear). */
static bool rx_e2e_error(const ecu_rx_state_t *st)
{
    bool err;
    if (st->e2e_error) {
        err = (st->wrong_tally > 0U) || (st->loss_share >= RX_SHARE_CLEAR) ||
              (st->rate_share >= RX_SHARE_CLEAR);
    } else {
        err = (st->wrong_tally >= RX_TALLY_TRIP) || (st->loss_share > RX_SHARE_TRIP) ||
              (st->rate_share > RX_SHARE_TRIP);
    }
    return err;
}

bool rx_inputs_valid(ecu_t *ecu, uint32_t now_us, uint32_t periods)
{
    static const uint32_t rx_timeout_flag[ECU_RX_ROWS] = { ECU_FAULT_CHS_TIMEOUT, ECU_FAULT_ACT_TIMEOUT };
    static const uint32_t rx_e2e_flag[ECU_RX_ROWS] = { ECU_FAULT_CHS_E2E, ECU_FAULT_ACT_E2E };
    bool ok = true;
    for (uint8_t i = 0U; i < (uint8_t)ECU_RX_ROWS; i++) {
        ecu_rx_state_t *st = &ecu->rx[i];
        /* unsigned difference: correct across the 2^32 us wrap. An age >= 2^31 is a frame
         * stamped after this step: the clocks disagree, the sample is not known to be fresh. */
        const uint32_t age_us = (uint32_t)(now_us - st->last_valid_us);
        if (st->seen && (age_us >= RX_AGE_FUTURE)) {
            ecu->fault_flags |= ECU_FAULT_STAMP_AHEAD;
            st->seen = false;
        } else if (st->seen && (age_us > rx_table[i].timeout_us)) {
            /* the timeout ends the sequence the wrong-counter tally judged: the next frame
             * starts a new one (the shares, which measure the sender, are kept) */
            st->seen = false;
            st->wrong_tally = 0U;
            st->rate_bucket = 0;
        } else if (st->seen) {
            /* the rate tally runs while the row is alive (a timeout covers total loss) */
            if (rx_rate(st, periods)) {
                ecu->rx_fault = true;
            }
        } else {
            /* not alive: timeout below */
        }
        st->rx_in_step = 0U;
        st->e2e_error = rx_e2e_error(st);
        if (!st->seen) {
            ecu->fault_flags |= rx_timeout_flag[i];
            ok = false;
        } else if (st->sensor_fault) {
            ecu->fault_flags |= rx_sensor_flag[i];
            ok = false;
        } else {
            /* fresh and fault-free */
        }
        if (st->e2e_error) {
            ecu->fault_flags |= rx_e2e_flag[i];
            ok = false;
        }
    }
    return ok;
}
