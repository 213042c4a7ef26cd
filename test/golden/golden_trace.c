/* Golden trace reader: stdio on the host, semihosting on the QEMU Cortex-M4F image. */
#include "golden_trace.h"

#include <stddef.h>
#include <string.h>

#ifdef __arm__
#include "mrobs/qemu_mps2.h"
#else
#include <stdio.h>
#endif

#define PATH_CAP 256u

static int32_t f_open(golden_file_t *f, const char *path)
{
#ifdef __arm__
    f->handle = mrobs_semihost_open(path, MROBS_SEMIHOST_MODE_RB);
    return (f->handle >= 0) ? 0 : -1;
#else
    f->handle = -1;
    f->file = fopen(path, "rb");
    return (f->file != NULL) ? 0 : -1;
#endif
}

static int32_t f_read(golden_file_t *f, void *buf, uint32_t len)
{
#ifdef __arm__
    return mrobs_semihost_read(f->handle, buf, len);
#else
    return (int32_t)fread(buf, 1u, len, (FILE *)f->file);
#endif
}

static void f_close(golden_file_t *f)
{
#ifdef __arm__
    if (f->handle >= 0) {
        (void)mrobs_semihost_close(f->handle);
    }
    f->handle = -1;
#else
    if (f->file != NULL) {
        (void)fclose((FILE *)f->file);
    }
    f->file = NULL;
#endif
}

static int with_ext(char *out, const char *name, uint32_t name_len, const char *ext)
{
    const uint32_t el = (uint32_t)strlen(ext);
    if (name_len + el + 1u > PATH_CAP) {
        return -1;
    }
    memcpy(out, name, name_len);
    memcpy(out + name_len, ext, el + 1u);
    return 0;
}

int32_t golden_open(golden_reader_t *r, const char *name, int want_exp)
{
    static const char suffix[] = "-faults";
    char path[PATH_CAP];
    uint32_t len = (uint32_t)strlen(name);
    const uint32_t sl = (uint32_t)(sizeof suffix - 1u);
    memset(r, 0, sizeof *r);
    r->in.handle = -1;
    r->exp.handle = -1;
    if (want_exp) {
        if (with_ext(path, name, len, ".exp") != 0 || f_open(&r->exp, path) != 0) {
            return -3;
        }
        r->has_exp = 1;
    }
    if (len > sl && memcmp(name + len - sl, suffix, sl) == 0) {
        r->faults = 1u;
        len -= sl;
    }
    if (with_ext(path, name, len, ".in") != 0 || f_open(&r->in, path) != 0) {
        golden_close(r);
        return -1;
    }
    if (f_read(&r->in, &r->in_header, GOLDEN_HEADER_BYTES) != (int32_t)GOLDEN_HEADER_BYTES ||
        memcmp(r->in_header.magic, "MRGI0001", 8u) != 0 || r->in_header.n_channels != GOLDEN_IN_CHANNELS) {
        golden_close(r);
        return -2;
    }
    r->in_crc = golden_crc_update(0u, &r->in_header, GOLDEN_HEADER_BYTES);
    if (r->has_exp &&
        (f_read(&r->exp, &r->exp_header, GOLDEN_HEADER_BYTES) != (int32_t)GOLDEN_HEADER_BYTES ||
         memcmp(r->exp_header.magic, "MRGE0001", 8u) != 0 || r->exp_header.n_channels != 1u ||
         r->exp_header.n_samples != r->in_header.n_samples)) {
        golden_close(r);
        return -4;
    }
    return 0;
}

int32_t golden_read(golden_reader_t *r, golden_row_t *rows, float *v_expected, uint32_t max)
{
    const uint32_t left = r->in_header.n_samples - r->next;
    const uint32_t n = (max < left) ? max : left;
    uint32_t k;
    if (n == 0u) {
        return 0;
    }
    if (f_read(&r->in, rows, n * (uint32_t)sizeof(golden_row_t)) != (int32_t)(n * sizeof(golden_row_t))) {
        return -1;
    }
    r->in_crc = golden_crc_update(r->in_crc, rows, n * (uint32_t)sizeof(golden_row_t));
    if (r->has_exp && f_read(&r->exp, v_expected, n * 4u) != (int32_t)(n * 4u)) {
        return -1;
    }
    if (r->faults) {
        for (k = 0; k < n; ++k) {
            golden_faults(r->next + k, &rows[k]);
        }
    }
    r->next += n;
    return (int32_t)n;
}

void golden_close(golden_reader_t *r)
{
    f_close(&r->in);
    if (r->has_exp) {
        f_close(&r->exp);
    }
}

uint32_t golden_crc_update(uint32_t crc, const void *data, uint32_t len)
{
    const uint8_t *p = (const uint8_t *)data;
    uint32_t i, k;
    crc = ~crc;
    for (i = 0; i < len; ++i) {
        crc ^= p[i];
        for (k = 0; k < 8u; ++k) {
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return ~crc;
}

uint32_t golden_output_crc(uint32_t crc, const mrobs_output_t *out)
{
    crc = golden_crc_update(crc, out->x, sizeof out->x);
    crc = golden_crc_update(crc, &out->current_A, sizeof out->current_A);
    crc = golden_crc_update(crc, out->premise, sizeof out->premise);
    crc = golden_crc_update(crc, out->h, sizeof out->h);
    crc = golden_crc_update(crc, &out->innovation_mps2, sizeof out->innovation_mps2);
    crc = golden_crc_update(crc, &out->status, sizeof out->status);
    crc = golden_crc_update(crc, &out->flags, sizeof out->flags);
    /* the reported gap error (observer.h "Settling after a gap"), pinned host vs Cortex-M4F too */
    crc = golden_crc_update(crc, &out->gap_error_sd_mps, sizeof out->gap_error_sd_mps);
    return crc;
}

mrobs_input_t golden_input(const golden_row_t *row)
{
    mrobs_input_t in;
    in.accel_sprung_mps2 = row->accel_sprung_mps2;
    in.accel_unsprung_mps2 = row->accel_unsprung_mps2;
    in.current_cmd_A = row->current_cmd_A;
    in.current_meas_A = 0.0f;
    in.valid_flags = MROBS_IN_REQUIRED;
    return in;
}

static float from_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, 4u);
    return f;
}

void golden_faults(uint32_t k, golden_row_t *row)
{
    /* (first, end, column mask bit0 as / bit1 au / bit2 cmd, value bits; 0 = pseudo-random bits) */
    static const struct {
        uint32_t first, end, cols, bits;
    } F[] = {
        {5000u, 5010u, 1u, 0x7FC00000u},   /* accel_sprung NaN: DEGRADED, prediction only */
        {7000u, 7100u, 2u, 0x7F800000u},   /* accel_unsprung +Inf x100: INVALID after 50, re-init */
        {9000u, 9001u, 1u, 0x49742400u},   /* accel_sprung 1e6 m/s^2: out of range */
        {11000u, 11020u, 4u, 0x7FC00000u}, /* current command NaN: held */
        {12000u, 12005u, 7u, 0u},          /* pseudo-random bit patterns in every input */
        {20000u, 20050u, 2u, 0x43FA0000u}, /* accel_unsprung 500 m/s^2 for exactly 50 samples */
        {25000u, 25001u, 4u, 0x40F00000u}, /* current command 7.5 A: clamped */
    };
    uint32_t i;
    for (i = 0; i < sizeof F / sizeof F[0]; ++i) {
        if (k >= F[i].first && k < F[i].end) {
            /* xorshift32 of the sample index: the same bits on every platform */
            uint32_t s = k * 2654435761u + 1u;
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            if (F[i].cols & 1u) {
                row->accel_sprung_mps2 = from_bits(F[i].bits ? F[i].bits : s);
            }
            if (F[i].cols & 2u) {
                row->accel_unsprung_mps2 = from_bits(F[i].bits ? F[i].bits : s * 747796405u);
            }
            if (F[i].cols & 4u) {
                row->current_cmd_A = from_bits(F[i].bits ? F[i].bits : s * 2891336453u);
            }
        }
    }
}
