/*
 * mrobs libFuzzer targets: shared helpers (host only, clang -fsanitize=fuzzer,address,undefined).
 *
 * FUZZ_REQUIRE(cond, fmt, ...) is the contract check of every target: a violated contract (a
 * non-finite output, a wrong status, a disagreement with the independent reference below) prints
 * one line naming the target, the source line and the values, then abort()s, so libFuzzer records
 * the input as a crash like any sanitizer report. The references here are second implementations
 * written from the specifications (gain_table.h, can_e2e.h, the DBC), not calls into firmware code.
 */
#ifndef MROBS_FUZZ_COMMON_H
#define MROBS_FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FUZZ_REQUIRE(cond, ...)                                                                              \
    do {                                                                                                     \
        if (!(cond)) {                                                                                       \
            fprintf(stderr, "mrobs-fuzz: contract violated at %s:%d: %s: ", __FILE__, __LINE__, #cond);      \
            fprintf(stderr, __VA_ARGS__);                                                                    \
            fputc('\n', stderr);                                                                             \
            abort();                                                                                         \
        }                                                                                                    \
    } while (0)

/* Finite binary32 by its bits (no libm, no FP exceptions). */
static inline int fuzz_finite_f32(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return (u & 0x7F800000u) != 0x7F800000u;
}

static inline float fuzz_f32_from_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static inline uint32_t fuzz_bits_of_f32(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

/* CRC-32/ISO-HDLC, bit by bit (reflected poly 0xEDB88320, init/xorout 0xFFFFFFFF): the zlib.crc32
 * reference; the core uses a nibble table. */
static inline uint32_t fuzz_crc32_ref(const uint8_t *p, size_t n)
{
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; ++i) {
        crc ^= p[i];
        for (int b = 0; b < 8; ++b) {
            crc = (crc & 1u) ? (crc >> 1) ^ 0xEDB88320u : (crc >> 1);
        }
    }
    return crc ^ 0xFFFFFFFFu;
}

/* CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF, not reflected), bit by bit, over
 * DataID low byte, DataID high byte, data[1..len-1] (can_e2e.h / AUTOSAR profile 11 "both"). */
static inline uint8_t fuzz_e2e_crc_ref(uint16_t data_id, const uint8_t *data, size_t len)
{
    uint8_t crc = 0xFFu;
    uint8_t buf[2 + 64];
    size_t n = 0;
    buf[n++] = (uint8_t)(data_id & 0xFFu);
    buf[n++] = (uint8_t)(data_id >> 8);
    for (size_t i = 1; i < len && n < sizeof buf; ++i) {
        buf[n++] = data[i];
    }
    for (size_t i = 0; i < n; ++i) {
        crc ^= buf[i];
        for (int b = 0; b < 8; ++b) {
            crc = (crc & 0x80u) ? (uint8_t)((crc << 1) ^ 0x1Du) : (uint8_t)(crc << 1);
        }
    }
    return (uint8_t)(crc ^ 0xFFu);
}

/* Little-endian field readers of the fuzz input (bytes past the end read as 0). */
typedef struct fuzz_reader {
    const uint8_t *p;
    size_t n;
    size_t pos;
} fuzz_reader_t;

static inline int fuzz_left(const fuzz_reader_t *r)
{
    return r->pos < r->n;
}

static inline uint8_t fuzz_u8(fuzz_reader_t *r)
{
    return (r->pos < r->n) ? r->p[r->pos++] : 0u;
}

static inline uint16_t fuzz_u16(fuzz_reader_t *r)
{
    uint16_t lo = fuzz_u8(r);
    return (uint16_t)(lo | ((uint16_t)fuzz_u8(r) << 8));
}

static inline uint32_t fuzz_u32(fuzz_reader_t *r)
{
    uint32_t lo = fuzz_u16(r);
    return lo | ((uint32_t)fuzz_u16(r) << 16);
}

#endif /* MROBS_FUZZ_COMMON_H */
