#include "test_gain_table.h"

#include <stddef.h>
#include <string.h>

#include "mrobs/observer.h"

void test_gain_table_seal(mrobs_gain_table_t *t)
{
    t->crc32 = mrobs_crc32(t, (uint32_t)offsetof(mrobs_gain_table_t, crc32));
}

void test_gain_table_make(mrobs_gain_table_t *t)
{
    memset(t, 0, sizeof(*t));
    t->schema_version = MROBS_GAIN_SCHEMA_VERSION;
    t->form = MROBS_FORM_DMVT_BLENDED;
    t->n_states = 3u;
    t->n_vertices = MROBS_N_VERTICES;
    t->invalid_after_samples = 20u;
    t->sprung_fill_max_samples = 20u;
    t->Ts_s = 0.001f;
    t->m_s_kg = 400.0f;
    t->k_s_N_per_m = 30000.0f;
    t->c0a_Ns_per_m = 1000.0f;
    t->c0b_Ns_per_mA = 1500.0f;
    t->k0_N_per_m = 500.0f;
    t->alpha_a_N_per_m = 200.0f;
    t->alpha_b_N_per_mA = 700.0f;
    t->A = 150.0f;
    t->beta_per_m2 = 75.0f;
    t->gamma_per_m2 = 75.0f;
    t->current_lag = 0.0951626f; /* 1 - exp(-100 s^-1 * 1 ms) */
    t->current_max_A = 2.5f;
    t->accel_limit_mps2 = 320.0f;
    t->premise_min[0] = 0.0f;
    t->premise_max[0] = 2.5f;
    t->premise_min[1] = -150.0f;
    t->premise_max[1] = 150.0f;
    t->premise_min[2] = -2000.0f;
    t->premise_max[2] = -1.0f;
    t->state_min[0] = -0.2f;
    t->state_max[0] = 0.2f;
    t->state_min[1] = -3.0f;
    t->state_max[1] = 3.0f;
    t->state_min[2] = -1.0f;
    t->state_max[2] = 1.0f;
    for (unsigned j = 0; j < MROBS_N_VERTICES; ++j) {
        t->gain[j][0] = 1.0e-6f;
        t->gain[j][1] = 1.0e-3f;
        t->gain[j][2] = 0.0f;
    }
    test_gain_table_seal(t);
}
