/*
 * mrobs-ecu's OS-independent logic: the lock-step scheduler (when to step) and the latency
 * percentiles (against a sorted-array reference computed here).
 */
#include <stdio.h>
#include <stdlib.h>

#include <string.h>

#include "latency.h"
#include "lockstep.h"
#include "mrobs/observer.h"
#include "retain.h"

static int g_fail;
#define CHECK(cond)                                                                                \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                                 \
            ++g_fail;                                                                              \
        }                                                                                          \
    } while (0)

#define A 0x100u
#define B 0x101u
#define CUR 0x108u
#define MS 1000000ull

static void test_lockstep(void)
{
    mrobs_lockstep_t ls;
    mrobs_lockstep_init(&ls, A, B, 20u * MS);
    /* idle: never step, wait forever */
    CHECK(mrobs_lockstep_poll(&ls, 1000u * MS) == 0);
    CHECK(mrobs_lockstep_wait_left(&ls, 0u) == UINT64_MAX);
    /* normal sample: current, A, B -> step after B (either order of A and B) */
    CHECK(mrobs_lockstep_before_frame(&ls, CUR, 0u) == 0);
    CHECK(mrobs_lockstep_after_frame(&ls, CUR, 0u) == 0);
    CHECK(mrobs_lockstep_before_frame(&ls, A, 1u) == 0);
    CHECK(mrobs_lockstep_after_frame(&ls, A, 1u) == 0);
    CHECK(mrobs_lockstep_wait_left(&ls, 1u + 5u * MS) == 15u * MS);
    CHECK(mrobs_lockstep_before_frame(&ls, B, 2u) == 0);
    CHECK(mrobs_lockstep_after_frame(&ls, B, 2u) == 1);
    mrobs_lockstep_stepped(&ls);
    CHECK(mrobs_lockstep_before_frame(&ls, B, 3u) == 0);
    CHECK(mrobs_lockstep_after_frame(&ls, B, 3u) == 0);
    CHECK(mrobs_lockstep_after_frame(&ls, A, 4u) == 1);
    mrobs_lockstep_stepped(&ls);
    /* partner lost, next sample already coming: A, A -> step before the second A */
    CHECK(mrobs_lockstep_after_frame(&ls, A, 10u * MS) == 0);
    CHECK(mrobs_lockstep_before_frame(&ls, A, 11u * MS) == 1);
    mrobs_lockstep_stepped(&ls);
    CHECK(mrobs_lockstep_after_frame(&ls, A, 11u * MS) == 0);
    CHECK(mrobs_lockstep_after_frame(&ls, B, 11u * MS) == 1);
    mrobs_lockstep_stepped(&ls);
    CHECK(ls.partial_steps == 1u);
    /* partner lost and the simulator waits for us: step when the wait limit is reached */
    CHECK(mrobs_lockstep_after_frame(&ls, B, 100u * MS) == 0);
    CHECK(mrobs_lockstep_poll(&ls, 100u * MS + 20u * MS - 1u) == 0);
    CHECK(mrobs_lockstep_wait_left(&ls, 100u * MS + 20u * MS - 1u) == 1u);
    CHECK(mrobs_lockstep_poll(&ls, 120u * MS) == 1);
    CHECK(mrobs_lockstep_wait_left(&ls, 121u * MS) == 0u);
    mrobs_lockstep_stepped(&ls);
    CHECK(ls.partial_steps == 2u && ls.timeout_steps == 1u);
    /* other ids never open or complete a sample */
    CHECK(mrobs_lockstep_after_frame(&ls, CUR, 200u * MS) == 0);
    CHECK(mrobs_lockstep_poll(&ls, 900u * MS) == 0);
}

static int cmp_i64(const void *a, const void *b)
{
    const long long x = *(const long long *)a, y = *(const long long *)b;
    return (x > y) - (x < y);
}

static void test_latency(void)
{
    static mrobs_latency_t h;
    static long long v[20000];
    unsigned seed = 12345u;
    mrobs_latency_init(&h);
    CHECK(mrobs_latency_percentile_us(&h, 0.5) == 0.0);
    for (int i = 0; i < 20000; ++i) {
        seed = seed * 1103515245u + 12345u;
        v[i] = (long long)((seed >> 8) % 3000000u); /* 0 .. 3 ms in ns */
        mrobs_latency_add_ns(&h, v[i]);
    }
    qsort(v, 20000, sizeof(v[0]), cmp_i64);
    {
        const double ps[4] = {0.5, 0.99, 0.999, 1.0};
        const int rank[4] = {10000, 19800, 19980, 20000}; /* ceil(p n) */
        for (int k = 0; k < 4; ++k) {
            const double ref_us = (double)v[rank[k] - 1] / 1000.0;
            const double got = mrobs_latency_percentile_us(&h, ps[k]);
            /* the histogram reports the upper edge of the 1 us bin: ref <= got < ref + 1 us */
            CHECK(got >= ref_us && got < ref_us + 1.0);
        }
    }
    CHECK(mrobs_latency_max_us(&h) == (double)v[19999] / 1000.0);
    mrobs_latency_add_ns(&h, -5);
    CHECK(h.negative == 1u);
    mrobs_latency_add_ns(&h, 10000000000LL); /* 10 s: lands in the last bin, max exact */
    CHECK(mrobs_latency_max_us(&h) == 1.0e7);
}

/* retain.h: a record round-trips bit for bit; the layout is the documented one (checked with an
 * independent CRC of the 12 bytes written by hand); every corruption, another gain table, a zeroed
 * (clean-stop) record and a non-finite bias decode as "no record". */
static void test_retain(void)
{
    uint8_t rec[MROBS_RETAIN_BYTES], hand[12];
    float b = 0.0f;
    const float want = -0.0371f;
    uint32_t bits;
    mrobs_retain_encode(rec, 0x152E7084u, want);
    CHECK(mrobs_retain_decode(rec, 0x152E7084u, &b) == 1);
    CHECK(memcmp(&b, &want, sizeof b) == 0);
    memcpy(&bits, &want, sizeof bits);
    {
        const uint32_t words[3] = {0x5242524Du, 0x152E7084u, bits};
        for (int w = 0; w < 3; ++w) {
            for (int k = 0; k < 4; ++k) {
                hand[4 * w + k] = (uint8_t)(words[w] >> (8 * k));
            }
        }
        CHECK(memcmp(rec, hand, 12u) == 0);
        {
            const uint32_t crc = mrobs_crc32(hand, 12u);
            CHECK(rec[12] == (uint8_t)crc && rec[15] == (uint8_t)(crc >> 24));
        }
    }
    CHECK(mrobs_retain_decode(rec, 0x152E7085u, &b) == 0); /* learnt with another table */
    for (unsigned i = 0; i < MROBS_RETAIN_BYTES; ++i) {
        uint8_t bad[MROBS_RETAIN_BYTES];
        memcpy(bad, rec, sizeof bad);
        bad[i] ^= 0x10u;
        CHECK(mrobs_retain_decode(bad, 0x152E7084u, &b) == 0);
    }
    {
        static const uint8_t zero[MROBS_RETAIN_BYTES];
        CHECK(mrobs_retain_decode(zero, 0u, &b) == 0);
    }
    {
        uint32_t nan_bits = 0x7FC00000u, inf_bits = 0x7F800000u;
        float nan_f, inf_f;
        memcpy(&nan_f, &nan_bits, sizeof nan_f);
        memcpy(&inf_f, &inf_bits, sizeof inf_f);
        mrobs_retain_encode(rec, 1u, nan_f);
        CHECK(mrobs_retain_decode(rec, 1u, &b) == 0);
        mrobs_retain_encode(rec, 1u, inf_f);
        CHECK(mrobs_retain_decode(rec, 1u, &b) == 0);
    }
    CHECK(memcmp(&b, &want, sizeof b) == 0); /* untouched by the refused records */
}

/* retain.h, stored bias record: round-trips bit for bit with magic "MRBS" in the same layout; a
 * retained record is never taken for a stored one nor the other way round (the two files differ in
 * lifetime: a stored bias survives a clean stop, a retained one must not). */
static void test_bias_store(void)
{
    uint8_t rec[MROBS_RETAIN_BYTES];
    float b = 0.0f;
    const float want = 0.0987f;
    mrobs_bias_store_encode(rec, 0x152E7084u, want);
    CHECK(rec[0] == 0x4Du && rec[1] == 0x52u && rec[2] == 0x42u && rec[3] == 0x53u); /* "MRBS" */
    CHECK(mrobs_bias_store_decode(rec, 0x152E7084u, &b) == 1);
    CHECK(memcmp(&b, &want, sizeof b) == 0);
    CHECK(mrobs_bias_store_decode(rec, 0xFC7269E3u, &b) == 0); /* learnt with another table */
    b = 0.0f;
    CHECK(mrobs_retain_decode(rec, 0x152E7084u, &b) == 0); /* a stored record is no retained one */
    mrobs_retain_encode(rec, 0x152E7084u, want);
    CHECK(mrobs_bias_store_decode(rec, 0x152E7084u, &b) == 0); /* and the other way round */
    CHECK(b == 0.0f);                                          /* untouched */
    for (unsigned i = 0; i < MROBS_RETAIN_BYTES; ++i) {
        uint8_t bad[MROBS_RETAIN_BYTES];
        mrobs_bias_store_encode(bad, 7u, want);
        bad[i] ^= 0x01u;
        CHECK(mrobs_bias_store_decode(bad, 7u, &b) == 0);
    }
}

int main(void)
{
    test_lockstep();
    test_latency();
    test_retain();
    test_bias_store();
    if (g_fail != 0) {
        printf("test_can_ecu_logic: %d check(s) failed\n", g_fail);
        return 1;
    }
    printf("test_can_ecu_logic: all checks passed\n");
    return 0;
}
