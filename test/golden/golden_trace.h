/*
 * Golden traces of the observer core: the paper's six sine tests at 1 kHz, little-endian, in two
 * files per trace so that a gain change rewrites only the small expected-output files:
 *
 *   <name>.in   (data/golden_inputs.tar.gz; changes only with the plant or the scenarios)
 *     header 32 bytes: char magic[8] "MRGI0001", uint32 n_samples, uint32 n_channels (= 4),
 *                      float32 Ts_s, uint32 reserved[3] (0)
 *     n_samples rows of 4 float32: accel_sprung_mps2, accel_unsprung_mps2, current_cmd_A
 *                                  (the observer inputs exactly: noisy sensors, and the command in
 *                                  effect over (t_{k-1}, t_k] = host_sim's row k-1), v_rel_true_mps
 *   <name>.exp  (data/golden_expected.tar.gz; changes with the gains or the core)
 *     header 32 bytes: char magic[8] "MRGE0001", uint32 n_samples, uint32 n_channels (= 1),
 *                      float32 Ts_s, uint32 gains_crc32 (crc32 field of the table used),
 *                      uint32 out_crc32 (golden_output_crc over the whole run), uint32 in_crc32
 *                      (CRC-32 of the .in file the outputs belong to)
 *     n_samples float32: v_rel_expected_mps (host core output)
 *
 * A trace named <base>-faults has no .in of its own: it is <base>.in with the deterministic sensor
 * faults of golden_faults() applied while reading (the rejection/INVALID/re-init paths).
 * The reader works on the host (stdio) and on the QEMU Cortex-M4F image (semihosting).
 */
#ifndef MROBS_GOLDEN_TRACE_H
#define MROBS_GOLDEN_TRACE_H

#include <stdint.h>

#include "mrobs/observer.h"

#ifdef __cplusplus
extern "C" {
#endif

#define GOLDEN_HEADER_BYTES 32u
#define GOLDEN_IN_CHANNELS 4u
#define GOLDEN_CHUNK 500u /* samples per read */

typedef struct golden_header {
    char magic[8];
    uint32_t n_samples;
    uint32_t n_channels;
    float Ts_s;
    uint32_t word[3]; /* .in: reserved; .exp: gains_crc32, out_crc32, in_crc32 */
} golden_header_t;

typedef struct golden_row {
    float accel_sprung_mps2;
    float accel_unsprung_mps2;
    float current_cmd_A;
    float v_rel_true_mps;
} golden_row_t;

typedef struct golden_file {
    int32_t handle; /* semihosting handle (ARM) */
    void *file;     /* FILE * (host) */
} golden_file_t;

typedef struct golden_reader {
    golden_file_t in;
    golden_file_t exp;
    int has_exp;
    uint32_t faults; /* apply golden_faults() */
    golden_header_t in_header;
    golden_header_t exp_header;
    uint32_t next;   /* index of the next sample */
    uint32_t in_crc; /* running CRC-32 of the .in bytes read so far */
} golden_reader_t;

/* Open trace `name` (a path without extension; "-faults" suffix: see above). want_exp: also
 * open <name>.exp. Returns 0, or -1 cannot open .in, -2 bad .in header, -3 cannot open .exp,
 * -4 bad .exp header or sample count mismatch. */
int32_t golden_open(golden_reader_t *r, const char *name, int want_exp);

/* Read up to max samples (rows, and expected v if .exp is open). Returns the number read
 * (0 at the end), -1 on a short read. */
int32_t golden_read(golden_reader_t *r, golden_row_t *rows, float *v_expected, uint32_t max);

void golden_close(golden_reader_t *r);

/* CRC-32/ISO-HDLC continuation (start with 0). */
uint32_t golden_crc_update(uint32_t crc, const void *data, uint32_t len);

/* Running CRC over the parts of each output that the golden fixes: x[4], current_A, premise[3],
 * h[8], innovation, status, flags, gap_error_sd_mps. Start with crc = 0. */
uint32_t golden_output_crc(uint32_t crc, const mrobs_output_t *out);

/* Input of one row, all required channels flagged valid (the core rejects NaN/Inf/range). */
mrobs_input_t golden_input(const golden_row_t *row);

/* The injected faults of the "-faults" traces (applied to sample k of the base inputs). */
void golden_faults(uint32_t k, golden_row_t *row);

#ifdef __cplusplus
}
#endif

#endif
