/* Checks one generated gain table in memory (built once per gains/<name>/ set by
 * mrobs_add_gain_set_test in gains/CMakeLists.txt): CRC-32/ISO-HDLC over the bytes before crc32
 * (bitwise, independent of Python's zlib), the header macros, the contract's fixed fields, that the
 * core accepts the table, and optionally the envelope a profile asks for
 * (`--v-max M --accel-limit A`, both exact in binary32).
 * Exit 0 = pass; one line per failure on stdout. */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mrobs/observer.h"
#include MROBS_GAINS_HEADER

#define STR2(x) #x
#define STR(x) STR2(x)

static uint32_t crc32_iso_hdlc(const uint8_t *p, size_t n)
{
    uint32_t crc = 0xFFFFFFFFu;
    size_t i;
    for (i = 0u; i < n; ++i) {
        uint32_t b;
        crc ^= (uint32_t)p[i];
        for (b = 0u; b < 8u; ++b) {
            const uint32_t mask = (uint32_t)(0u - (crc & 1u));
            crc = (crc >> 1) ^ (0xEDB88320u & mask);
        }
    }
    return crc ^ 0xFFFFFFFFu;
}

/* exact comparison without float ==: the stored binary32 bit pattern */
static uint32_t f32_bits(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

int main(int argc, char **argv)
{
    int fails = 0;
    const mrobs_gain_table_t *t = &MROBS_GAINS_TABLE;
    uint8_t bytes[sizeof(mrobs_gain_table_t)];
    const size_t n = offsetof(mrobs_gain_table_t, crc32);
    uint32_t crc;
    uint32_t bad_offset = 0u;
    int32_t err;
    int i;

    if (crc32_iso_hdlc((const uint8_t *)"123456789", 9u) != 0xCBF43926u) {
        printf("FAIL crc32 routine: check value of \"123456789\" is not 0xCBF43926\n");
        fails++;
    }
    memcpy(bytes, t, sizeof bytes);
    crc = crc32_iso_hdlc(bytes, n);
    if (crc != t->crc32) {
        printf("FAIL crc32 over %u bytes = 0x%08X, table says 0x%08X\n", (unsigned)n, (unsigned)crc,
               (unsigned)t->crc32);
        fails++;
    }
    if (t->crc32 != MROBS_GAINS_CRC32) {
        printf("FAIL table crc32 0x%08X != %s\n", (unsigned)t->crc32, STR(MROBS_GAINS_CRC32));
        fails++;
    }
    if (n != 396u || sizeof(mrobs_gain_table_t) != 400u) {
        printf("FAIL layout: %u bytes before crc32, sizeof %u (contract schema 3: 396, 400)\n", (unsigned)n,
               (unsigned)sizeof(mrobs_gain_table_t));
        fails++;
    }
    if (t->schema_version != MROBS_GAIN_SCHEMA_VERSION || (t->form != MROBS_FORM_DMVT_BLENDED && t->form != MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z) ||
        t->n_states != MROBS_GAINS_N_STATES || t->n_vertices != MROBS_N_VERTICES) {
        printf("FAIL header fields: schema %u form %u n_states %u n_vertices %u\n",
               (unsigned)t->schema_version, (unsigned)t->form, (unsigned)t->n_states,
               (unsigned)t->n_vertices);
        fails++;
    }
    for (i = 1; i + 1 < argc; i += 2) {
        const float want = strtof(argv[i + 1], NULL);
        if (strcmp(argv[i], "--v-max") == 0) {
            if (f32_bits(t->state_max[MROBS_X_V]) != f32_bits(want) ||
                f32_bits(t->state_min[MROBS_X_V]) != f32_bits(-want)) {
                printf("FAIL envelope: v clamp [%g, %g] m/s, profile +-%g\n", (double)t->state_min[MROBS_X_V],
                       (double)t->state_max[MROBS_X_V], (double)want);
                fails++;
            }
        } else if (strcmp(argv[i], "--accel-limit") == 0) {
            if (f32_bits(t->accel_limit_mps2) != f32_bits(want)) {
                printf("FAIL envelope: accel limit %g m/s^2, profile %g\n", (double)t->accel_limit_mps2,
                       (double)want);
                fails++;
            }
        } else {
            printf("FAIL usage: unknown option %s\n", argv[i]);
            fails++;
        }
    }
    err = mrobs_table_check(t, &bad_offset);
    if (err != MROBS_OK) {
        printf("FAIL core refuses the table: %s at byte %u\n", mrobs_error_name(err), (unsigned)bad_offset);
        fails++;
    }
    if (fails == 0) {
        printf("ok: %s crc32 0x%08X over %u bytes, schema %u, %u states, accepted by the core\n",
               STR(MROBS_GAINS_TABLE), (unsigned)crc, (unsigned)n, (unsigned)t->schema_version,
               (unsigned)t->n_states);
    }
    return fails == 0 ? 0 : 1;
}
