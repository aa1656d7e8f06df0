/* crc8.h - CRC-8/SAE-J1850 with an E2E data ID (the DBC's protection of every application frame). */
#ifndef CRC8_H
#define CRC8_H

#include <stdint.h>

/*
 * CRC-8/SAE-J1850: poly 0x1D, init 0xFF, no reflection, xorout 0xFF (check value 0x4B over
 * "123456789"). ecu_crc8_e2e() feeds data_id low byte, data_id high byte, then len bytes of buf.
 * For a frame: ecu_crc8_e2e(data_id, &data[1], dlc - 1) must equal data[0].
 */
uint8_t ecu_crc8_j1850(const uint8_t *buf, uint8_t len);
uint8_t ecu_crc8_e2e(uint16_t data_id, const uint8_t *buf, uint8_t len);

#endif /* CRC8_H */
