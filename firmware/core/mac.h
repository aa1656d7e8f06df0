/*
 * mac.h - HalfSipHash-2-4 with a 32-bit tag (Aumasson and Bernstein; the reference code and its
 * vectors: github.com/veorq/SipHash, halfsiphash.c, vectors.h vectors_hsip32), streaming: the
 * message is given in pieces of any length. A 64-bit key, 2 compression and 4 finalisation
 * rounds of 32-bit ARX. Pure, no I/O, no heap; the aggregated MAC of auth.h runs on it.
 *
 *     mac_state_t s;  mac_init(&s, key);  mac_update(&s, p, n); ...;  tag = mac_final(&s);
 *
 * The tag is the reference's 4 output bytes read little-endian (byte 0 = bits 0..7), so a frame
 * signal packed little-endian from it carries the reference's bytes in order.
 */
#ifndef MAC_H
#define MAC_H

#include <stdint.h>

#define MAC_KEY_BYTES (8U)

typedef struct {
    uint32_t v[4];                  /* the four state words v0..v3 */
    uint32_t pending;               /* message bytes not yet compressed, little-endian */
    uint8_t npending;               /* 0..3 bytes in pending */
    uint8_t len;                    /* message length mod 256 (the reference's last byte) */
} mac_state_t;

/* s <- the initial state for key[0..7]. */
void mac_init(mac_state_t *s, const uint8_t key[MAC_KEY_BYTES]);

/* Absorb data[0..n-1]. */
void mac_update(mac_state_t *s, const uint8_t *data, uint32_t n);

/* The 32-bit tag of everything absorbed since mac_init. s is left finalised: init it again
 * before the next message (finalise a copy to read a running tag). */
uint32_t mac_final(mac_state_t *s);

#endif /* MAC_H */
