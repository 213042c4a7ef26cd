/*
 * Golden trace files (*.mrgt): one paper sine test, 1 kHz, little-endian.
 *
 *   header, 32 bytes:
 *     char     magic[8]        "MRGT0001"
 *     uint32   n_samples
 *     uint32   n_channels      == GOLDEN_N_CHANNELS
 *     float32  Ts_s
 *     uint32   gains_crc32     crc32 field of the gain table the expected outputs came from
 *     uint32   out_crc32       CRC-32 of the whole output stream (see golden_output_crc)
 *     uint32   reserved        0
 *   then n_samples rows of GOLDEN_N_CHANNELS float32:
 *     accel_sprung_mps2, accel_unsprung_mps2, current_cmd_A  (observer inputs, noisy sensors)
 *     v_rel_true_mps                                         (plant truth, for the NRMSE)
 *     v_rel_expected_mps                                     (host core output with those gains)
 *
 * The reader works on the host (stdio) and on the QEMU Cortex-M4F image (semihosting).
 */
#ifndef MROBS_GOLDEN_TRACE_H
#define MROBS_GOLDEN_TRACE_H

#include <stdint.h>

#include "mrobs/observer.h"

#ifdef __cplusplus
extern "C" {
#endif

#define GOLDEN_N_CHANNELS 5u
#define GOLDEN_HEADER_BYTES 32u
#define GOLDEN_CHUNK 500u /* samples per read */

typedef struct golden_header {
    char magic[8];
    uint32_t n_samples;
    uint32_t n_channels;
    float Ts_s;
    uint32_t gains_crc32;
    uint32_t out_crc32;
    uint32_t reserved;
} golden_header_t;

typedef struct golden_row {
    float accel_sprung_mps2;
    float accel_unsprung_mps2;
    float current_cmd_A;
    float v_rel_true_mps;
    float v_rel_expected_mps;
} golden_row_t;

typedef struct golden_reader {
    int32_t handle; /* semihosting handle (ARM) */
    void *file;     /* FILE * (host) */
    golden_header_t header;
    uint32_t remaining;
} golden_reader_t;

/* Open and read the header. Returns 0, or -1 cannot open, -2 short/invalid header. */
int32_t golden_open(golden_reader_t *r, const char *path);

/* Read up to max rows; returns the number read (0 at the end), -1 on a short read. */
int32_t golden_read(golden_reader_t *r, golden_row_t *rows, uint32_t max);

void golden_close(golden_reader_t *r);

/* Running CRC-32 (zlib) over the bytes of the parts of each output that the golden fixes:
 * x[4], current_A, premise[3], h[8], innovation, status, flags. Start with crc = 0. */
uint32_t golden_output_crc(uint32_t crc, const mrobs_output_t *out);

/* Input of one row, all required channels flagged valid. */
mrobs_input_t golden_input(const golden_row_t *row);

#ifdef __cplusplus
}
#endif

#endif
