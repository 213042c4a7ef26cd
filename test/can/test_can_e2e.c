/*
 * E2E layer unit test: CRC-8 SAE J1850 against published check values, sender/receiver state
 * machine (good frames, bad CRC, repeated counter, lost frames, wrong sequence, timeout,
 * wrap-around, bad length, bad counter value, foreign data ID), DLC mapping.
 * Runs on the host (host., asan.) and is small enough for the Cortex-M4F QEMU runner.
 */
#include <stdio.h>
#include <string.h>

#include "mrobs/can_e2e.h"
#include "mrobs/can_frame.h"

static int g_fail;
#define CHECK(cond)                                                                                \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                                 \
            ++g_fail;                                                                              \
        }                                                                                          \
    } while (0)
#define CHECK_ST(got, want)                                                                        \
    do {                                                                                           \
        mrobs_e2e_status_t g_ = (got);                                                             \
        if (g_ != (want)) {                                                                        \
            printf("FAIL %s:%d: status %s, want %s\n", __FILE__, __LINE__,                         \
                   mrobs_e2e_status_name(g_), mrobs_e2e_status_name(want));                        \
            ++g_fail;                                                                              \
        }                                                                                          \
    } while (0)

/* Published CRC-8 SAE J1850 vectors (AUTOSAR SWS CRC Library, 8-bit SAE J1850 table; the
 * "123456789" check value 0x4B from the CRC catalogue). Computed here with init 0xFF and
 * xorout 0xFF over the raw bytes, i.e. without the E2E data ID. */
static unsigned j1850(const uint8_t *d, uint32_t n)
{
    const unsigned reg = mrobs_crc8_j1850_update(0xFFu, d, n);
    return reg ^ 0xFFu; /* final xor */
}

static void test_crc_published(void)
{
    static const struct {
        const char *hex;
        uint8_t crc;
    } v[] = {{"00000000", 0x59}, {"F20183", 0x37}, {"0FAA0055", 0x79}, {"00FF5511", 0xB8},
             {"332255AABBCCDDEEFF", 0xCB}, {"926B55", 0x8C}, {"FFFFFFFF", 0x74}};
    uint8_t buf[16];
    for (size_t i = 0; i < sizeof(v) / sizeof(v[0]); ++i) {
        size_t n = strlen(v[i].hex) / 2u;
        for (size_t k = 0; k < n; ++k) {
            unsigned b = 0;
            sscanf(&v[i].hex[2 * k], "%2x", &b);
            buf[k] = (uint8_t)b;
        }
        CHECK(j1850(buf, (uint32_t)n) == v[i].crc);
    }
    CHECK(j1850((const uint8_t *)"123456789", 9u) == 0x4Bu);
    /* E2E CRC = J1850 over (id lo, id hi, data[1..]): compare with the raw function */
    {
        uint8_t frame[4] = {0x00, 0x05, 0x34, 0x12};
        uint8_t cat[5] = {0x01, 0x1A, 0x05, 0x34, 0x12};
        CHECK(mrobs_e2e_crc(0x1A01u, frame, 4u) == j1850(cat, 5u));
    }
    CHECK(mrobs_e2e_crc(1u, NULL, 4u) == 0u);
    CHECK(mrobs_e2e_crc(1u, buf, 1u) == 0u);
    CHECK(mrobs_e2e_crc(1u, buf, 65u) == 0u);
}

static const mrobs_e2e_config_t k_cfg = {0x1A01u, 4u, 3u, 5000u};

static void make(mrobs_e2e_tx_t *tx, uint8_t *f, uint8_t payload)
{
    f[1] = 0x20u; /* upper nibble of byte 1 carries data (sensor status): must be kept */
    f[2] = payload;
    f[3] = (uint8_t)~payload;
    CHECK(mrobs_e2e_protect(&k_cfg, tx, f, 4u) == 0);
    CHECK((f[1] & 0xF0u) == 0x20u);
}

static void test_sequence(void)
{
    mrobs_e2e_tx_t tx = {0u};
    mrobs_e2e_rx_t rx;
    uint8_t f[4];
    uint32_t t = 1000u;
    mrobs_e2e_rx_init(&rx, 0u);

    /* first frame INITIAL, then 40 good frames across several counter wraps */
    make(&tx, f, 1u);
    CHECK((f[1] & 0x0Fu) == 0u);
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t), MROBS_E2E_INITIAL);
    for (int i = 0; i < 40; ++i) {
        t += 1000u;
        make(&tx, f, (uint8_t)i);
        CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t), MROBS_E2E_OK);
        CHECK(mrobs_e2e_update_timeout(&k_cfg, &rx, t) == 0);
    }
    CHECK(rx.accepted == 41u);
    CHECK(tx.counter == (uint8_t)(41u % 15u));

    /* repeated: the same frame again is rejected and does not refresh the timeout */
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t + 100u), MROBS_E2E_REPEATED);
    CHECK(rx.repeated == 1u);
    CHECK(rx.last_accept_us == t);

    /* bad CRC: every single-bit flip is caught; state unchanged */
    for (uint32_t bit = 0u; bit < 32u; ++bit) {
        uint8_t g[4];
        memcpy(g, f, 4u);
        g[bit / 8u] ^= (uint8_t)(1u << (bit % 8u));
        {
            mrobs_e2e_status_t st = mrobs_e2e_check(&k_cfg, &rx, g, 4u, t);
            CHECK(st == MROBS_E2E_BAD_CRC || st == MROBS_E2E_BAD_COUNTER);
        }
    }
    CHECK(rx.crc_errors + rx.length_errors == 32u);
    CHECK(rx.accepted == 41u);

    /* lost frames: skip 1 (delta 2) and 2 (delta 3) -> accepted, counted */
    make(&tx, f, 0u); /* sent but lost */
    make(&tx, f, 0u);
    t += 2000u;
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t), MROBS_E2E_OK_SOME_LOST);
    CHECK(rx.lost == 1u);
    make(&tx, f, 0u);
    make(&tx, f, 0u);
    make(&tx, f, 0u);
    t += 3000u;
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t), MROBS_E2E_OK_SOME_LOST);
    CHECK(rx.lost == 3u);

    /* jump of 4 > max_delta 3: rejected, then resynchronised on that counter */
    for (int i = 0; i < 4; ++i) {
        make(&tx, f, 0u);
    }
    t += 1000u;
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t), MROBS_E2E_WRONG_SEQUENCE);
    CHECK(rx.wrong_sequence == 1u);
    make(&tx, f, 0u);
    t += 1000u;
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t), MROBS_E2E_OK);

    /* bad length and a foreign data id */
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 3u, t), MROBS_E2E_BAD_LENGTH);
    {
        const mrobs_e2e_config_t other = {0x1A02u, 4u, 3u, 5000u};
        mrobs_e2e_tx_t tx2 = {tx.counter};
        uint8_t g[4] = {0, 0, 7, 7};
        CHECK(mrobs_e2e_protect(&other, &tx2, g, 4u) == 0);
        CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, g, 4u, t), MROBS_E2E_BAD_CRC);
    }

    /* counter value 15 with a valid CRC is never sent: BAD_COUNTER */
    {
        uint8_t g[4] = {0, 0x0F, 1, 2};
        g[0] = mrobs_e2e_crc(k_cfg.data_id, g, 4u);
        CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, g, 4u, t), MROBS_E2E_BAD_COUNTER);
    }

    /* timeout: exactly at the limit not yet, 1 us later yes; one episode however long */
    CHECK(mrobs_e2e_update_timeout(&k_cfg, &rx, t + 5000u) == 0);
    CHECK(mrobs_e2e_update_timeout(&k_cfg, &rx, t + 5001u) == 1);
    CHECK(mrobs_e2e_update_timeout(&k_cfg, &rx, t + 90000u) == 1);
    CHECK(rx.timeouts == 1u);
    /* after a timeout the next good frame is INITIAL whatever its counter */
    make(&tx, f, 0u);
    make(&tx, f, 0u);
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t + 91000u), MROBS_E2E_INITIAL);
    CHECK(mrobs_e2e_update_timeout(&k_cfg, &rx, t + 91000u) == 0);
    make(&tx, f, 0u);
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t + 92000u), MROBS_E2E_OK);
    /* a second episode is counted again */
    CHECK(mrobs_e2e_update_timeout(&k_cfg, &rx, t + 100000u) == 1);
    CHECK(rx.timeouts == 2u);
}

static void test_time_wrap(void)
{
    /* the microsecond clock wraps at 2^32: ages stay right across the wrap */
    mrobs_e2e_tx_t tx = {0u};
    mrobs_e2e_rx_t rx;
    uint8_t f[4];
    const uint32_t t0 = 0xFFFFF000u;
    mrobs_e2e_rx_init(&rx, t0);
    make(&tx, f, 1u);
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, f, 4u, t0 + 100u), MROBS_E2E_INITIAL);
    CHECK(mrobs_e2e_update_timeout(&k_cfg, &rx, t0 + 100u + 4000u) == 0); /* wrapped */
    CHECK(mrobs_e2e_update_timeout(&k_cfg, &rx, t0 + 100u + 5001u) == 1);
}

static void test_bad_arguments(void)
{
    mrobs_e2e_tx_t tx = {0u};
    mrobs_e2e_rx_t rx;
    uint8_t f[4] = {0};
    const mrobs_e2e_config_t bad_len = {1u, 1u, 3u, 0u};
    const mrobs_e2e_config_t bad_delta = {1u, 4u, 15u, 0u};
    mrobs_e2e_rx_init(&rx, 0u);
    CHECK(mrobs_e2e_protect(NULL, &tx, f, 4u) == -1);
    CHECK(mrobs_e2e_protect(&k_cfg, NULL, f, 4u) == -1);
    CHECK(mrobs_e2e_protect(&k_cfg, &tx, NULL, 4u) == -1);
    CHECK(mrobs_e2e_protect(&k_cfg, &tx, f, 5u) == -1);
    CHECK(mrobs_e2e_protect(&bad_len, &tx, f, 1u) == -1);
    CHECK(mrobs_e2e_protect(&bad_delta, &tx, f, 4u) == -1);
    CHECK_ST(mrobs_e2e_check(&k_cfg, NULL, f, 4u, 0u), MROBS_E2E_BAD_ARGUMENT);
    CHECK_ST(mrobs_e2e_check(&k_cfg, &rx, NULL, 4u, 0u), MROBS_E2E_BAD_ARGUMENT);
    CHECK_ST(mrobs_e2e_check(&bad_delta, &rx, f, 4u, 0u), MROBS_E2E_BAD_ARGUMENT);
    CHECK(mrobs_e2e_update_timeout(NULL, &rx, 0u) == 1);
    /* a corrupted sender counter restarts at 0 instead of sending 15 */
    tx.counter = 200u;
    CHECK(mrobs_e2e_protect(&k_cfg, &tx, f, 4u) == 0);
    CHECK((f[1] & 0x0Fu) == 0u);
    /* timeout 0 = no supervision */
    {
        const mrobs_e2e_config_t no_to = {1u, 4u, 3u, 0u};
        CHECK(mrobs_e2e_update_timeout(&no_to, &rx, 0xFFFFFFFFu) == 0);
    }
}

static void test_dlc(void)
{
    static const uint8_t lens[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
    for (uint8_t d = 0u; d < 16u; ++d) {
        CHECK(mrobs_can_dlc_to_len(d) == lens[d]);
        CHECK(mrobs_can_len_to_dlc(lens[d]) == d);
    }
    CHECK(mrobs_can_len_to_dlc(9u) == 9u);
    CHECK(mrobs_can_len_to_dlc(33u) == 14u);
    CHECK(mrobs_can_len_to_dlc(200u) == 15u);
}

int main(void)
{
    test_crc_published();
    test_sequence();
    test_time_wrap();
    test_bad_arguments();
    test_dlc();
    if (g_fail != 0) {
        printf("test_can_e2e: %d check(s) failed\n", g_fail);
        return 1;
    }
    printf("test_can_e2e: all checks passed\n");
    return 0;
}
