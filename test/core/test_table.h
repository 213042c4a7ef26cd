/* Gain tables built in C for the core's unit tests (independent of tools/synth). */
#ifndef MROBS_TEST_TABLE_H
#define MROBS_TEST_TABLE_H

#include <stdint.h>

#include "mrobs/gain_table.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Fill *t with a valid table for the quarter car of shared/notes/observer-maths.md (m_s 400 kg,
 * k_s 30 kN/m, c0a 1000, c0b 1500, k0 500, alpha_a 200, alpha_b 700, A 150, gamma = beta = 75,
 * eta 100 1/s), Ts 1 ms, current 0..1 A, and per-vertex steady-state Kalman gains of the
 * linearised step (discrete Riccati iteration in double), then seal it (CRC). n_states 3 or 4. */
void test_table_make(mrobs_gain_table_t *t, uint32_t n_states);

/* Recompute t->crc32 after editing a field. */
void test_table_seal(mrobs_gain_table_t *t);

#ifdef __cplusplus
}
#endif

#endif
