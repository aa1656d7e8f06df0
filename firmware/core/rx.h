/* rx.h - receive-side checks shared by ecu.c (ecu_receive itself lives in rx.c). */
#ifndef RX_H
#define RX_H

#include <stdint.h>
#include <stdbool.h>
#include "ecu.h"

/*
 * Per-step input check: latches timeout/sensor/stamp/E2E flags and returns true when both rows
 * have a valid, fault-free frame no older than their timeout, stamped no later than now_us, and
 * their E2E state is not ERROR. periods: whole periods since the previous step (rounded), the
 * number of frames each row should have sent since then. A row that timed out forgets its
 * counter (the next frame resynchronises).
 */
bool rx_inputs_valid(ecu_t *ecu, uint32_t now_us, uint32_t periods);

/* Forget every row's newest frame (a clock fault: their stamps are not comparable any more). */
void rx_forget(ecu_t *ecu);

/* Reset the receive state of every row (used by ecu_init). */
void rx_reset(ecu_t *ecu);

#endif /* RX_H */
