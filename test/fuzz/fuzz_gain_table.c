/*
 * libFuzzer target `gain_table`: gain-table validation over arbitrary bytes.
 *
 * Input: a mode byte, then the blob.
 *   mode bit 0: the blob is XORed onto gains/default (byte i of the blob onto byte i of the
 *               table; a shorter blob leaves the rest, a longer one is cut), so that the search
 *               starts from a valid table and reaches every range rule; otherwise the blob is
 *               the table bytes as they are (any length);
 *   mode bit 1: the harness rewrites crc32 over the (exact-size) blob with its own bitwise
 *               CRC-32, so a mutation is judged by the range rules and not only by the CRC;
 *   mode bit 2: an exact-size blob also goes through the replay tool's --table loader (a file),
 *               with a one-row CSV (every wrong-size blob does).
 * A raw blob shorter or longer than sizeof(mrobs_gain_table_t) is a truncated/oversized
 * table: the core's API takes a whole struct, so such a blob is checked through the loader, which
 * must refuse it (exit 2, one line naming the file and the expected size).
 *
 * Contract checked:
 *   - mrobs_table_check on an exact-size heap copy (ASan catches any read outside the 264 bytes):
 *     the result is one of the documented codes; the header rules (schema, form, dimensions, CRC,
 *     non-finite floats) are re-derived here independently, in the documented order, and the
 *     code and byte offset must match exactly; RANGE names a field offset past the CRC'ed header;
 *   - a table the check accepts satisfies the documented ranges (firmware/core/README.md), read
 *     here in double precision, and keeps the core's promise: init succeeds, and 400 steps with
 *     extreme and arbitrary inputs give finite outputs, states in their bounds and never
 *     NUMERIC_FAULT ("impossible with a validated table", observer.h);
 *   - init and recheck agree with the check; a refused table leaves the observer INVALID;
 *   - the replay loader: exit 2 with one "mrobs-replay: error: FILE: ..." line for a wrong-size
 *     or refused table, naming the check's error and offset; a table the check accepts runs.
 */
#include "fuzz_replay_shim.h"

#include <math.h>

#include "fuzz_common.h"
#include "mrobs/observer.h"
#include "mrobs_gains_default.h"

#define TABLE_BYTES sizeof(mrobs_gain_table_t)
#define OFFSET_OF(f) ((uint32_t)offsetof(mrobs_gain_table_t, f))

static uint32_t rd_u32(const uint8_t *b, uint32_t off)
{
    uint32_t u;
    memcpy(&u, b + off, 4);
    return u;
}

/* Header rules re-derived from gain_table.h / observer.h: returns the code, *off the field. */
static int32_t ref_header_check(const uint8_t *b, uint32_t *off)
{
    *off = 0u;
    if (rd_u32(b, OFFSET_OF(schema_version)) != MROBS_GAIN_SCHEMA_VERSION) {
        *off = OFFSET_OF(schema_version);
        return MROBS_ERR_SCHEMA;
    }
    const uint32_t form = rd_u32(b, OFFSET_OF(form));
#ifdef MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z
    if (form != MROBS_FORM_DMVT_BLENDED && form != MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z) {
#else
    if (form != MROBS_FORM_DMVT_BLENDED) {
#endif
        *off = OFFSET_OF(form);
        return MROBS_ERR_FORM;
    }
    const uint32_t ns = rd_u32(b, OFFSET_OF(n_states));
    if (ns != 3u && ns != 4u) {
        *off = OFFSET_OF(n_states);
        return MROBS_ERR_DIMENSIONS;
    }
    if (rd_u32(b, OFFSET_OF(n_vertices)) != MROBS_N_VERTICES) {
        *off = OFFSET_OF(n_vertices);
        return MROBS_ERR_DIMENSIONS;
    }
    if (fuzz_crc32_ref(b, OFFSET_OF(crc32)) != rd_u32(b, OFFSET_OF(crc32))) {
        *off = OFFSET_OF(crc32);
        return MROBS_ERR_CRC;
    }
    for (uint32_t o = OFFSET_OF(Ts_s); o < OFFSET_OF(crc32); o += 4u) {
        if (!fuzz_finite_f32(fuzz_f32_from_bits(rd_u32(b, o)))) {
            *off = o;
            return MROBS_ERR_NONFINITE;
        }
    }
    return MROBS_OK;
}

/* The documented ranges of an accepted table (firmware/core/README.md, gain_table.h). */
static void require_documented_ranges(const mrobs_gain_table_t *t)
{
    const double imax = (double)t->current_max_A;
    FUZZ_REQUIRE(t->invalid_after_samples >= 1u, "invalid_after_samples 0 accepted");
    FUZZ_REQUIRE(t->sprung_fill_max_samples >= t->invalid_after_samples && t->sprung_fill_max_samples <= 1000000u,
                 "sprung_fill_max_samples %u accepted (invalid_after %u)", (unsigned)t->sprung_fill_max_samples,
                 (unsigned)t->invalid_after_samples);
    /* the README's limits as binary32 literals (the table's own precision) */
    FUZZ_REQUIRE(t->Ts_s >= 1e-5f && t->Ts_s <= 0.1f, "Ts %a accepted", (double)t->Ts_s);
    FUZZ_REQUIRE(t->m_s_kg >= 1.0f && t->m_s_kg <= 1e4f, "m_s %a accepted", (double)t->m_s_kg);
    FUZZ_REQUIRE(t->k_s_N_per_m >= 0.0f && t->k0_N_per_m >= 0.0f && t->c0a_Ns_per_m >= 0.0f &&
                     t->alpha_a_N_per_m >= 0.0f && t->A >= 0.0f,
                 "negative stiffness/damping/alpha/A accepted");
    FUZZ_REQUIRE(t->current_max_A > 0.0f && t->current_max_A <= 100.0f, "current_max %a accepted", imax);
    /* c0(i), alpha(i) >= 0 over [0, i_max]: in exact arithmetic up to one float rounding */
    FUZZ_REQUIRE((double)t->c0a_Ns_per_m + (double)t->c0b_Ns_per_mA * imax >=
                     -1e-6 * fabs((double)t->c0b_Ns_per_mA * imax),
                 "c0(i_max) < 0 accepted: c0a %a c0b %a", (double)t->c0a_Ns_per_m, (double)t->c0b_Ns_per_mA);
    FUZZ_REQUIRE((double)t->alpha_a_N_per_m + (double)t->alpha_b_N_per_mA * imax >=
                     -1e-6 * fabs((double)t->alpha_b_N_per_mA * imax),
                 "alpha(i_max) < 0 accepted");
    FUZZ_REQUIRE(fabs((double)t->beta_per_m2) <= (double)t->gamma_per_m2, "gamma %a < |beta| %a accepted",
                 (double)t->gamma_per_m2, (double)t->beta_per_m2);
    FUZZ_REQUIRE(t->current_lag > 0.0f && t->current_lag <= 1.0f, "current_lag %a accepted",
                 (double)t->current_lag);
    FUZZ_REQUIRE(t->accel_limit_mps2 > 0.0f, "accel_limit %a accepted", (double)t->accel_limit_mps2);
    for (unsigned j = 0; j < MROBS_N_PREMISES; ++j) {
        FUZZ_REQUIRE(t->premise_max[j] > t->premise_min[j], "empty premise range %u accepted", j);
    }
    for (unsigned s = 0; s < MROBS_MAX_STATES; ++s) {
        if (s < t->n_states) {
            FUZZ_REQUIRE(
                t->state_min[s] <= 0.0f && t->state_max[s] >= 0.0f && t->state_max[s] > t->state_min[s],
                "state box %u [%a, %a] accepted", s, (double)t->state_min[s], (double)t->state_max[s]);
        } else {
            FUZZ_REQUIRE(fuzz_bits_of_f32(t->state_min[s]) << 1 == 0u &&
                             fuzz_bits_of_f32(t->state_max[s]) << 1 == 0u,
                         "unused state row %u not zero", s);
            for (unsigned j = 0; j < MROBS_N_VERTICES; ++j) {
                FUZZ_REQUIRE(fuzz_bits_of_f32(t->gain[j][s]) << 1 == 0u, "unused gain column %u not zero", s);
            }
        }
    }
}

/* The core's promise for an accepted table: any input, finite outputs, never NUMERIC_FAULT. */
static void run_steps(const mrobs_gain_table_t *t, const uint8_t *seed, size_t seed_len)
{
    mrobs_observer_t obs;
    FUZZ_REQUIRE(mrobs_observer_init(&obs, t) == MROBS_OK, "init refused a table the check accepted");
    const float lim = t->accel_limit_mps2, imax = t->current_max_A;
    /* extremes first (full-scale alternating accelerations drive the states to their bounds),
     * then the blob's own bytes as inputs */
    for (uint32_t k = 0; k < 400u; ++k) {
        mrobs_input_t in;
        mrobs_output_t o;
        const float sgn = ((k / 7u) % 2u == 0u) ? 1.0f : -1.0f;
        if (k < 200u || seed_len < 8u) {
            in.accel_sprung_mps2 = sgn * lim;
            in.accel_unsprung_mps2 = ((k % 3u) == 0u) ? -sgn * lim : 0.0f;
            in.current_cmd_A = ((k / 13u) % 2u == 0u) ? imax : 0.0f;
            in.current_meas_A = 0.0f;
            in.valid_flags = MROBS_IN_REQUIRED;
        } else {
            const size_t o8 = ((size_t)k * 8u) % (seed_len - 7u);
            in.accel_sprung_mps2 = (float)(int16_t)(seed[o8] | (seed[o8 + 1] << 8)) * lim / 32767.0f;
            in.accel_unsprung_mps2 = (float)(int16_t)(seed[o8 + 2] | (seed[o8 + 3] << 8)) * lim / 32767.0f;
            in.current_cmd_A = (float)(seed[o8 + 4]) * imax / 255.0f;
            in.current_meas_A = (float)(int8_t)seed[o8 + 5] * imax / 64.0f;
            in.valid_flags = MROBS_IN_REQUIRED | ((seed[o8 + 6] & 1u) ? MROBS_IN_MEAS_OK : 0u);
        }
        const uint32_t st = mrobs_observer_step(&obs, &in, &o);
        FUZZ_REQUIRE(st <= MROBS_STATUS_INVALID, "status %u", (unsigned)st);
        FUZZ_REQUIRE((o.flags & MROBS_F_NUMERIC_FAULT) == 0u,
                     "NUMERIC_FAULT at step %u with a table the check accepted (flags 0x%x)", (unsigned)k,
                     o.flags);
        FUZZ_REQUIRE(fuzz_finite_f32(o.v_rel_mps) && fuzz_finite_f32(o.innovation_mps2) &&
                         fuzz_finite_f32(o.current_A),
                     "non-finite output at step %u", (unsigned)k);
        for (unsigned s = 0; s < MROBS_MAX_STATES; ++s) {
            FUZZ_REQUIRE(fuzz_finite_f32(o.x[s]) && o.x[s] >= t->state_min[s] && o.x[s] <= t->state_max[s],
                         "x[%u] = %a at step %u", s, (double)o.x[s], (unsigned)k);
        }
        for (unsigned j = 0; j < MROBS_N_VERTICES; ++j) {
            FUZZ_REQUIRE(fuzz_finite_f32(o.h[j]), "h[%u] non-finite at step %u", j, (unsigned)k);
        }
        for (unsigned j = 0; j < MROBS_N_PREMISES; ++j) {
            FUZZ_REQUIRE(fuzz_finite_f32(o.premise[j]), "premise[%u] non-finite at step %u", j, (unsigned)k);
        }
    }
}

static void check_loader(const uint8_t *blob, size_t n, int32_t want_err, uint32_t want_off)
{
    static const char csv[] = "t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A\n0,0.5,-0.25,0.1\n";
    shim_result_t res;
    char table_path[512];
    shim_path(table_path, sizeof table_path, "table.bin");
    shim_run((const uint8_t *)csv, sizeof csv - 1u, blob, n, 0, &res);
    FUZZ_REQUIRE(!res.tmp_left, "loader left %s.tmp", res.out_path);
    if (n != TABLE_BYTES) {
        char want[700];
        snprintf(want, sizeof want, "mrobs-replay: error: %s: not a %u-byte gain table\n", table_path,
                 (unsigned)TABLE_BYTES);
        FUZZ_REQUIRE(res.rc == 2 && res.out == NULL, "a %zu-byte table was loaded (rc %d)", n, res.rc);
        FUZZ_REQUIRE(strcmp(shim_err, want) == 0, "loader message for a %zu-byte table: '%s'", n, shim_err);
    } else if (want_err != MROBS_OK) {
        char want[700];
        snprintf(want, sizeof want, "mrobs-replay: error: %s: gain table refused: %s at byte offset %u\n",
                 table_path, mrobs_error_name(want_err), (unsigned)want_off);
        FUZZ_REQUIRE(res.rc == 2 && res.out == NULL, "a refused table ran (rc %d)", res.rc);
        FUZZ_REQUIRE(strcmp(shim_err, want) == 0, "loader message '%s', want '%s'", shim_err, want);
    } else {
        FUZZ_REQUIRE(res.rc == 0 && res.out != NULL, "an accepted table did not run (rc %d): %s", res.rc,
                     shim_err);
        FUZZ_REQUIRE(strncmp(res.out, "t_s,v_rel_est_mps,status\n0,", 27) == 0, "output '%.60s'", res.out);
        FUZZ_REQUIRE(shim_err_one_line(), "summary '%s'", shim_err);
    }
    free(res.out);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1u) {
        return 0;
    }
    const uint8_t mode = data[0];
    /* XOR mode: always a whole table (the blob zero-padded or cut), so these inputs stay
     * meaningful when the table layout grows; raw mode: exactly the bytes given */
    const size_t n = (mode & 1u) ? TABLE_BYTES : size - 1u;
    uint8_t *blob = malloc(n > 0u ? n : 1u); /* exactly n bytes: ASan sees any overread */
    if (blob == NULL) {
        abort();
    }
    for (size_t i = 0; i < n; ++i) {
        const uint8_t in = (1u + i < size) ? data[1 + i] : 0u;
        blob[i] = (mode & 1u) ? (uint8_t)(((const uint8_t *)&mrobs_gains_default)[i] ^ in) : in;
    }
    int32_t err = MROBS_OK;
    uint32_t off = 0u;
    if (n == TABLE_BYTES) {
        if (mode & 2u) {
            const uint32_t crc = fuzz_crc32_ref(blob, OFFSET_OF(crc32));
            memcpy(blob + OFFSET_OF(crc32), &crc, 4);
        }
        const mrobs_gain_table_t *t = (const mrobs_gain_table_t *)blob;
        uint32_t ref_off;
        const int32_t ref = ref_header_check(blob, &ref_off);
        off = 0xFFFFFFFFu;
        err = mrobs_table_check(t, &off);
        FUZZ_REQUIRE(err <= 0 && err >= MROBS_ERR_RANGE && err != MROBS_ERR_NULL, "check returned %d",
                     (int)err);
        if (ref != MROBS_OK) {
            FUZZ_REQUIRE(err == ref && off == ref_off, "check %s at %u, the rules say %s at %u",
                         mrobs_error_name(err), (unsigned)off, mrobs_error_name(ref), (unsigned)ref_off);
        } else {
            FUZZ_REQUIRE(err == MROBS_OK || err == MROBS_ERR_RANGE, "check %s, the header rules pass",
                         mrobs_error_name(err));
        }
        if (err == MROBS_ERR_RANGE) {
            /* a field after the dimensions (the uint32 counts and every float), never the CRC */
            FUZZ_REQUIRE(off >= OFFSET_OF(invalid_after_samples) && off < OFFSET_OF(crc32) && off % 4u == 0u,
                         "RANGE at offset %u", (unsigned)off);
        }
        if (err == MROBS_OK) {
            FUZZ_REQUIRE(off == 0u, "OK with offset %u", (unsigned)off);
            require_documented_ranges(t);
            run_steps(t, data + 1, size - 1u);
        } else {
            mrobs_observer_t obs;
            mrobs_output_t o;
            mrobs_input_t in = {0.0f, 0.0f, 0.0f, 0.0f, MROBS_IN_REQUIRED};
            FUZZ_REQUIRE(mrobs_observer_init(&obs, t) == err, "init and check disagree");
            FUZZ_REQUIRE(mrobs_observer_step(&obs, &in, &o) == MROBS_STATUS_INVALID && o.v_rel_mps == 0.0f,
                         "refused table: step not INVALID");
            FUZZ_REQUIRE(mrobs_observer_recheck(&obs) == MROBS_ERR_NULL, "recheck of an unusable observer");
        }
        if (mode & 4u) {
            check_loader(blob, n, err, off);
        }
    } else {
        /* truncated / oversized: only the loader sees it (the core's API takes a whole struct) */
        check_loader(blob, n, MROBS_OK, 0u);
    }
    free(blob);
    return 0;
}
