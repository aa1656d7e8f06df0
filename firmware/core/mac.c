/*
 * mac.c - HalfSipHash-2-4, 32-bit tag (mac.h). Word for word the reference's halfsiphash.c
 * (outlen 4): v = (0, 0, 0x6c796765, 0x74656462) xor the key words; each 4-byte little-endian
 * word m: v3 ^= m, 2 rounds, v0 ^= m; the last word holds the 0..3 bytes left and the length
 * mod 256 in its top byte; then v2 ^= 0xff, 4 rounds, tag = v1 ^ v3.
 */
#include "mac.h"

#define MAC_C_ROUNDS (2U)
#define MAC_D_ROUNDS (4U)

static uint32_t rotl(uint32_t x, uint32_t b)
{
    return (x << b) | (x >> (32U - b));
}

static void sipround(uint32_t v[4])
{
    v[0] += v[1];
    v[1] = rotl(v[1], 5U);
    v[1] ^= v[0];
    v[0] = rotl(v[0], 16U);
    v[2] += v[3];
    v[3] = rotl(v[3], 8U);
    v[3] ^= v[2];
    v[0] += v[3];
    v[3] = rotl(v[3], 7U);
    v[3] ^= v[0];
    v[2] += v[1];
    v[1] = rotl(v[1], 13U);
    v[1] ^= v[2];
    v[2] = rotl(v[2], 16U);
}

static void compress(uint32_t v[4], uint32_t m, uint32_t rounds)
{
    v[3] ^= m;
    for (uint32_t i = 0U; i < rounds; i++) {
        sipround(v);
    }
    v[0] ^= m;
}

static uint32_t le32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8U) | ((uint32_t)p[2] << 16U) | ((uint32_t)p[3] << 24U);
}

void mac_init(mac_state_t *s, const uint8_t key[MAC_KEY_BYTES])
{
    const uint32_t k0 = le32(&key[0]);
    const uint32_t k1 = le32(&key[4]);
    s->v[0] = k0;
    s->v[1] = k1;
    s->v[2] = 0x6c796765U ^ k0;
    s->v[3] = 0x74656462U ^ k1;
    s->pending = 0U;
    s->npending = 0U;
    s->len = 0U;
}

void mac_update(mac_state_t *s, const uint8_t *data, uint32_t n)
{
    for (uint32_t i = 0U; i < n; i++) {
        s->pending |= (uint32_t)data[i] << (8U * (uint32_t)s->npending);
        s->npending++;
        s->len = (uint8_t)(s->len + 1U);
        if (s->npending == 4U) {
            compress(s->v, s->pending, MAC_C_ROUNDS);
            s->pending = 0U;
            s->npending = 0U;
        }
    }
}

uint32_t mac_final(mac_state_t *s)
{
    compress(s->v, s->pending | ((uint32_t)s->len << 24U), MAC_C_ROUNDS);
    s->v[2] ^= 0xffU;
    for (uint32_t i = 0U; i < MAC_D_ROUNDS; i++) {
        sipround(s->v);
    }
    return s->v[1] ^ s->v[3];
}
