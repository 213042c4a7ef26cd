/* Golden trace reader: stdio on the host, semihosting on the QEMU Cortex-M4F image. */
#include "golden_trace.h"

#include <stddef.h>
#include <string.h>

#ifdef __arm__
#include "mrobs/qemu_mps2.h"
#else
#include <stdio.h>
#endif

static int32_t raw_read(golden_reader_t *r, void *buf, uint32_t len)
{
#ifdef __arm__
    return mrobs_semihost_read(r->handle, buf, len);
#else
    return (int32_t)fread(buf, 1u, len, (FILE *)r->file);
#endif
}

int32_t golden_open(golden_reader_t *r, const char *path)
{
    memset(r, 0, sizeof *r);
#ifdef __arm__
    r->handle = mrobs_semihost_open(path, MROBS_SEMIHOST_MODE_RB);
    if (r->handle < 0) {
        return -1;
    }
#else
    r->handle = -1;
    r->file = fopen(path, "rb");
    if (r->file == NULL) {
        return -1;
    }
#endif
    if (raw_read(r, &r->header, GOLDEN_HEADER_BYTES) != (int32_t)GOLDEN_HEADER_BYTES ||
        memcmp(r->header.magic, "MRGT0001", 8u) != 0 || r->header.n_channels != GOLDEN_N_CHANNELS) {
        golden_close(r);
        return -2;
    }
    r->remaining = r->header.n_samples;
    return 0;
}

int32_t golden_read(golden_reader_t *r, golden_row_t *rows, uint32_t max)
{
    const uint32_t n = (max < r->remaining) ? max : r->remaining;
    const uint32_t bytes = n * (uint32_t)sizeof(golden_row_t);
    if (n == 0u) {
        return 0;
    }
    if (raw_read(r, rows, bytes) != (int32_t)bytes) {
        return -1;
    }
    r->remaining -= n;
    return (int32_t)n;
}

void golden_close(golden_reader_t *r)
{
#ifdef __arm__
    if (r->handle >= 0) {
        (void)mrobs_semihost_close(r->handle);
    }
    r->handle = -1;
#else
    if (r->file != NULL) {
        (void)fclose((FILE *)r->file);
    }
    r->file = NULL;
#endif
}

/* CRC-32 continuation: mrobs_crc32 is one-shot, so continue it by hand (bitwise, test code). */
static uint32_t crc_update(uint32_t crc, const void *data, uint32_t len)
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
    crc = crc_update(crc, out->x, sizeof out->x);
    crc = crc_update(crc, &out->current_A, sizeof out->current_A);
    crc = crc_update(crc, out->premise, sizeof out->premise);
    crc = crc_update(crc, out->h, sizeof out->h);
    crc = crc_update(crc, &out->innovation_mps2, sizeof out->innovation_mps2);
    crc = crc_update(crc, &out->status, sizeof out->status);
    crc = crc_update(crc, &out->flags, sizeof out->flags);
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
