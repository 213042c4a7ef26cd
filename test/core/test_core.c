/* Unit tests of the observer core: API contract, bad tables, bad samples, status transitions,
 * bounds, random bit patterns, and the prediction against closed-form solutions.
 * Usage: mrobs_test_core <group>   (groups: api tables samples status bounds fuzz prediction bias)
 */
#include <math.h>
#include <stdio.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "mrobs/observer.h"
#include "test_table.h"

int g_failures = 0;
int g_checks = 0;

#define WORDS ((uint32_t)(sizeof(mrobs_gain_table_t) / 4u))
#define CRC_OFF ((uint32_t)offsetof(mrobs_gain_table_t, crc32))

static int finite_f(float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    return (u & 0x7F800000u) != 0x7F800000u;
}

static uint32_t bits_of(float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    return u;
}

static float float_of(uint32_t u)
{
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static mrobs_input_t clean(float as, float au, float u)
{
    mrobs_input_t in;
    memset(&in, 0, sizeof in);
    in.accel_sprung_mps2 = as;
    in.accel_unsprung_mps2 = au;
    in.current_cmd_A = u;
    in.current_meas_A = 0.0f;
    in.valid_flags = MROBS_IN_REQUIRED;
    return in;
}

/* A smooth, plausible drive: sprung/unsprung accelerations of a few m/s^2. */
static mrobs_input_t drive(uint32_t k)
{
    const double t = 1e-3 * (double)k;
    const float as = (float)(1.5 * sin(2.0 * 3.14159265358979 * 2.0 * t));
    const float au = (float)(6.0 * sin(2.0 * 3.14159265358979 * 2.0 * t + 0.7) +
                             2.0 * sin(2.0 * 3.14159265358979 * 11.0 * t));
    return clean(as, au, (k > 3000u) ? 0.5f : 0.0f);
}

static void set_word(mrobs_gain_table_t *t, uint32_t off, uint32_t w)
{
    memcpy((uint8_t *)t + off, &w, 4);
}

static uint32_t get_word(const mrobs_gain_table_t *t, uint32_t off)
{
    uint32_t w;
    memcpy(&w, (const uint8_t *)t + off, 4);
    return w;
}

static void set_float(mrobs_gain_table_t *t, uint32_t off, float f)
{
    memcpy((uint8_t *)t + off, &f, 4);
}

static void check_out_sane(const mrobs_gain_table_t *t, const mrobs_output_t *o, const char *ctx)
{
    uint32_t s, j;
    float hsum = 0.0f;
    CHECK(finite_f(o->v_rel_mps), "%s: v not finite", ctx);
    CHECK(o->status <= MROBS_STATUS_INVALID, "%s: status %u", ctx, (unsigned)o->status);
    for (s = 0; s < MROBS_MAX_STATES; ++s) {
        CHECK(finite_f(o->x[s]), "%s: x[%u] not finite", ctx, (unsigned)s);
        CHECK(o->x[s] >= t->state_min[s] && o->x[s] <= t->state_max[s], "%s: x[%u]=%g outside",
              ctx, (unsigned)s, (double)o->x[s]);
    }
    CHECK(finite_f(o->current_A) && o->current_A >= 0.0f && o->current_A <= t->current_max_A,
          "%s: current %g", ctx, (double)o->current_A);
    CHECK(finite_f(o->innovation_mps2), "%s: innovation", ctx);
    if (o->status != MROBS_STATUS_INVALID) {
        for (j = 0; j < MROBS_N_PREMISES; ++j) {
            CHECK(o->premise[j] >= t->premise_min[j] && o->premise[j] <= t->premise_max[j],
                  "%s: premise %u = %g outside", ctx, (unsigned)j, (double)o->premise[j]);
        }
        for (j = 0; j < MROBS_N_VERTICES; ++j) {
            CHECK(o->h[j] >= 0.0f && o->h[j] <= 1.0f, "%s: h[%u]=%g", ctx, (unsigned)j,
                  (double)o->h[j]);
            hsum += o->h[j];
        }
        CHECK(fabsf(hsum - 1.0f) <= 1e-5f, "%s: sum h = %.9g", ctx, (double)hsum);
        CHECK(bits_of(o->v_rel_mps) == bits_of(o->x[MROBS_X_V]), "%s: v != x[V]", ctx);
    } else {
        CHECK(bits_of(o->v_rel_mps) == 0u, "%s: INVALID with v != 0", ctx);
    }
}

/* ---------------------------------------------------------------------------------- api */
static void test_api(void)
{
    static const char check_str[] = "123456789";
    mrobs_gain_table_t t;
    mrobs_observer_t obs;
    mrobs_output_t out;
    mrobs_input_t in = clean(0.1f, 0.2f, 0.0f);
    uint32_t off = 99u;

    /* CRC-32/ISO-HDLC published check value */
    CHECK(mrobs_crc32(check_str, 9u) == 0xCBF43926u, "crc %08x", (unsigned)mrobs_crc32(check_str, 9u));
    CHECK(mrobs_crc32(NULL, 0u) == 0u, "crc of nothing");
    CHECK(mrobs_crc32(check_str, 0u) == 0u, "crc of nothing");

    /* layout: 100 32-bit words (schema 3), no padding, crc last */
    CHECK(sizeof(mrobs_gain_table_t) == 100u * 4u, "table size %u", (unsigned)sizeof(mrobs_gain_table_t));
    CHECK(CRC_OFF == sizeof(mrobs_gain_table_t) - 4u, "crc offset");
    CHECK(sizeof(mrobs_observer_t) <= 1024u, "state %u B > 1 KiB", (unsigned)sizeof(mrobs_observer_t));
    test_printf("sizeof(mrobs_observer_t) = %u B, sizeof(mrobs_gain_table_t) = %u B\n",
           (unsigned)sizeof(mrobs_observer_t), (unsigned)sizeof(mrobs_gain_table_t));

    test_table_make(&t, 3u);
    CHECK(mrobs_table_check(&t, &off) == MROBS_OK && off == 0u, "valid 3-state table refused");
    CHECK(mrobs_table_check(NULL, &off) == MROBS_ERR_NULL, "NULL table");
    CHECK(mrobs_observer_init(NULL, &t) == MROBS_ERR_NULL, "NULL obs");
    CHECK(mrobs_observer_init(&obs, NULL) == MROBS_ERR_NULL, "NULL table init");
    memset(&out, 0x7F, sizeof out);
    CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_INVALID, "step after failed init");
    CHECK(out.status == MROBS_STATUS_INVALID && bits_of(out.v_rel_mps) == 0u && out.x[0] == 0.0f,
          "INVALID outputs zeroed");
    CHECK(mrobs_observer_step(NULL, &in, &out) == MROBS_STATUS_INVALID, "NULL obs step");
    CHECK(mrobs_observer_step(NULL, NULL, NULL) == MROBS_STATUS_INVALID, "all NULL step");
    CHECK(mrobs_observer_health(NULL) == NULL, "health NULL");

    CHECK(mrobs_observer_init(&obs, &t) == MROBS_OK, "init");
    CHECK(mrobs_observer_step(&obs, NULL, &out) == MROBS_STATUS_INVALID, "NULL input");
    /* clean samples right after init: DEGRADED only because of the warm-up */
    CHECK(mrobs_observer_step(&obs, &in, NULL) == MROBS_STATUS_DEGRADED, "out may be NULL");
    CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_DEGRADED && out.status == 1u, "warm-up step");
    CHECK(out.flags == (MROBS_F_WARMUP | MROBS_F_ACQUIRING), "flags %x", (unsigned)out.flags);
    CHECK(mrobs_observer_health(&obs)->samples == 2u, "samples counted (NULL input not a sample)");
    CHECK(out.samples_since_init == 2u, "since init");
    CHECK(mrobs_observer_recheck(&obs) == MROBS_OK, "recheck ok");
    CHECK(mrobs_observer_recheck(NULL) == MROBS_ERR_NULL, "recheck NULL");

    test_table_make(&t, 4u);
    CHECK(mrobs_observer_init(&obs, &t) == MROBS_OK, "init 4-state");
    CHECK(strcmp(mrobs_error_name(MROBS_ERR_CRC), "MROBS_ERR_CRC") == 0, "names");
    CHECK(strcmp(mrobs_error_name(12345), "unknown") == 0, "unknown name");

    /* same inputs, same bits: two observers and a re-init */
    {
        mrobs_observer_t a, b;
        mrobs_output_t oa, ob;
        uint32_t k, same = 1u;
        (void)mrobs_observer_init(&a, &t);
        (void)mrobs_observer_init(&b, &t);
        for (k = 0; k < 5000u; ++k) {
            mrobs_input_t d = drive(k);
            (void)mrobs_observer_step(&a, &d, &oa);
            (void)mrobs_observer_step(&b, &d, &ob);
            same &= (uint32_t)(memcmp(&oa, &ob, sizeof oa) == 0);
        }
        (void)mrobs_observer_init(&a, &t);
        (void)mrobs_observer_init(&b, &t);
        for (k = 0; k < 100u; ++k) {
            mrobs_input_t d = drive(k);
            (void)mrobs_observer_step(&a, &d, &oa);
        }
        (void)mrobs_observer_init(&a, &t); /* init discards all history */
        for (k = 0; k < 100u; ++k) {
            mrobs_input_t d = drive(k);
            (void)mrobs_observer_step(&a, &d, &oa);
            (void)mrobs_observer_step(&b, &d, &ob);
            same &= (uint32_t)(memcmp(&oa, &ob, sizeof oa) == 0);
        }
        CHECK(same == 1u, "determinism / re-init");
    }
}

/* ------------------------------------------------------------------------------- tables */
static void expect(const mrobs_gain_table_t *t, int32_t err, uint32_t off, const char *what)
{
    uint32_t got_off = 12345u;
    const int32_t got = mrobs_table_check(t, &got_off);
    mrobs_observer_t obs;
    mrobs_output_t out;
    mrobs_input_t in = clean(0.0f, 0.0f, 0.0f);
    CHECK(got == err && got_off == off, "%s: got %s @%u, want %s @%u", what, mrobs_error_name(got),
          (unsigned)got_off, mrobs_error_name(err), (unsigned)off);
    if (err != MROBS_OK) {
        CHECK(mrobs_observer_init(&obs, t) == err, "%s: init accepted a bad table", what);
        CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_INVALID, "%s: observer ran", what);
    }
}

#define FOFF(f) ((uint32_t)offsetof(mrobs_gain_table_t, f))

static void range_case(const mrobs_gain_table_t *good, uint32_t off, float value, const char *what)
{
    mrobs_gain_table_t t = *good;
    set_float(&t, off, value);
    test_table_seal(&t);
    expect(&t, MROBS_ERR_RANGE, off, what);
}

static void test_tables(void)
{
    static const uint32_t flip_bits[] = {0u, 1u, 7u, 15u, 22u, 23u, 30u, 31u};
    mrobs_gain_table_t good, t;
    uint32_t w, b, ns;

    for (ns = 3u; ns <= 4u; ++ns) {
        test_table_make(&good, ns);
        expect(&good, MROBS_OK, 0u, "good");

        /* any single bit flip is refused; the header words with their own code first */
        for (w = 0; w < WORDS; ++w) {
            for (b = 0; b < sizeof flip_bits / sizeof flip_bits[0]; ++b) {
                int32_t want = MROBS_ERR_CRC;
                uint32_t want_off = CRC_OFF;
                t = good;
                set_word(&t, 4u * w, get_word(&t, 4u * w) ^ (1u << flip_bits[b]));
                if (w == 0u) {
                    want = MROBS_ERR_SCHEMA;
                    want_off = 0u;
                } else if (w == 1u) {
                    want = MROBS_ERR_FORM;
                    want_off = 4u;
                } else if (w == 2u && t.n_states != 3u && t.n_states != 4u) {
                    want = MROBS_ERR_DIMENSIONS;
                    want_off = 8u;
                } else if (w == 3u) {
                    want = MROBS_ERR_DIMENSIONS;
                    want_off = 12u;
                }
                expect(&t, want, want_off, "bit flip");
            }
        }
        /* a legitimately edited and resealed table is accepted (the reseal path works) */
        t = good;
        t.gain[5][1] *= 1.01f;
        test_table_seal(&t);
        expect(&t, MROBS_OK, 0u, "resealed edit");

        /* NaN / Inf in every float field, resealed so that only the finiteness check sees it */
        for (w = FOFF(Ts_s) / 4u; w < WORDS - 1u; ++w) {
            static const uint32_t bad[] = {0x7FC00000u, 0x7F800001u, 0x7F800000u, 0xFF800000u};
            for (b = 0; b < 4u; ++b) {
                t = good;
                set_word(&t, 4u * w, bad[b]);
                test_table_seal(&t);
                expect(&t, MROBS_ERR_NONFINITE, 4u * w, "non-finite entry");
            }
        }

        /* dimensions and versions (resealed: the code, not the CRC, must refuse them) */
        t = good;
        t.n_states = 2u;
        test_table_seal(&t);
        expect(&t, MROBS_ERR_DIMENSIONS, FOFF(n_states), "n_states 2");
        t = good;
        t.n_vertices = 4u;
        test_table_seal(&t);
        expect(&t, MROBS_ERR_DIMENSIONS, FOFF(n_vertices), "n_vertices 4");
        t = good;
        t.schema_version = 1u; /* schema 1 had no acquisition phase: its layout is refused */
        test_table_seal(&t);
        expect(&t, MROBS_ERR_SCHEMA, FOFF(schema_version), "schema 1");
        t = good;
        t.form = 3u;
        test_table_seal(&t);
        expect(&t, MROBS_ERR_FORM, FOFF(form), "form 3");
        t = good;
        t.acq_samples = 1000001u;
        test_table_seal(&t);
        expect(&t, MROBS_ERR_RANGE, FOFF(acq_samples), "acq_samples > 1e6");
        t = good;
        t.acq_samples = 0u;
        t.gain_acq[3][1] = 1e-3f; /* a stray acquisition gain with the phase off */
        test_table_seal(&t);
        expect(&t, MROBS_ERR_RANGE, FOFF(gain_acq) + 4u * (3u * MROBS_MAX_STATES + 1u), "gain_acq without phase");
        t = good;
        t.invalid_after_samples = 0u;
        test_table_seal(&t);
        expect(&t, MROBS_ERR_RANGE, FOFF(invalid_after_samples), "invalid_after 0");
        t = good;
        t.sprung_fill_max_samples = t.invalid_after_samples - 1u; /* shorter than the hard limit */
        test_table_seal(&t);
        expect(&t, MROBS_ERR_RANGE, FOFF(sprung_fill_max_samples), "sprung_fill < invalid_after");
        t = good;
        t.sprung_fill_max_samples = 1000001u;
        test_table_seal(&t);
        expect(&t, MROBS_ERR_RANGE, FOFF(sprung_fill_max_samples), "sprung_fill > 1e6");

        /* sane ranges */
        range_case(&good, FOFF(Ts_s), 0.0f, "Ts 0");
        range_case(&good, FOFF(Ts_s), -1e-3f, "Ts < 0");
        range_case(&good, FOFF(Ts_s), 1.0f, "Ts 1 s");
        range_case(&good, FOFF(m_s_kg), 0.0f, "m_s 0");
        range_case(&good, FOFF(k_s_N_per_m), -1.0f, "k_s < 0");
        range_case(&good, FOFF(k0_N_per_m), -1.0f, "k0 < 0");
        range_case(&good, FOFF(c0a_Ns_per_m), -1.0f, "c0a < 0");
        range_case(&good, FOFF(c0b_Ns_per_mA), -2000.0f, "c0(i_max) < 0");
        range_case(&good, FOFF(alpha_a_N_per_m), -1.0f, "alpha_a < 0");
        range_case(&good, FOFF(alpha_b_N_per_mA), -300.0f, "alpha(i_max) < 0");
        range_case(&good, FOFF(A), -1.0f, "A < 0");
        range_case(&good, FOFF(A), 1e10f, "A huge");
        range_case(&good, FOFF(gamma_per_m2), 1e13f, "gamma huge");
        range_case(&good, FOFF(beta_per_m2), 80.0f, "beta > gamma");
        range_case(&good, FOFF(beta_per_m2), -80.0f, "beta < -gamma");
        range_case(&good, FOFF(current_lag), 0.0f, "lag 0");
        range_case(&good, FOFF(current_lag), 1.5f, "lag > 1");
        range_case(&good, FOFF(current_max_A), 0.0f, "current max 0");
        range_case(&good, FOFF(accel_limit_mps2), 0.0f, "accel limit 0");
        range_case(&good, FOFF(premise_max) + 4u, good.premise_min[1], "premise range empty");
        range_case(&good, FOFF(premise_max) + 8u, -1e31f, "premise huge");
        range_case(&good, FOFF(state_min) + 4u, 0.5f, "state_min > 0");
        range_case(&good, FOFF(state_max) + 8u, -0.1f, "state_max < 0");
        range_case(&good, FOFF(state_max), 1e7f, "state bound huge");
        range_case(&good, FOFF(gain) + 4u * (3u * 4u + 1u), 2e9f, "gain huge");
        if (ns == 3u) {
            range_case(&good, FOFF(state_max) + 12u, 1.0f, "unused state row");
            range_case(&good, FOFF(gain) + 4u * (6u * 4u + 3u), 0.5f, "unused gain column");
        }
        /* boundary values that are legal */
        t = good;
        t.beta_per_m2 = -t.gamma_per_m2;
        t.current_lag = 1.0f;
        test_table_seal(&t);
        expect(&t, MROBS_OK, 0u, "legal boundary values");
    }

    /* the observer keeps the table by pointer: a later corruption is found by recheck */
    {
        mrobs_observer_t obs;
        mrobs_output_t out;
        mrobs_input_t in = clean(0.1f, 0.0f, 0.0f);
        test_table_make(&t, 3u);
        CHECK(mrobs_observer_init(&obs, &t) == MROBS_OK, "init");
        t.gain[2][1] = 5.0f; /* flash corruption: CRC no longer matches */
        CHECK(mrobs_observer_recheck(&obs) == MROBS_ERR_CRC, "recheck finds corruption");
        CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_INVALID, "stops running");
    }
}

/* ------------------------------------------------------------------------------ samples */
static void warm(mrobs_observer_t *obs, uint32_t n)
{
    uint32_t k;
    mrobs_output_t out;
    for (k = 0; k < n; ++k) {
        mrobs_input_t d = drive(k);
        (void)mrobs_observer_step(obs, &d, &out);
    }
}

static void test_samples(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t obs;
    mrobs_output_t out;
    mrobs_input_t in;
    uint32_t ch, kind, k;
    const float bad_values[] = {float_of(0x7FC00000u), float_of(0x7F800000u),
                                float_of(0xFF800000u), 100.5f, -1e30f, 0.0f /* flag off */};
    test_table_make(&t, 3u);

    for (ch = 0; ch < 3u; ++ch) {
        for (kind = 0; kind < sizeof bad_values / sizeof bad_values[0]; ++kind) {
            const mrobs_health_t *hl;
            uint32_t before[4];
            char ctx[64];
            if (ch == 2u && (kind == 3u || kind == 4u)) {
                continue; /* a finite command is clamped, not rejected: tested below */
            }
            (void)mrobs_observer_init(&obs, &t);
            warm(&obs, obs.warmup_samples + 500u);
            hl = mrobs_observer_health(&obs);
            before[0] = hl->rejected_sprung;
            before[1] = hl->rejected_unsprung;
            before[2] = hl->rejected_cmd;
            in = drive(obs.warmup_samples + 500u);
            if (kind == 5u) {
                in.valid_flags &= ~(1u << ch);
            } else if (ch == 0u) {
                in.accel_sprung_mps2 = bad_values[kind];
            } else if (ch == 1u) {
                in.accel_unsprung_mps2 = bad_values[kind];
            } else {
                in.current_cmd_A = bad_values[kind];
            }
            snprintf(ctx, sizeof ctx, "channel %u kind %u", (unsigned)ch, (unsigned)kind);
            before[3] = hl->degraded_samples;
            CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_DEGRADED, "%s: not DEGRADED", ctx);
            CHECK((out.flags & (1u << ch)) != 0u, "%s: flag %x", ctx, (unsigned)out.flags);
            CHECK(hl->rejected_sprung == before[0] + (ch == 0u), "%s: sprung counter", ctx);
            CHECK(hl->rejected_unsprung == before[1] + (ch == 1u), "%s: unsprung counter", ctx);
            CHECK(hl->rejected_cmd == before[2] + (ch == 2u), "%s: cmd counter", ctx);
            CHECK(hl->consecutive_rejected == 1u, "%s: consecutive", ctx);
            check_out_sane(&t, &out, ctx);
            in = drive(obs.warmup_samples + 501u);
            CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_VALID, "%s: no recovery", ctx);
            CHECK(hl->consecutive_rejected == 0u && hl->degraded_samples == before[3] + 1u, "%s: counters", ctx);
        }
    }

    /* Gap fill (gain_table.h clarifications), recomputed here with the same float operations:
     * accel_sprung rejected -> no correction, the prediction integrates the model's sprung
     * acceleration at the previous estimate plus the residual of the last trusted sprung sample,
     * minus the FRESH unsprung sample; accel_unsprung rejected -> the fresh sprung sample minus the
     * last trusted unsprung one. Checked over a 20-sample gap of each channel (bit-exact). */
    {
        uint32_t ch;
        for (ch = 0u; ch < 2u; ++ch) {
            uint32_t k;
            float res_hold, au_hold;
            (void)mrobs_observer_init(&obs, &t);
            warm(&obs, 2500u);
            res_hold = obs.sprung_residual_hold_mps2;
            au_hold = obs.unsprung_hold_mps2;
            {
                const mrobs_input_t last = drive(2499u);
                CHECK(bits_of(au_hold) == bits_of(last.accel_unsprung_mps2), "unsprung hold = last trusted sample");
            }
            for (k = 2500u; k < 2520u; ++k) {
                const float x1 = obs.x[MROBS_X_X1], v = obs.x[MROBS_X_V], z = obs.x[MROBS_X_Z],
                            b = obs.x[MROBS_X_B], am_prev = obs.am_prev_mps2;
                const float half = 0.5f * t.Ts_s;
                float i_k, c0, alpha, y_prev, am, v_exp, x1_exp;
                in = drive(k);
                if (ch == 0u) {
                    in.accel_sprung_mps2 = float_of(0x7FC00000u);
                } else {
                    in.accel_unsprung_mps2 = float_of(0x7F800000u);
                }
                (void)mrobs_observer_step(&obs, &in, &out);
                i_k = out.current_A;
                c0 = t.c0a_Ns_per_m + t.c0b_Ns_per_mA * i_k;
                alpha = t.alpha_a_N_per_m + t.alpha_b_N_per_mA * i_k;
                y_prev = -((t.k_s_N_per_m + t.k0_N_per_m) * x1 + c0 * v + alpha * z) / t.m_s_kg;
                am = (ch == 0u) ? ((y_prev + res_hold) - in.accel_unsprung_mps2) : (in.accel_sprung_mps2 - au_hold);
                if (ch == 1u) {
                    res_hold = in.accel_sprung_mps2 - y_prev;
                }
                v_exp = v + half * ((am_prev - b) + (am - b));
                x1_exp = x1 + half * (v + v_exp);
                if (ch == 0u) {
                    CHECK(bits_of(out.x[MROBS_X_V]) == bits_of(v_exp), "sprung gap fill v %.9g vs %.9g at %u",
                          (double)out.x[MROBS_X_V], (double)v_exp, (unsigned)k);
                    CHECK(bits_of(out.x[MROBS_X_X1]) == bits_of(x1_exp), "sprung gap fill x1 at %u", (unsigned)k);
                    CHECK(bits_of(out.innovation_mps2) == 0u, "no innovation without accel_sprung");
                    CHECK(bits_of(obs.sprung_residual_hold_mps2) == bits_of(res_hold), "residual held over the gap");
                } else {
                    /* the correction still runs: check the prediction through the stored am */
                    CHECK(bits_of(obs.am_prev_mps2) == bits_of(am), "unsprung gap fill am %.9g vs %.9g at %u",
                          (double)obs.am_prev_mps2, (double)am, (unsigned)k);
                    CHECK(bits_of(obs.unsprung_hold_mps2) == bits_of(au_hold), "unsprung sample held");
                }
                CHECK(out.status == MROBS_STATUS_DEGRADED, "gap sample DEGRADED");
            }
        }
    }

    /* measured current (after the warm-up, so that VALID means accepted) */
    (void)mrobs_observer_init(&obs, &t);
    warm(&obs, obs.warmup_samples + 1u);
    in = clean(0.0f, 0.0f, 0.0f);
    in.valid_flags |= MROBS_IN_MEAS_OK;
    in.current_meas_A = 0.7f;
    CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_VALID && out.current_A == 0.7f,
          "measured current used: %g", (double)out.current_A);
    in.current_meas_A = 1.2f; /* plausible overshoot: clamped */
    CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_VALID && out.current_A == 1.0f,
          "measured current clamped");
    in.current_meas_A = 1.6f; /* implausible: rejected, model continues from the last value */
    CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_DEGRADED &&
              (out.flags & MROBS_F_REJ_MEAS) != 0u,
          "implausible measured current rejected");
    CHECK(fabsf(out.current_A - (1.0f + t.current_lag * (0.0f - 1.0f))) < 1e-7f,
          "lag model continues from the last accepted measurement: %g", (double)out.current_A);
    in.current_meas_A = float_of(0x7FC00000u);
    CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_DEGRADED, "NaN measured current");
    CHECK(mrobs_observer_health(&obs)->rejected_meas == 2u, "meas counter");

    /* command: clamped, NaN held, lag exact against the closed form i_k = u (1 - (1-lag)^k) */
    (void)mrobs_observer_init(&obs, &t);
    warm(&obs, obs.warmup_samples + 1u);
    in = clean(0.0f, 0.0f, 3.0f);
    CHECK(mrobs_observer_step(&obs, &in, &out) == MROBS_STATUS_VALID &&
              (out.flags & MROBS_F_CMD_CLAMPED) != 0u,
          "command clamped, still VALID");
    (void)mrobs_observer_init(&obs, &t);
    {
        double maxerr = 0.0;
        for (k = 1; k <= 300u; ++k) {
            in = clean(0.0f, 0.0f, 1.0f);
            if (k > 100u && k <= 110u) {
                in.current_cmd_A = float_of(0x7FC00000u); /* held at 1 A */
            }
            (void)mrobs_observer_step(&obs, &in, &out);
            {
                const double exact = 1.0 - pow(1.0 - (double)t.current_lag, (double)k);
                const double e = fabs((double)out.current_A - exact);
                maxerr = e > maxerr ? e : maxerr;
            }
        }
        CHECK(maxerr < 2e-6, "current lag vs closed form: max err %.3g", maxerr);
        CHECK(mrobs_observer_health(&obs)->rejected_cmd == 10u, "cmd rejections counted");
    }
    in = clean(0.0f, 0.0f, -0.2f);
    (void)mrobs_observer_step(&obs, &in, &out);
    CHECK((out.flags & MROBS_F_CMD_CLAMPED) != 0u, "negative command clamped");
}

/* Restart after an outage (observer.h): the learnt bias survives the re-initialisation and is held
 * for MROBS_RESTART_HOLD_S, bit for bit, while x1, v, z start again from 0; after the hold b is
 * corrected again. Init starts with b = 0 and no hold. */
static void test_restart_keeps_bias(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t obs;
    mrobs_output_t out;
    mrobs_input_t in;
    uint32_t k, moved = 0u, held_ok = 1u;
    float b_before, b_last;
    test_table_make(&t, 4u);
    /* the wait for the first data after init (INVALID before any clean sample) ends like an init */
    (void)mrobs_observer_init(&obs, &t);
    for (k = 0; k < t.invalid_after_samples + 10u; ++k) {
        in = drive(k);
        in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK;
        (void)mrobs_observer_step(&obs, &in, &out);
    }
    CHECK(out.status == MROBS_STATUS_INVALID, "INVALID while waiting for data");
    for (k = 0; k <= obs.warmup_samples; ++k) {
        in = drive(100u + k);
        (void)mrobs_observer_step(&obs, &in, &out);
        CHECK((out.flags & MROBS_F_BIAS_HELD) == 0u, "k %u: no hold after the first data", (unsigned)k);
        CHECK((out.status == MROBS_STATUS_DEGRADED) == (k + 1u <= obs.warmup_samples), "k %u: init warm-up",
              (unsigned)k);
    }
    (void)mrobs_observer_init(&obs, &t);
    CHECK(obs.x[MROBS_X_B] == 0.0f, "b = 0 after init");
    for (k = 0; k < obs.warmup_samples + 3000u; ++k) {
        in = drive(k);
        in.accel_sprung_mps2 += 0.3f; /* a sensor bias for b to learn */
        (void)mrobs_observer_step(&obs, &in, &out);
        CHECK((out.flags & MROBS_F_BIAS_HELD) == 0u, "k %u: no hold after init", (unsigned)k);
    }
    b_before = obs.x[MROBS_X_B];
    CHECK(fabsf(b_before) > 1e-6f, "b learnt something: %g", (double)b_before);
    for (k = 0; k < t.invalid_after_samples + 10u; ++k) { /* unsprung outage: INVALID */
        in = drive(6000u + k);
        in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK;
        in.accel_sprung_mps2 += 0.3f;
        (void)mrobs_observer_step(&obs, &in, &out);
        if (out.status != MROBS_STATUS_INVALID) {
            b_before = out.x[MROBS_X_B]; /* b still corrected while DEGRADED (sprung accepted) */
        }
    }
    CHECK(out.status == MROBS_STATUS_INVALID, "INVALID after the outage");
    b_last = b_before;
    for (k = 0; k < obs.restart_hold_samples + 2000u; ++k) {
        in = drive(7000u + k);
        in.accel_sprung_mps2 += 0.3f;
        (void)mrobs_observer_step(&obs, &in, &out);
        if (k == 0u) {
            CHECK((out.flags & MROBS_F_REINIT) != 0u, "re-init");
            CHECK(out.x[MROBS_X_B] == b_before, "b kept over the re-init: %g vs %g", (double)out.x[MROBS_X_B],
                  (double)b_before);
        }
        if (k < obs.restart_hold_samples) {
            held_ok &= (uint32_t)((out.x[MROBS_X_B] == b_before) && ((out.flags & MROBS_F_BIAS_HELD) != 0u) &&
                                  (out.status == MROBS_STATUS_DEGRADED));
        } else {
            moved |= (uint32_t)(out.x[MROBS_X_B] != b_last);
            CHECK((out.flags & MROBS_F_BIAS_HELD) == 0u, "k %u: hold over", (unsigned)k);
        }
        b_last = out.x[MROBS_X_B];
    }
    CHECK(held_ok == 1u, "b bit-identical, BIAS_HELD and DEGRADED throughout the hold");
    CHECK(moved == 1u, "b corrected again after the hold");
    CHECK(out.status == MROBS_STATUS_VALID, "VALID after the hold");
}

/* mrobs_observer_warm_start (observer.h): refused (obs unchanged) unless right after init of a
 * 4-state table with a finite b inside its bounds; accepted, the start is an outage restart: b as
 * given, held bit for bit, the long warm-up; an INVALID before the first data keeps it. */
static void test_warm_start(void)
{
    mrobs_gain_table_t t, t3;
    mrobs_observer_t obs, ref;
    mrobs_output_t out;
    mrobs_input_t in;
    uint32_t k, held_ok = 1u;
    const float b0 = 0.0123f;
    test_table_make(&t, 4u);
    test_table_make(&t3, 3u);
    CHECK(mrobs_observer_warm_start(NULL, b0) == MROBS_ERR_NULL, "NULL");
    (void)memset(&obs, 0, sizeof obs);
    CHECK(mrobs_observer_warm_start(&obs, b0) == MROBS_ERR_NULL, "not initialised");
    (void)mrobs_observer_init(&obs, &t3);
    CHECK(mrobs_observer_warm_start(&obs, b0) == MROBS_ERR_RANGE, "3-state table has no b");
    (void)mrobs_observer_init(&obs, &t);
    (void)memcpy(&ref, &obs, sizeof obs);
    CHECK(mrobs_observer_warm_start(&obs, float_of(0x7FC00000u)) == MROBS_ERR_RANGE, "NaN");
    CHECK(mrobs_observer_warm_start(&obs, float_of(0x7F800000u)) == MROBS_ERR_RANGE, "Inf");
    CHECK(mrobs_observer_warm_start(&obs, t.state_max[MROBS_X_B] * 1.01f) == MROBS_ERR_RANGE, "above b's bound");
    CHECK(memcmp(&obs, &ref, sizeof obs) == 0, "refused: obs unchanged");
    in = drive(0u);
    (void)mrobs_observer_step(&obs, &in, &out);
    CHECK(mrobs_observer_warm_start(&obs, b0) == MROBS_ERR_RANGE, "after a step");
    (void)mrobs_observer_init(&obs, &t);
    CHECK(mrobs_observer_warm_start(&obs, b0) == MROBS_OK && obs.x[MROBS_X_B] == b0, "accepted");
    /* the wait for the first frames (INVALID) does not lose it */
    for (k = 0; k < t.invalid_after_samples + 10u; ++k) {
        in = drive(k);
        in.valid_flags = 0u;
        (void)mrobs_observer_step(&obs, &in, &out);
    }
    CHECK(out.status == MROBS_STATUS_INVALID, "INVALID while waiting");
    for (k = 0; k <= obs.restart_hold_samples; ++k) {
        in = drive(100u + k);
        in.accel_sprung_mps2 += 0.3f;
        (void)mrobs_observer_step(&obs, &in, &out);
        if (k < obs.restart_hold_samples) {
            held_ok &= (uint32_t)((out.x[MROBS_X_B] == b0) && ((out.flags & MROBS_F_BIAS_HELD) != 0u) &&
                                  (out.status == MROBS_STATUS_DEGRADED));
        }
    }
    CHECK(held_ok == 1u, "warm start: b held, DEGRADED for the hold");
    CHECK(out.status == MROBS_STATUS_VALID && (out.flags & MROBS_F_BIAS_HELD) == 0u, "VALID after the hold");
}

/* ------------------------------------------------------------------------------- status */
static void test_status(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t obs, fresh;
    mrobs_output_t out, fo;
    mrobs_input_t in;
    uint32_t k, n, bad_ch, deg0;
    test_table_make(&t, 3u);
    n = t.invalid_after_samples;

    /* warm-up after init: DEGRADED (flag WARMUP) for round(MROBS_WARMUP_S / Ts) samples, then VALID */
    (void)mrobs_observer_init(&obs, &t);
    CHECK(obs.warmup_samples == (uint32_t)(1000.0f * MROBS_WARMUP_S + 0.5f), "warm-up %u samples at Ts 1 ms",
          (unsigned)obs.warmup_samples);
    CHECK(obs.acq_kf_samples == (uint32_t)(1000.0f * MROBS_ACQ_S + 0.5f) && obs.acq_kf_samples < obs.warmup_samples,
          "acquisition %u samples at Ts 1 ms", (unsigned)obs.acq_kf_samples);
    for (k = 1; k <= obs.warmup_samples + 1u; ++k) {
        in = drive(k);
        (void)mrobs_observer_step(&obs, &in, &out);
        if (k <= obs.warmup_samples) {
            /* the first round(MROBS_ACQ_S / Ts) of them with the Kalman acquisition. drive() is not
             * the test model's motion: fitting the model to it, the acquisition may reach a state
             * bound (STATE_CLAMPED, then only then) */
            const uint32_t acq = (k <= obs.acq_kf_samples) ? MROBS_F_ACQUIRING : 0u;
            const uint32_t ok_extra = (acq != 0u) ? MROBS_F_STATE_CLAMPED : 0u;
            CHECK(out.status == MROBS_STATUS_DEGRADED && (out.flags & ~ok_extra) == (MROBS_F_WARMUP | acq),
                  "k %u flags %x", (unsigned)k, (unsigned)out.flags);
        } else {
            CHECK(out.status == MROBS_STATUS_VALID && out.flags == 0u, "k %u after warm-up", (unsigned)k);
        }
    }

    for (bad_ch = 0; bad_ch < 3u; ++bad_ch) {
        uint32_t same = 1u;
        (void)mrobs_observer_init(&obs, &t);
        for (k = 0; k < obs.warmup_samples + 1000u; ++k) {
            in = drive(k);
            in.current_cmd_A = 0.0f;
            (void)mrobs_observer_step(&obs, &in, &out);
        }
        CHECK(out.status == MROBS_STATUS_VALID && fabsf(out.v_rel_mps) > 0.0f, "running");
        deg0 = mrobs_observer_health(&obs)->degraded_samples;
        for (k = 1; k <= n + 20u; ++k) {
            in = drive(3000u + k);
            in.current_cmd_A = 0.0f;
            in.valid_flags &= ~(1u << bad_ch);
            (void)mrobs_observer_step(&obs, &in, &out);
            if (k < n) {
                CHECK(out.status == MROBS_STATUS_DEGRADED, "ch %u k %u: want DEGRADED", (unsigned)bad_ch, (unsigned)k);
            } else {
                CHECK(out.status == MROBS_STATUS_INVALID, "ch %u k %u: want INVALID", (unsigned)bad_ch, (unsigned)k);
            }
            check_out_sane(&t, &out, "outage");
        }
        CHECK(mrobs_observer_health(&obs)->invalid_samples == 21u, "invalid count %u",
              (unsigned)mrobs_observer_health(&obs)->invalid_samples);
        CHECK(mrobs_observer_health(&obs)->degraded_samples == deg0 + n - 1u, "degraded count");
        /* data returns: clean re-initialisation. This 3-state table has no b, so nothing is held
         * (observer.h "Restart after an outage"): identical to a fresh observer from here on, the
         * warm-up included (the command was 0 A throughout, so the current model agrees too) */
        (void)mrobs_observer_init(&fresh, &t);
        CHECK(obs.restart_hold_samples == (uint32_t)(1000.0f * MROBS_RESTART_HOLD_S + 0.5f), "hold %u samples",
              (unsigned)obs.restart_hold_samples);
        for (k = 0; k < obs.warmup_samples + 500u; ++k) {
            in = drive(4000u + k);
            in.current_cmd_A = 0.0f;
            (void)mrobs_observer_step(&obs, &in, &out);
            (void)mrobs_observer_step(&fresh, &in, &fo);
            if (k == 0u) {
                CHECK(out.status == MROBS_STATUS_DEGRADED && out.flags == (MROBS_F_REINIT | MROBS_F_WARMUP | MROBS_F_ACQUIRING) &&
                          out.samples_since_init == 1u,
                      "re-init on return: status %u flags %x", (unsigned)out.status, (unsigned)out.flags);
            }
            CHECK((out.status == MROBS_STATUS_VALID) == (k >= obs.warmup_samples) && out.status == fo.status,
                  "warm-up after re-init: k %u status %u", (unsigned)k, (unsigned)out.status);
            CHECK((out.flags & MROBS_F_BIAS_HELD) == 0u, "k %u: no b, no hold", (unsigned)k);
            same &= (uint32_t)(memcmp(out.x, fo.x, sizeof out.x) == 0);
        }
        CHECK(same == 1u, "re-initialised observer == fresh observer");
        CHECK(mrobs_observer_health(&obs)->reinits == 1u, "reinit counted");
    }

    /* rejections that are not consecutive never make it INVALID */
    (void)mrobs_observer_init(&obs, &t);
    for (k = 0; k < 20000u; ++k) {
        in = drive(k);
        if ((k % 2u) == 0u || (k % 97u) < 40u) {
            in.accel_unsprung_mps2 = float_of(0x7FC00000u);
        }
        (void)mrobs_observer_step(&obs, &in, &out);
        CHECK(out.status != MROBS_STATUS_INVALID, "k %u INVALID", (unsigned)k);
        if (out.status == MROBS_STATUS_INVALID) {
            break;
        }
    }

    /* exactly n consecutive rejections right after init */
    (void)mrobs_observer_init(&obs, &t);
    in = clean(float_of(0x7F800000u), 0.0f, 0.0f);
    for (k = 1; k <= n; ++k) {
        (void)mrobs_observer_step(&obs, &in, &out);
    }
    CHECK(out.status == MROBS_STATUS_INVALID, "INVALID after exactly invalid_after_samples");
}

/* Outage limits (gain_table.h, schema 3): a gap of the sprung accel alone runs on the model fill
 * for sprung_fill_max_samples; the unsprung accel or the command keeps invalid_after_samples. */
static void run_clean(mrobs_observer_t *obs, uint32_t k0, uint32_t count, mrobs_output_t *out)
{
    uint32_t k;
    for (k = 0; k < count; ++k) {
        mrobs_input_t in = drive(k0 + k);
        (void)mrobs_observer_step(obs, &in, out);
    }
}

static void test_outage_limits(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t obs;
    mrobs_output_t out;
    mrobs_input_t in;
    uint32_t k, n, ns, pass, invalid_at;
    const mrobs_health_t *hl;
    test_table_make(&t, 4u);
    n = t.invalid_after_samples;
    t.sprung_fill_max_samples = n + 70u;
    test_table_seal(&t);
    ns = t.sprung_fill_max_samples;
    CHECK(mrobs_table_check(&t, NULL) == MROBS_OK, "table with a longer sprung limit refused");

    /* pass 0: sprung only, one sample short of its limit; pass 1: exactly its limit;
     * pass 2: unsprung only (hard limit n although ns is longer); pass 3: the command only */
    for (pass = 0u; pass < 4u; ++pass) {
        const uint32_t len = (pass == 0u) ? (ns - 1u) : ((pass == 1u) ? ns : n + 10u);
        (void)mrobs_observer_init(&obs, &t);
        run_clean(&obs, 0u, obs.warmup_samples + 500u, &out);
        CHECK(out.status == MROBS_STATUS_VALID, "pass %u: running", (unsigned)pass);
        invalid_at = 0u;
        for (k = 1; k <= len; ++k) {
            in = drive(3000u + k);
            in.valid_flags &= (pass <= 1u)   ? ~MROBS_IN_SPRUNG_OK
                              : (pass == 2u) ? ~MROBS_IN_UNSPRUNG_OK
                                             : ~MROBS_IN_CMD_OK;
            (void)mrobs_observer_step(&obs, &in, &out);
            check_out_sane(&t, &out, "outage limits");
            if ((out.status == MROBS_STATUS_INVALID) && (invalid_at == 0u)) {
                invalid_at = k;
            }
        }
        hl = mrobs_observer_health(&obs);
        if (pass == 0u) {
            CHECK(invalid_at == 0u && out.status == MROBS_STATUS_DEGRADED,
                  "sprung gap of %u < %u samples: INVALID at %u", (unsigned)len, (unsigned)ns, (unsigned)invalid_at);
            CHECK(hl->consecutive_rejected == len && hl->consecutive_rejected_unsprung_cmd == 0u,
                  "runs %u %u", (unsigned)hl->consecutive_rejected, (unsigned)hl->consecutive_rejected_unsprung_cmd);
            /* data returns: no re-initialisation, VALID at once, the estimate carried on */
            in = drive(3000u + len + 1u);
            (void)mrobs_observer_step(&obs, &in, &out);
            CHECK(out.status == MROBS_STATUS_VALID && (out.flags & MROBS_F_REINIT) == 0u && hl->reinits == 0u,
                  "after the sprung gap: status %u flags %x", (unsigned)out.status, (unsigned)out.flags);
            CHECK(fabsf(out.v_rel_mps) > 0.0f, "estimate carried over the gap");
        } else if (pass == 1u) {
            CHECK(invalid_at == ns, "sprung gap: INVALID at %u, want %u", (unsigned)invalid_at, (unsigned)ns);
        } else {
            CHECK(invalid_at == n, "pass %u: INVALID at %u, want %u", (unsigned)pass, (unsigned)invalid_at,
                  (unsigned)n);
            CHECK(hl->consecutive_rejected_unsprung_cmd == len, "unsprung/cmd run %u",
                  (unsigned)hl->consecutive_rejected_unsprung_cmd);
        }
    }

    /* a sprung gap with an unsprung gap of n - 1 inside it: neither limit is reached */
    (void)mrobs_observer_init(&obs, &t);
    run_clean(&obs, 0u, obs.warmup_samples + 500u, &out);
    for (k = 1; k < ns; ++k) {
        in = drive(3000u + k);
        in.valid_flags &= ~MROBS_IN_SPRUNG_OK;
        if ((k > 20u) && (k < 20u + n)) {
            in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK;
        }
        (void)mrobs_observer_step(&obs, &in, &out);
        CHECK(out.status == MROBS_STATUS_DEGRADED, "mixed gap k %u: status %u", (unsigned)k, (unsigned)out.status);
    }
    /* equal limits are the schema-2 behaviour: a sprung gap goes INVALID at n */
    test_table_make(&t, 4u);
    CHECK(t.sprung_fill_max_samples == t.invalid_after_samples, "test table limits equal");
    (void)mrobs_observer_init(&obs, &t);
    run_clean(&obs, 0u, obs.warmup_samples + 500u, &out);
    for (k = 1; k <= n; ++k) {
        in = drive(3000u + k);
        in.valid_flags &= ~MROBS_IN_SPRUNG_OK;
        (void)mrobs_observer_step(&obs, &in, &out);
        CHECK((out.status == MROBS_STATUS_INVALID) == (k == n), "equal limits k %u: status %u", (unsigned)k,
              (unsigned)out.status);
    }
}

/* The 4-state test table with every gain 0: the step is then pure integration (no correction). */
static void zero_gain_table(mrobs_gain_table_t *t)
{
    uint32_t j, s;
    test_table_make(t, 4u);
    for (j = 0; j < MROBS_N_VERTICES; ++j) {
        for (s = 0; s < MROBS_MAX_STATES; ++s) {
            t->gain[j][s] = 0.0f;
        }
    }
    test_table_seal(t);
    CHECK(mrobs_table_check(t, NULL) == MROBS_OK, "zero-gain table refused");
}

/* Gap closure (gain_table.h): with all gains 0 the step is pure integration of the relative
 * acceleration, so after an unsprung gap in a signal that is LINEAR over the gap the state must be
 * what it is without the gap (the interpolation is then exact), and the hold alone must be off by
 * the analytic trapezoid error Ts d n / 2 (velocity) of the held ramp. */
static void test_gap_closure(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t ga, ref;
    mrobs_output_t oa, orf;
    uint32_t k, gi;
    const uint32_t gaps[4] = {1u, 2u, 7u, 40u};
    zero_gain_table(&t);
    for (gi = 0u; gi < 4u; ++gi) {
        const uint32_t n = gaps[gi];
        const uint32_t k0 = 300u; /* the gap is samples k0 .. k0 + n - 1 */
        float dv_max = 0.0f;
        float dx_max = 0.0f;
        (void)mrobs_observer_init(&ga, &t);
        CHECK(mrobs_observer_set_acquisition(&ga, 0.0f) == MROBS_OK, "acquisition off: the plain step");
        (void)mrobs_observer_init(&ref, &t);
        CHECK(mrobs_observer_set_acquisition(&ref, 0.0f) == MROBS_OK, "acquisition off: the plain step");
        for (k = 0; k < k0 + n + 50u; ++k) {
            /* unsprung: 0, then a ramp of 0.5 m/s^2 per sample from k0 - 10 to k0 + n + 3 (linear
             * through the gap and the neighbours whose slopes "Gap slopes" reads, so the slope
             * correction is 0 too), then 0 again; sprung: smooth. The states stay inside their
             * clamps (|v| < 0.7 m/s, |x1| < 0.05 m). */
            const float au = ((k + 10u >= k0) && (k <= k0 + n + 3u)) ? 0.5f * (float)(k + 10u - k0) : 0.0f;
            mrobs_input_t in = clean((float)(0.8 * sin(0.01 * (double)k)), au, 0.0f);
            (void)mrobs_observer_step(&ref, &in, &orf);
            if ((k >= k0) && (k < k0 + n)) {
                in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK;
            }
            (void)mrobs_observer_step(&ga, &in, &oa);
            if (k >= k0 + n) {
                dv_max = fmaxf(dv_max, fabsf(oa.x[MROBS_X_V] - orf.x[MROBS_X_V]));
                dx_max = fmaxf(dx_max, fabsf(oa.x[MROBS_X_X1] - orf.x[MROBS_X_X1]));
            }
        }
        /* float32 rounding of the two orders of evaluation, states < 0.7 m/s and 0.05 m: ~10 ulp.
         * The hold alone is off by Ts d n / 2 = 2.5e-4 n (n + 1) m/s (d = 0.5 (n + 1) m/s^2), i.e.
         * 5e-4 m/s at n = 1, 500 times the tolerance. */
        CHECK(dv_max < 1e-6f, "gap %u: |dv| %g after the gap", (unsigned)n, (double)dv_max);
        CHECK(dx_max < 1e-7f, "gap %u: |dx1| %g after the gap", (unsigned)n, (double)dx_max);
        CHECK(ga.unsprung_gap_samples == 0u && ga.unsprung_hold_ok == 1u, "gap %u: closure state", (unsigned)n);
    }
    /* a gap right after (re)initialisation has no trusted sample before it: nothing to close */
    (void)mrobs_observer_init(&ga, &t);
    CHECK(mrobs_observer_set_acquisition(&ga, 0.0f) == MROBS_OK, "acquisition off: the plain step");
    {
        mrobs_input_t in = clean(0.0f, 5.0f, 0.0f);
        in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK;
        (void)mrobs_observer_step(&ga, &in, &oa);
        CHECK(ga.unsprung_hold_ok == 0u && ga.unsprung_gap_samples == 1u, "gap at init counted, no hold");
        in.valid_flags |= MROBS_IN_UNSPRUNG_OK;
        (void)mrobs_observer_step(&ga, &in, &oa);
        CHECK(isfinite(oa.x[MROBS_X_V]) && ga.unsprung_gap_samples == 0u, "first trusted sample after init");
    }
}

/* Gap slopes (gain_table.h): two steps after an unsprung gap closure the fill is the line plus
 * w^2 (cubic Hermite - line), w from the running mean squares of the first and second differences.
 * Reference, in double: the same exponential means over the trusted samples, the Hermite fill of
 * the documented slopes, and a second observer fed that fill as trusted samples. With all gains 0
 * the step is pure integration, so the two must agree to float rounding (1e-6 m/s, 1e-7 m: as
 * test_gap_closure). Three signals: a parabola (no walk: w = the noise shrinkage alone, > 0.8;
 * against the run without the gap the run must be off by the fill's own error, analytically
 * (1 - w (1 + 2 / (n + 1))) of the line's), the parabola plus a +-0.25 m/s^2 alternation (a rough
 * signal: q2 ~ 4 q, w = 0, the line stays) and plus a 0.03 m/s^2 one (0 < w < 1). Each checks that a wrong weight would show: |w^2 - 0| or |1 - w^2| times the
 * Hermite correction is at least 20x the tolerance. */
static double slope_sig(uint32_t k, uint32_t kind, uint32_t k0, uint32_t n)
{
    /* a parabola of curvature 0.008 m/s^2 per sample^2 around the gap's middle, held constant
     * before k0 - 60 (the kink there adds 0.004 to q2, below its noise floor 6 sn^2 = 0.0054), plus
     * an alternation; |au| <= 26 m/s^2 */
    const double kw = (double)k0 - 60.0;
    const double x = (((double)k < kw) ? kw : (double)k) - ((double)k0 + 0.5 * (double)n);
    const double alt = ((k & 1u) != 0u) ? 1.0 : -1.0;
    const double amp = (kind == 0u) ? 0.0 : ((kind == 1u) ? 0.25 : 0.03);
    return 0.004 * x * x + amp * alt;
}

static void test_gap_slopes(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t ga, ref, nog;
    mrobs_output_t oa, orf, ong;
    uint32_t k, gi, kind;
    const uint32_t gaps[3] = {7u, 20u, 40u};
    const double sn2 = (double)MROBS_ACQ_NOISE_MPS2 * (double)MROBS_ACQ_NOISE_MPS2;
    zero_gain_table(&t);
    for (kind = 0u; kind < 3u; ++kind) {
        for (gi = 0u; gi < 3u; ++gi) {
            const uint32_t n = gaps[gi];
            const uint32_t k0 = 300u; /* the gap is samples k0 .. k0 + n - 1, closure at kc */
            const uint32_t kc = k0 + n;
            const double N = (double)(n + 1u);
            double q1 = 0.0, q2 = 0.0, w = 0.0, e1, qw, s0, s1, h, d, w_noise, corr_v = 0.0, res_true = 0.0;
            double res_line = 0.0;
            double fill[64];
            float dv = 0.0f, dx = 0.0f, dv_true = 0.0f;
            uint32_t j;
            /* the core's means (observer.c): q1 over increments of consecutive trusted samples up
             * to kc + 1 (the correction runs at kc + 2, before that sample's update), q2 over
             * second differences of three consecutive ones (none across the gap) */
            for (k = 1u; k <= kc + 1u; ++k) {
                const int in_gap = (k >= k0) && (k < kc);
                const int prev_ok = !((k - 1u >= k0) && (k - 1u < kc));
                if (in_gap || !prev_ok) {
                    continue;
                }
                {
                    const double dd = slope_sig(k, kind, k0, n) - slope_sig(k - 1u, kind, k0, n);
                    q1 += 0.01 * (dd * dd - q1);
                    if ((k >= 2u) && !((k - 2u >= k0) && (k - 2u < kc))) {
                        const double d2 = dd - (slope_sig(k - 1u, kind, k0, n) - slope_sig(k - 2u, kind, k0, n));
                        q2 += 0.01 * (d2 * d2 - q2);
                    }
                }
            }
            e1 = q1 - 2.0 * sn2;
            qw = 0.5 * (q2 - 6.0 * sn2);
            if (qw < 0.0) {
                qw = 0.0;
            }
            if ((e1 > 0.0) && (qw < e1)) {
                w = (1.0 - qw / e1) * (1.0 - qw / e1);
            }
            h = slope_sig(k0 - 1u, kind, k0, n);
            d = slope_sig(kc, kind, k0, n) - h;
            s0 = 0.5 * (h - slope_sig(k0 - 3u, kind, k0, n)) * N;   /* T s0 [m/s^2] */
            s1 = 0.5 * (slope_sig(kc + 2u, kind, k0, n) - slope_sig(kc, kind, k0, n)) * N;
            /* the noise shrinkage: 1 - (noise variance of T (s0 - s1)) / (T (s0 - s1))^2, >= 0 */
            w_noise = ((s0 - s1) * (s0 - s1) > sn2 * N * N) ? 1.0 - sn2 * N * N / ((s0 - s1) * (s0 - s1)) : 0.0;
            w *= w_noise;
            for (j = 1u; j <= n; ++j) {
                const double u = (double)j / N;
                const double line = h + d * u;
                const double herm = (2.0 * u * u * u - 3.0 * u * u + 1.0) * h + (u * u * u - 2.0 * u * u + u) * s0 +
                                    (3.0 * u * u - 2.0 * u * u * u) * (h + d) + (u * u * u - u * u) * s1;
                fill[j - 1u] = line + w * (herm - line);
                corr_v += 1e-3 * (herm - line);
                res_true += 1e-3 * (fill[j - 1u] - slope_sig(k0 + j - 1u, kind, k0, n));
                res_line += 1e-3 * (line - slope_sig(k0 + j - 1u, kind, k0, n));
            }
            (void)mrobs_observer_init(&ga, &t);
            (void)mrobs_observer_init(&ref, &t);
            (void)mrobs_observer_init(&nog, &t);
            CHECK(mrobs_observer_set_acquisition(&ga, 0.0f) == MROBS_OK, "acquisition off");
            CHECK(mrobs_observer_set_acquisition(&ref, 0.0f) == MROBS_OK, "acquisition off");
            CHECK(mrobs_observer_set_acquisition(&nog, 0.0f) == MROBS_OK, "acquisition off");
            for (k = 0; k < kc + 30u; ++k) {
                /* sprung = unsprung + a slow sine: v stays below 0.5 m/s, x1 below 0.1 m */
                const double au = slope_sig(k, kind, k0, n);
                const float as = (float)(au + 0.5 * sin(0.01 * (double)k));
                mrobs_input_t in = clean(as, (float)au, 0.0f);
                (void)mrobs_observer_step(&nog, &in, &ong);
                if ((k >= k0) && (k < kc)) {
                    in.accel_unsprung_mps2 = (float)fill[k - k0];
                }
                (void)mrobs_observer_step(&ref, &in, &orf);
                in.accel_unsprung_mps2 = (float)au;
                if ((k >= k0) && (k < kc)) {
                    in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK;
                }
                (void)mrobs_observer_step(&ga, &in, &oa);
                if (k >= kc + 2u) {
                    dv = fmaxf(dv, fabsf(oa.x[MROBS_X_V] - orf.x[MROBS_X_V]));
                    dx = fmaxf(dx, fabsf(oa.x[MROBS_X_X1] - orf.x[MROBS_X_X1]));
                    dv_true = fmaxf(dv_true, fabsf(oa.x[MROBS_X_V] - ong.x[MROBS_X_V]));
                }
            }
            CHECK(dv < 1e-6f, "kind %u gap %u: |dv| %g against the double reference (w %.3f)", (unsigned)kind,
                  (unsigned)n, (double)dv, w);
            CHECK(dx < 1e-7f, "kind %u gap %u: |dx1| %g against the double reference", (unsigned)kind, (unsigned)n,
                  (double)dx);
            if (kind == 0u) {
                /* against the run without the gap: what is left is the fill's own error, computed
                 * above in double (the central differences' slopes sit one sample inside the gap's
                 * ends, f'' Ts off for a parabola), and it is a small part of the line's */
                CHECK(fabs(w - w_noise) < 1e-9 && w > 0.8, "parabola: w %.4f, want the noise shrinkage %.4f alone",
                      w, w_noise);
                CHECK(fabs((double)dv_true - fabs(res_true)) < 1e-6, "parabola gap %u: |dv| %g against the run "
                      "without the gap, want the fill's own error %.3g", (unsigned)n, (double)dv_true, fabs(res_true));
                CHECK(fabs(res_true / res_line - (1.0 - w * (1.0 + 2.0 / N))) < 1e-3,
                      "parabola gap %u: fill error %.3g m/s, want (1 - w (1 + 2 / (n + 1))) of the line's %.3g",
                      (unsigned)n, res_true, res_line);
            } else if (kind == 1u) {
                CHECK(w < 1e-3, "alternating +-0.25: w %.4f, want 0", w);
            } else {
                CHECK(w > 0.05 && w < 0.95, "alternating +-0.03: w %.4f, want inside (0, 1)", w);
            }
            /* discrimination: the weight's effect on v, against the tolerance (n = 7's is small) */
            if (n >= 20u) {
                const double lever = (kind == 0u) ? fabs(corr_v) : ((kind == 1u) ? fabs(corr_v) : fabs(corr_v) * w);
                CHECK(lever > 2e-5, "kind %u gap %u: the Hermite correction %.3g m/s is visible", (unsigned)kind,
                      (unsigned)n, lever);
            }
            if (n == 40u) {
                printf("  gap slopes: kind %u (w %.3f), 40 samples: |dv| %.2g m/s, |dx1| %.2g m; Hermite - line "
                       "%.3g m/s; fill error %.3g m/s (line's %.3g)\n", (unsigned)kind, w, (double)dv, (double)dx,
                       corr_v, res_true, res_line);
            }
        }
    }
}

/* ------------------------------------------------------------------------------- bounds */
static uint32_t xs32(uint32_t *s)
{
    uint32_t x = *s;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    *s = x;
    return x;
}

/* Settling after a gap (observer.h): the tracked standard deviation of the gap-induced velocity
 * error. Reference: the documented model evaluated here in double, on a case where it is exact
 * arithmetic: zero gains (so P+ = P-, and v's row of F is [0, 1, 0], so P_vv only accumulates
 * Ts^2 var), acquisition off, an unsprung signal whose increments are all +-d (so q = d^2 after
 * the exponential mean has converged, computed with the same recursion), an unsprung-only gap of
 * n samples. Then sd at the m-th gap sample = Ts sqrt(sum_{i<=m} i^2 (q - 2 sn^2) + (2i - 1) sn^2),
 * at the closure both parts times 1/2 (observer.c, gap_close_unsprung; in a second zero-gains run
 * the closing sample jumps by 1 m/s^2 and the walk part is first rescaled to the gap's own
 * q_gap = (d^2 - 2 sn^2) / (n + 1)), and with zero gains it never decays, so the tracking ends at the cap, MROBS_GAP_SETTLE_MAX_S after the
 * gap. Tolerance 1e-4 relative: a few hundred float roundings of numbers of one sign. Also: 0 and
 * no flag before any gap, the flag exactly above MROBS_GAP_SETTLED_V_MPS, an outage (INVALID)
 * ends it, and with the test table's real gains it ends by itself, before the cap. */
static void test_gap_error_sd(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t obs;
    mrobs_output_t out;
    const double d = 0.2, sn2 = (double)MROBS_ACQ_NOISE_MPS2 * (double)MROBS_ACQ_NOISE_MPS2;
    const uint32_t n = 10u, pre = 3000u;
    uint32_t k, j, s, ok_pre = 1u, ok_gap = 1u, ok_flag = 1u, gains, c;
    double q = 0.0, alpha, pw = 0.0, pn = 0.0, worst = 0.0, scale_closure = 0.0;
    float au = 0.0f;
    /* c = 0: zero gains, the closing sample equals the held one; c = 1: zero gains, the closing
     * sample jumps by 1 m/s^2 (q_gap = (1 - 2 sn^2) / (n + 1) > q - 2 sn^2: the rescaling);
     * c = 2: the test table's real gains */
    for (c = 0u; c <= 2u; ++c) {
        const double jump = (c == 1u) ? 1.0 : 0.0;
        gains = (c == 2u) ? 1u : 0u;
        test_table_make(&t, 4u);
        if (gains == 0u) {
            for (j = 0; j < MROBS_N_VERTICES; ++j) {
                for (s = 0; s < MROBS_MAX_STATES; ++s) {
                    t.gain[j][s] = 0.0f;
                }
            }
        }
        test_table_seal(&t);
        CHECK(mrobs_observer_init(&obs, &t) == MROBS_OK && mrobs_observer_set_acquisition(&obs, 0.0f) == MROBS_OK,
              "init, acquisition off");
        alpha = (double)(t.Ts_s / MROBS_GAP_Q_TAU_S);
        q = 0.0;
        au = 0.0f;
        for (k = 0; k < pre; ++k) {
            mrobs_input_t in;
            au = au + (float)((((k / 50u) % 2u) == 0u) ? d : -d); /* a triangle, increments +-d */
            in = clean(0.3f * sinf(0.01f * (float)k), au, 0.2f);
            (void)mrobs_observer_step(&obs, &in, &out);
            if (k > 0u) {
                const double inc = (double)(float)((((k / 50u) % 2u) == 0u) ? d : -d);
                q = q + alpha * (inc * inc - q);
            }
            ok_pre &= (uint32_t)(out.gap_error_sd_mps == 0.0f && (out.flags & MROBS_F_GAP_SETTLING) == 0u);
        }
        pw = 0.0;
        pn = 0.0;
        for (k = 0; k <= n; ++k) {
            mrobs_input_t in = clean(0.3f * sinf(0.01f * (float)(pre + k)), (k < n) ? au : (float)((double)au + jump), 0.2f);
            const double m = (double)(k + 1u);
            double want;
            if (k < n) {
                in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK; /* the gap: n samples */
                pw += m * m * ((q - 2.0 * sn2) > 0.0 ? (q - 2.0 * sn2) : 0.0);
                pn += (2.0 * m - 1.0) * sn2;
            } else {
                /* the closure (observer.c, gap_close_unsprung): the walk rescaled to the gap's own
                 * end-to-end change when that implies more, then both parts halved */
                const double qw = (q - 2.0 * sn2) > 0.0 ? (q - 2.0 * sn2) : 0.0;
                const double dd = (double)(float)((double)au + jump) - (double)au;
                const double qg = (dd * dd - 2.0 * sn2) / (double)(n + 1u);
                if (qg > qw) {
                    pw = qg * (double)n * (double)(n + 1u) * (double)(2u * n + 1u) / 6.0;
                }
                if (c == 1u) {
                    scale_closure = qg / qw;
                }
                pw *= 0.5;
                pn *= 0.5;
            }
            want = (double)t.Ts_s * sqrt(pw + pn);
            (void)mrobs_observer_step(&obs, &in, &out);
            if (gains == 0u) {
                const double rel = fabs((double)out.gap_error_sd_mps - want) / want;
                worst = (rel > worst) ? rel : worst;
                ok_gap &= (uint32_t)(rel <= 1e-4);
            }
            ok_flag &= (uint32_t)(((out.flags & MROBS_F_GAP_SETTLING) != 0u) ==
                                  (out.gap_error_sd_mps > MROBS_GAP_SETTLED_V_MPS));
        }
        au = (float)((double)au + jump); /* the signal goes on from the closing sample */
        if (gains == 0u) {
            CHECK((out.gap_error_sd_mps > MROBS_GAP_SETTLED_V_MPS), "the case crosses the bar (sd %.3g m/s)", (double)out.gap_error_sd_mps);
            /* zero gains: no decay, so the cap ends it, round(MROBS_GAP_SETTLE_MAX_S / Ts) after the gap */
            {
                const uint32_t cap = (uint32_t)(MROBS_GAP_SETTLE_MAX_S / t.Ts_s + 0.5f);
                uint32_t last_tracked = 0u;
                for (k = 2u; k <= cap + 2u; ++k) {
                    mrobs_input_t in = clean(0.0f, au, 0.2f);
                    (void)mrobs_observer_step(&obs, &in, &out);
                    if (out.gap_error_sd_mps > 0.0f) {
                        last_tracked = k;
                    }
                }
                CHECK(last_tracked == cap, "zero gains: tracked up to the cap (%u samples after the gap, cap %u)",
                      (unsigned)last_tracked, (unsigned)cap);
            }
        } else {
            /* real gains: the gap's error decays and the tracking ends by itself */
            uint32_t end = 0u;
            for (k = 1u; (k < 20000u) && (end == 0u); ++k) {
                mrobs_input_t in = clean(0.0f, au, 0.2f);
                (void)mrobs_observer_step(&obs, &in, &out);
                if (out.gap_error_sd_mps == 0.0f) {
                    end = k;
                }
            }
            CHECK(end > 0u && end < (uint32_t)(MROBS_GAP_SETTLE_MAX_S / t.Ts_s), "test gains: settled after %u samples",
                  (unsigned)end);
            test_printf("gap error sd: test gains settled %u samples after a %u-sample unsprung gap\n", (unsigned)end,
                        (unsigned)n);
            /* an outage ends the tracking: INVALID outputs 0, and 0 after the re-initialisation */
            for (k = 0; k < 5u; ++k) {
                mrobs_input_t in = clean(0.0f, au, 0.2f);
                in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK;
                (void)mrobs_observer_step(&obs, &in, &out);
            }
            CHECK(out.gap_error_sd_mps > 0.0f, "a new gap is tracked");
            for (k = 0; k < t.invalid_after_samples; ++k) {
                mrobs_input_t in = clean(0.0f, au, 0.2f);
                in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK;
                (void)mrobs_observer_step(&obs, &in, &out);
            }
            CHECK(out.status == MROBS_STATUS_INVALID && out.gap_error_sd_mps == 0.0f, "INVALID: sd 0");
            {
                mrobs_input_t in = clean(0.0f, au, 0.2f);
                (void)mrobs_observer_step(&obs, &in, &out);
                CHECK((out.flags & MROBS_F_REINIT) != 0u && out.gap_error_sd_mps == 0.0f, "re-init: sd 0");
            }
        }
    }
    CHECK(ok_pre != 0u, "no gap yet: sd 0, no GAP_SETTLING");
    CHECK(ok_gap != 0u, "sd through the gap and at the closure = the documented model (worst %.2g relative)", worst);
    CHECK(ok_flag != 0u, "GAP_SETTLING exactly when sd > MROBS_GAP_SETTLED_V_MPS");
    CHECK(scale_closure > 2.0, "the jump case exercises the rescaling (q_gap / q_walk %.2f)", scale_closure);
    test_printf("gap error sd: zero gains, %u-sample unsprung gap (closing sample held / jumping, q_gap / q_walk "
                "%.2f): model within %.2g relative\n", (unsigned)n, scale_closure, worst);
}

static void test_bounds(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t obs;
    mrobs_output_t out;
    uint32_t ns, k, seed = 12345u;
    for (ns = 3u; ns <= 4u; ++ns) {
        test_table_make(&t, ns);
        /* J1 reaches exactly A = 150 (its sector maximum) whenever sign(v) != sign(z); a sector
         * bound just below it makes the premise clamp engage for real, not through rounding */
        t.premise_max[MROBS_P_J1] = 140.0f;
        test_table_seal(&t);
        (void)mrobs_observer_init(&obs, &t);
        for (k = 0; k < 200000u; ++k) {
            /* extreme but accepted inputs: full-scale square waves of random period */
            const float sgn = ((k / (50u + (k / 1000u) % 300u)) % 2u) ? 1.0f : -1.0f;
            const float lim = t.accel_limit_mps2;
            mrobs_input_t in = clean(sgn * lim, -sgn * lim * ((float)(xs32(&seed) % 1000u) / 1000.0f),
                                     (float)(xs32(&seed) % 1200u) / 1000.0f);
            (void)mrobs_observer_step(&obs, &in, &out);
            check_out_sane(&t, &out, "bounds");
            if (g_failures > 20) {
                return;
            }
        }
        CHECK(mrobs_observer_health(&obs)->state_clamped > 0u, "state clamps never engaged");
        CHECK(mrobs_observer_health(&obs)->premise_clamped > 0u, "premise clamps never engaged");
        CHECK(mrobs_observer_health(&obs)->numeric_faults == 0u, "numeric faults");
        test_printf("bounds n_states=%u: state clamped %u, premise clamped %u of %u steps\n",
               (unsigned)ns, (unsigned)mrobs_observer_health(&obs)->state_clamped,
               (unsigned)mrobs_observer_health(&obs)->premise_clamped, (unsigned)k);
    }

    /* a table corrupted after init (no recheck) must still never produce non-finite output */
    test_table_make(&t, 3u);
    (void)mrobs_observer_init(&obs, &t);
    t.gain[0][1] = 3e38f;
    t.gain[7][1] = 3e38f;
    for (k = 0; k < 1000u; ++k) {
        mrobs_input_t in = drive(k);
        (void)mrobs_observer_step(&obs, &in, &out);
        check_out_sane(&t, &out, "corrupted after init");
    }
    CHECK(mrobs_observer_health(&obs)->numeric_faults > 0u, "numeric fault path not reached");
}

/* --------------------------------------------------------------------------------- fuzz */
static void test_fuzz(uint32_t steps)
{
    mrobs_gain_table_t t;
    mrobs_observer_t obs;
    mrobs_output_t out;
    uint32_t ns, k, seed = 0x9E3779B9u;
    uint32_t counts[3] = {0u, 0u, 0u};
    for (ns = 3u; ns <= 4u; ++ns) {
        test_table_make(&t, ns);
        (void)mrobs_observer_init(&obs, &t);
        for (k = 0; k < steps; ++k) {
            mrobs_input_t in;
            /* bursts of garbage long enough to reach INVALID, then random traffic again */
            const uint32_t burst = (uint32_t)((k % 50000u) < 2u * t.invalid_after_samples);
            const uint32_t mode = burst ? 0u : xs32(&seed) % 4u;
            if (mode == 0u) {
                /* raw random bit patterns in every field */
                in.accel_sprung_mps2 = float_of(xs32(&seed));
                in.accel_unsprung_mps2 = float_of(xs32(&seed));
                in.current_cmd_A = float_of(xs32(&seed));
                in.current_meas_A = float_of(xs32(&seed));
                in.valid_flags = xs32(&seed) & (burst ? ~MROBS_IN_SPRUNG_OK : 0xFFFFFFFFu);
            } else {
                /* random values in range, occasionally a random bit pattern, so the VALID and
                 * DEGRADED paths run with states that have been driven hard */
                in.accel_sprung_mps2 = ((float)(xs32(&seed) % 20001u) - 10000.0f) * 0.01f;
                in.accel_unsprung_mps2 = ((float)(xs32(&seed) % 20001u) - 10000.0f) * 0.01f;
                in.current_cmd_A = (float)(xs32(&seed) % 1500u) * 0.001f;
                in.current_meas_A = (float)(xs32(&seed) % 3000u) * 0.001f - 1.0f;
                in.valid_flags = MROBS_IN_REQUIRED | (xs32(&seed) & MROBS_IN_MEAS_OK);
                if ((xs32(&seed) % 16u) == 0u) {
                    in.accel_unsprung_mps2 = float_of(xs32(&seed));
                }
            }
            (void)mrobs_observer_step(&obs, &in, &out);
            counts[out.status < 3u ? out.status : 0u]++;
            /* cheap checks on every step; the full check every 64th */
            if (!finite_f(out.v_rel_mps) || !finite_f(out.x[0]) || !finite_f(out.x[2]) ||
                !finite_f(out.x[3]) || !finite_f(out.innovation_mps2) || out.status > 2u ||
                (k % 64u) == 0u) {
                check_out_sane(&t, &out, "fuzz");
                if (g_failures > 20) {
                    return;
                }
            }
        }
        CHECK(mrobs_observer_health(&obs)->numeric_faults == 0u, "numeric faults in fuzz");
    }
    test_printf("fuzz: %u steps, status VALID %u DEGRADED %u INVALID %u\n", (unsigned)(2u * steps),
           (unsigned)counts[0], (unsigned)counts[1], (unsigned)counts[2]);
    CHECK(counts[0] > 0u && counts[1] > 0u && counts[2] > 0u, "every status reached");
}

/* --------------------------------------------------------------------------- prediction */
static void test_prediction(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t obs;
    mrobs_output_t out;
    uint32_t k, j, s;
    double maxerr_v = 0.0, maxerr_x1 = 0.0, maxerr_z = 0.0;
    test_table_make(&t, 3u);
    for (j = 0; j < MROBS_N_VERTICES; ++j) {
        for (s = 0; s < MROBS_MAX_STATES; ++s) {
            t.gain[j][s] = 0.0f; /* open loop: the pure prediction of step 2 */
        }
    }
    test_table_seal(&t);
    CHECK(mrobs_observer_init(&obs, &t) == MROBS_OK, "zero-gain table");
    CHECK(mrobs_observer_set_acquisition(&obs, 0.0f) == MROBS_OK, "acquisition off: the plain step");

    /* constant relative acceleration a0: v = a0 t, x1 = a0 t^2 / 2 (trapezoid is exact here) */
    for (k = 1; k <= 200u; ++k) {
        mrobs_input_t in = clean(0.25f, -0.75f, 0.0f); /* a0 = 1 m/s^2 */
        const double tk = 1e-3 * (double)k;
        (void)mrobs_observer_step(&obs, &in, &out);
        maxerr_v = fmax(maxerr_v, fabs((double)out.x[MROBS_X_V] - tk));
        maxerr_x1 = fmax(maxerr_x1, fabs((double)out.x[MROBS_X_X1] - 0.5 * tk * tk));
    }
    /* float accumulation of 200 increments of 1e-3: a few ulps of 0.2 per step */
    CHECK(maxerr_v < 2e-6, "v vs a0 t: %.3g", maxerr_v);
    CHECK(maxerr_x1 < 2e-7, "x1 vs a0 t^2/2: %.3g", maxerr_x1);

    /* Bouc-Wen eq. 2 at constant v = V from z(t0) = z0, n = 2, gamma = beta, z > 0:
     * dz/dt = A V (1 - z^2/zu^2), zu^2 = A / (2 gamma)  ->  z = zu tanh(A V (t - t0)/zu + atanh(z0/zu)).
     * Linearly implicit Euler is first order: global error <= ~Ts A V / 2 relative; tolerance 1 %. */
    (void)mrobs_observer_init(&obs, &t);
    CHECK(mrobs_observer_set_acquisition(&obs, 0.0f) == MROBS_OK, "acquisition off: the plain step");
    {
        mrobs_input_t in = clean(0.0f, 0.0f, 0.0f);
        const double A = t.A, zu = sqrt(t.A / (2.0 * t.gamma_per_m2));
        double z0, V;
        (void)mrobs_observer_step(&obs, &in, &out); /* am_prev = 0 */
        in = clean(50.0f, -50.0f, 0.0f);            /* am = 100 for one sample */
        (void)mrobs_observer_step(&obs, &in, &out);
        in = clean(0.0f, 0.0f, 0.0f);
        (void)mrobs_observer_step(&obs, &in, &out); /* v = 0.1 from here on */
        V = out.x[MROBS_X_V];
        z0 = out.x[MROBS_X_Z];
        CHECK(fabs(V - 0.1) < 1e-6, "V = %.9g", V);
        for (k = 1; k <= 600u; ++k) {
            const double tk = 1e-3 * (double)k;
            const double zx = zu * tanh(A * V * tk / zu + atanh(z0 / zu));
            (void)mrobs_observer_step(&obs, &in, &out);
            maxerr_z = fmax(maxerr_z, fabs((double)out.x[MROBS_X_Z] - zx));
        }
        CHECK(maxerr_z < 0.01 * zu, "z vs tanh solution: max err %.3g (zu %.3g)", maxerr_z, zu);
        CHECK(fabs((double)out.x[MROBS_X_Z] - zu) < 1e-4, "z -> zu: %.6g", (double)out.x[MROBS_X_Z]);
        test_printf("prediction: |v err| %.2g, |x1 err| %.2g, |z err| %.2g (zu %.3g)\n", maxerr_v, maxerr_x1,
               maxerr_z, zu);
    }

    /* Form 2 (exact implicit Euler z step): the same tanh solution within the same 1 % (implicit
     * Euler is first order too), and z- solves z- = z + Ts g(vm, z-) to float rounding, also for a
     * law 1e7 times stiffer (gamma Ts |v| z_max ~ 1e3), where form 1's step is not contractive. */
    t.form = MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z;
    test_table_seal(&t);
    CHECK(mrobs_observer_init(&obs, &t) == MROBS_OK, "form 2 table");
    CHECK(mrobs_observer_set_acquisition(&obs, 0.0f) == MROBS_OK, "acquisition off: the plain step");
    {
        mrobs_input_t in = clean(0.0f, 0.0f, 0.0f);
        const double A = t.A, zu = sqrt(t.A / (2.0 * t.gamma_per_m2));
        double z0, V, err2 = 0.0;
        (void)mrobs_observer_step(&obs, &in, &out);
        in = clean(50.0f, -50.0f, 0.0f);
        (void)mrobs_observer_step(&obs, &in, &out);
        in = clean(0.0f, 0.0f, 0.0f);
        (void)mrobs_observer_step(&obs, &in, &out);
        V = out.x[MROBS_X_V];
        z0 = out.x[MROBS_X_Z];
        for (k = 1; k <= 600u; ++k) {
            const double tk = 1e-3 * (double)k;
            const double zx = zu * tanh(A * V * tk / zu + atanh(z0 / zu));
            const double zprev = out.x[MROBS_X_Z];
            double g;
            (void)mrobs_observer_step(&obs, &in, &out);
            err2 = fmax(err2, fabs((double)out.x[MROBS_X_Z] - zx));
            /* residual of the implicit equation at the float result (vm = V here) */
            g = A * V - t.gamma_per_m2 * fabs(V) * out.x[MROBS_X_Z] * fabs((double)out.x[MROBS_X_Z]) -
                t.beta_per_m2 * V * (double)out.x[MROBS_X_Z] * (double)out.x[MROBS_X_Z];
            CHECK(fabs((double)out.x[MROBS_X_Z] - zprev - 1e-3 * g) < 1e-6 * zu, "form 2 residual at k %u",
                  (unsigned)k);
        }
        CHECK(err2 < 0.01 * zu, "form 2 z vs tanh solution: max err %.3g (zu %.3g)", err2, zu);
        test_printf("prediction form 2: |z err| %.2g (zu %.3g)\n", err2, zu);
    }
    {
        /* stiff law, z in metres: A 1, gamma 1.4e9, beta -1.39e9 (z_max ~ 0.3 mm) */
        mrobs_input_t in = clean(0.0f, 0.0f, 0.0f);
        double worst = 0.0, zmax_seen = 0.0;
        t.A = 1.0f;
        t.gamma_per_m2 = 1.4e9f;
        t.beta_per_m2 = -1.39e9f;
        t.state_min[MROBS_X_Z] = -1e-3f;
        t.state_max[MROBS_X_Z] = 1e-3f;
        test_table_seal(&t);
        CHECK(mrobs_observer_init(&obs, &t) == MROBS_OK, "stiff form 2 table");
        CHECK(mrobs_observer_set_acquisition(&obs, 0.0f) == MROBS_OK, "acquisition off: the plain step");
        for (k = 0; k < 400u; ++k) {
            /* v swings +-0.2 m/s: a_rel = +-100 m/s^2 in the pattern + + - - - - + + (8 ms) */
            const uint32_t ph = k % 8u;
            const float a = (ph < 2u || ph >= 6u) ? 50.0f : -50.0f;
            const double zprev = obs.x[MROBS_X_Z];
            const double vprev = obs.x[MROBS_X_V];
            double vm, zp, g;
            in = clean(a, -a, 0.0f);
            (void)mrobs_observer_step(&obs, &in, &out);
            vm = 0.5 * (vprev + (double)out.x[MROBS_X_V]);
            zp = out.x[MROBS_X_Z];
            g = 1.0 * vm - 1.4e9 * fabs(vm) * zp * fabs(zp) + 1.39e9 * vm * zp * zp;
            worst = fmax(worst, fabs(zp - zprev - 1e-3 * g) / (fabs(zprev) + 1e-3 * fabs(vm)));
            zmax_seen = fmax(zmax_seen, fabs(zp));
        }
        CHECK(worst < 1e-4, "stiff form 2 implicit residual %.3g", worst);
        CHECK(zmax_seen < sqrt(1.0 / (1.4e9 - 1.39e9)) * 1.0001, "stiff form 2 |z| %.3g bounded", zmax_seen);
        test_printf("prediction form 2 stiff: residual %.2g, max |z| %.3g m\n", worst, zmax_seen);
    }
}

/* ---------------------------------------------------------------------- acquisition phase */
static void test_acquisition(void)
{
    /* gain_acq for the first acq_samples steps, then gain (gain_table.h step 4). Reference:
     * a table that has gain_acq's values as its steady gains must give bit-identical outputs for
     * those steps; afterwards the zero steady gains leave the pure prediction (step 2, recomputed
     * here with the same float operations). DEGRADED lasts max(2 s, acquisition). */
    mrobs_gain_table_t ta, tb;
    mrobs_observer_t oa, ob;
    mrobs_output_t outa, outb;
    uint32_t k, j, s, same = 1u, pred_ok = 1u, degraded_ok = 1u;
    test_table_make(&tb, 4u); /* steady gains K, no acquisition */
    ta = tb;
    for (j = 0; j < MROBS_N_VERTICES; ++j) {
        for (s = 0; s < MROBS_MAX_STATES; ++s) {
            ta.gain_acq[j][s] = tb.gain[j][s];
            ta.gain[j][s] = 0.0f;
        }
    }
    ta.acq_samples = 3000u;
    test_table_seal(&ta);
    CHECK(mrobs_observer_init(&oa, &ta) == MROBS_OK, "acquisition table");
    CHECK(mrobs_observer_init(&ob, &tb) == MROBS_OK, "steady table");
    /* the table's phases alone (the Kalman acquisition is tested in test_kalman_acquisition) */
    CHECK(mrobs_observer_set_acquisition(&oa, 0.0f) == MROBS_OK && mrobs_observer_set_acquisition(&ob, 0.0f) == MROBS_OK,
          "Kalman acquisition off");
    for (k = 0; k < 3500u; ++k) {
        const float as = 0.8f * sinf(0.013f * (float)k) + 0.05f, au = -1.5f * sinf(0.021f * (float)k);
        mrobs_input_t in = clean(as, au, (k > 1500u) ? 0.6f : 0.0f);
        const float v0 = oa.x[MROBS_X_V], b0 = oa.x[MROBS_X_B], ap = oa.am_prev_mps2;
        (void)mrobs_observer_step(&oa, &in, &outa);
        (void)mrobs_observer_step(&ob, &in, &outb);
        if (k < 3000u) {
            same &= (uint32_t)(memcmp(outa.x, outb.x, sizeof outa.x) == 0);
        } else {
            const float vp = v0 + oa.half_Ts_s * ((ap - b0) + ((as - au) - b0));
            /* a few ulps: this test file is not built with -ffp-contract=off (the ARM compiler may
             * fuse the multiply-add here), the firmware is */
            pred_ok &= (uint32_t)(fabsf(vp - outa.x[MROBS_X_V]) <= 4.0f * 1.2e-7f * (fabsf(vp) + 1e-3f));
        }
        /* samples_since_init after this step = k + 1; DEGRADED (warm-up) up to 3000 */
        degraded_ok &= (uint32_t)((outa.status == MROBS_STATUS_DEGRADED) == (k + 1u <= 3000u));
        degraded_ok &= (uint32_t)((outb.status == MROBS_STATUS_DEGRADED) == (k + 1u <= 2000u));
    }
    CHECK(same != 0u, "acquisition phase runs gain_acq (bit-identical to a steady table of those gains)");
    CHECK(pred_ok != 0u, "after the phase the steady (zero) gains run: pure prediction");
    CHECK(degraded_ok != 0u, "warm-up = max(2 s, acquisition phase)");
    /* re-initialisation (INVALID, then data back) starts a new acquisition phase */
    for (k = 0; k < 60u; ++k) {
        mrobs_input_t in = clean(0.0f, 0.0f, 0.0f);
        in.valid_flags = 0u;
        (void)mrobs_observer_step(&oa, &in, &outa);
    }
    {
        mrobs_input_t in = clean(0.1f, 0.0f, 0.0f);
        (void)mrobs_observer_step(&oa, &in, &outa);
        CHECK((outa.flags & MROBS_F_REINIT) != 0u && outa.samples_since_init == 1u, "re-init after INVALID");
        /* b changes only through a gain (the prediction holds it): the zero steady gains would
         * leave it exactly 0 */
        CHECK(fabsf(outa.x[MROBS_X_B]) > 0.0f, "acquisition gains act again after re-init");
    }
    test_printf("acquisition: phase %u samples, gains switch and warm-up checked\n", (unsigned)ta.acq_samples);
}

/* Kalman acquisition (observer.h): the first round(MROBS_ACQ_S / Ts) steps after a (re)init use
 * the Kalman gain of the step. Reference: data generated by the test table's own model (gain_table.h
 * step 2 in double, no noise, b = 0) from a moving state, x1 = 8 mm, v = 0.15 m/s, z = 0.4 z_max, the
 * observer started at x = 0 like after an outage. This car is weakly damped (c0 / m_s = 2.5 /s) and
 * its z spans metres (alpha z ~ 0.3 m/s^2 of output), so the start is slower than on gains/default's
 * damper: measured largest |v error| 0.5-1.5 s after the start 0.38 mm/s with the acquisition (it
 * ends at 0.4 s; 1.46 mm/s with the earlier prior P0_v = 0.1 m/s), 13.4 mm/s without it. Bars:
 * 1 mm/s with it (the acquisition ends at 0.4 s, so this is what it handed over, still being
 * pulled in by the test table's gains), more than five times that without it (the test sees the
 * difference). */
/* The perfect-model plant of the acquisition tests: the relative acceleration a of a 1.7 Hz + 9 Hz
 * motion, stepped exactly like the core's prediction (trapezoid, linearly implicit Bouc-Wen, in
 * double). Advances *p by sample k and returns the sprung acceleration; *a_out = a. */
typedef struct {
    double x1, v, z, a_prev;
} pm_plant_t;

static pm_plant_t pm_plant_start(const mrobs_gain_table_t *t)
{
    pm_plant_t p;
    p.x1 = 0.008;
    p.v = 0.15;
    p.z = 0.4 * (double)t->state_max[MROBS_X_Z];
    p.a_prev = 0.0;
    return p;
}

static double pm_plant_step(const mrobs_gain_table_t *t, pm_plant_t *p, uint32_t k, double *a_out)
{
    const double Ts = (double)t->Ts_s;
    const double tk = Ts * (double)k;
    const double a = -1.2 * sin(2.0 * 3.14159265358979 * 1.7 * tk) + 0.6 * cos(2.0 * 3.14159265358979 * 9.0 * tk);
    const double ap = (k == 0u) ? a : p->a_prev;
    const double vn = p->v + 0.5 * Ts * (ap + a);
    const double vm = 0.5 * (p->v + vn);
    const double A = (double)t->A, gm = (double)t->gamma_per_m2, bt = (double)t->beta_per_m2;
    const double g = A * vm - gm * fabs(vm) * p->z * fabs(p->z) - bt * vm * p->z * p->z;
    const double j2 = -2.0 * gm * fabs(vm) * fabs(p->z) - 2.0 * bt * vm * p->z;
    p->x1 = p->x1 + 0.5 * Ts * (p->v + vn);
    p->v = vn;
    p->z = p->z + Ts * g / (1.0 - Ts * j2);
    p->a_prev = a;
    *a_out = a;
    return -(((double)t->k_s_N_per_m + (double)t->k0_N_per_m) * p->x1 + (double)t->c0a_Ns_per_m * p->v +
             (double)t->alpha_a_N_per_m * p->z) /
           (double)t->m_s_kg;
}

static double ka_run(const mrobs_gain_table_t *t, float acq_s, uint32_t n_steps, double *err_after_0_5s,
                     uint32_t *flags_ok)
{
    mrobs_observer_t obs;
    mrobs_output_t out;
    pm_plant_t pl = pm_plant_start(t);
    double worst = 0.0;
    const double Ts = (double)t->Ts_s;
    uint32_t k;
    *flags_ok = 1u;
    CHECK(mrobs_observer_init(&obs, t) == MROBS_OK, "init");
    CHECK(mrobs_observer_set_acquisition(&obs, acq_s) == MROBS_OK, "set acquisition %g s", (double)acq_s);
    for (k = 0; k < n_steps; ++k) {
        double a;
        const double as = pm_plant_step(t, &pl, k, &a);
        const double v = pl.v;
        mrobs_input_t in;
        in = clean((float)as, (float)(as - a), 0.0f);
        (void)mrobs_observer_step(&obs, &in, &out);
        if ((double)(k + 1u) * Ts >= 0.5) {
            worst = fmax(worst, fabs((double)out.v_rel_mps - v));
        }
        /* ACQUIRING exactly on steps 1 .. acq, b never corrected then (it starts at 0) */
        *flags_ok &= (uint32_t)(((out.flags & MROBS_F_ACQUIRING) != 0u) == (k < obs.acq_kf_samples));
        if (k < obs.acq_kf_samples) {
            *flags_ok &= (uint32_t)(bits_of(out.x[MROBS_X_B]) == 0u);
        }
    }
    *err_after_0_5s = worst;
    return worst;
}

static void test_kalman_acquisition(void)
{
    mrobs_gain_table_t t;
    mrobs_observer_t obs, before;
    mrobs_output_t out;
    mrobs_input_t in = clean(0.1f, 0.0f, 0.0f);
    double e_on, e_off;
    uint32_t f_on, f_off, form;
    for (form = 1u; form <= 2u; ++form) {
        test_table_make(&t, 4u);
        t.form = form;
        test_table_seal(&t);
        (void)ka_run(&t, MROBS_ACQ_S, 1500u, &e_on, &f_on);
        (void)ka_run(&t, 0.0f, 1500u, &e_off, &f_off);
        CHECK(e_on < 1e-3, "form %u: |v error| 0.5-1.5 s with the acquisition %.3g m/s", (unsigned)form, e_on);
        CHECK(e_off > 5.0 * 1e-3, "form %u: without it %.3g m/s (the test must see the difference)",
              (unsigned)form, e_off);
        CHECK(f_on == 1u && f_off == 1u, "form %u: ACQUIRING flag and b held during the acquisition", (unsigned)form);
        test_printf("kalman acquisition form %u: largest |v error| 0.5-1.5 s %.3g mm/s (off: %.3g mm/s)\n", (unsigned)form,
                    1e3 * e_on, 1e3 * e_off);
    }

    /* setter contract: refusals leave obs unchanged */
    test_table_make(&t, 4u);
    CHECK(mrobs_observer_set_acquisition(NULL, 0.1f) == MROBS_ERR_NULL, "NULL obs");
    memset(&obs, 0, sizeof obs);
    CHECK(mrobs_observer_set_acquisition(&obs, 0.1f) == MROBS_ERR_NULL, "not initialised");
    CHECK(mrobs_observer_init(&obs, &t) == MROBS_OK, "init");
    before = obs;
    CHECK(mrobs_observer_set_acquisition(&obs, float_of(0x7FC00000u)) == MROBS_ERR_RANGE, "NaN");
    CHECK(mrobs_observer_set_acquisition(&obs, -1e-3f) == MROBS_ERR_RANGE, "negative");
    CHECK(mrobs_observer_set_acquisition(&obs, MROBS_WARMUP_S * 1.001f) == MROBS_ERR_RANGE, "beyond the warm-up");
    CHECK(memcmp(&obs, &before, sizeof obs) == 0, "refusals leave obs unchanged");
    CHECK(mrobs_observer_set_acquisition(&obs, MROBS_WARMUP_S) == MROBS_OK && obs.acq_kf_samples == 2000u,
          "the whole warm-up");
    (void)mrobs_observer_step(&obs, &in, &out);
    before = obs;
    CHECK(mrobs_observer_set_acquisition(&obs, 0.0f) == MROBS_ERR_RANGE && memcmp(&obs, &before, sizeof obs) == 0,
          "refused after a step");
}

/* --------------------------------------------------------------------------------- bias */
static void test_bias(void)
{
    /* At rest with a relative-accel offset of 0.1 m/s^2 (accel_unsprung reads -0.1): the
     * 4-state observer must attribute it to b and keep v near 0; the 3-state one cannot. */
    mrobs_gain_table_t t;
    mrobs_observer_t obs;
    mrobs_output_t out;
    uint32_t k;
    test_table_make(&t, 4u);
    (void)mrobs_observer_init(&obs, &t);
    for (k = 0; k < 60000u; ++k) {
        mrobs_input_t in = clean(0.0f, -0.1f, 0.0f);
        (void)mrobs_observer_step(&obs, &in, &out);
    }
    test_printf("bias: b %.5f m/s^2, v %.3g m/s after 60 s\n", (double)out.x[MROBS_X_B], (double)out.v_rel_mps);
    CHECK(fabsf(out.x[MROBS_X_B] - 0.1f) < 0.005f, "b = %g", (double)out.x[MROBS_X_B]);
    CHECK(fabsf(out.v_rel_mps) < 1e-3f, "v = %g", (double)out.v_rel_mps);
}

/* ------------------------------------------------------------------ start-up bias estimate */
/* The core on a perfect-model plant (ka_run's: trapezoid and linearly implicit Bouc-Wen in double,
 * form 1) in motion from power-up, whose measured relative acceleration carries bias_mps2
 * (accel_unsprung reads bias_mps2 low). window_s < 0: the init default; poke_b: the observer starts
 * from b = poke_b (set in the struct before the first step, the finite-difference reference of S).
 * Runs n_steps; *obs_out is the observer after them; returns the largest |v error| over
 * [1.0, 1.5) s and counts the samples flagged MROBS_F_BIAS_ESTIMATED (the last one's index in *at). */
static double ls_run(const mrobs_gain_table_t *t, float window_s, double bias_mps2, float poke_b,
                     uint32_t n_steps, uint32_t reject_unsprung_every, mrobs_observer_t *obs_out,
                     uint32_t *n_flagged, uint32_t *at)
{
    mrobs_observer_t obs;
    mrobs_output_t out;
    pm_plant_t pl = pm_plant_start(t);
    double worst = 0.0;
    const double Ts = (double)t->Ts_s;
    uint32_t k;
    *n_flagged = 0u;
    *at = 0u;
    CHECK(mrobs_observer_init(&obs, t) == MROBS_OK, "init");
    if (window_s >= 0.0f) {
        CHECK(mrobs_observer_set_bias_estimate(&obs, window_s) == MROBS_OK, "set bias estimate %g s",
              (double)window_s);
    }
    obs.x[MROBS_X_B] = poke_b;
    for (k = 0; k < n_steps; ++k) {
        double a;
        const double as = pm_plant_step(t, &pl, k, &a);
        const double tk = Ts * (double)k;
        const double v = pl.v;
        mrobs_input_t in;
        in = clean((float)as, (float)(as - a - bias_mps2), 0.0f);
        if ((reject_unsprung_every != 0u) && ((k % reject_unsprung_every) != 0u) && (k > 0u)) {
            in.valid_flags &= ~MROBS_IN_UNSPRUNG_OK;
        }
        (void)mrobs_observer_step(&obs, &in, &out);
        if ((out.flags & MROBS_F_BIAS_ESTIMATED) != 0u) {
            *n_flagged += 1u;
            *at = k;
        }
        if ((tk >= 1.0) && (tk < 1.5)) {
            worst = fmax(worst, fabs((double)out.v_rel_mps - v));
        }
    }
    *obs_out = obs;
    return worst;
}

static void test_bias_estimate(void)
{
    mrobs_gain_table_t t, t3;
    mrobs_observer_t a, b, c, before;
    mrobs_output_t out;
    mrobs_input_t in = clean(0.1f, 0.0f, 0.0f);
    uint32_t nf, at, form, s;
    const double bias = 0.1; /* the worst relative bias: +0.05 sprung, -0.05 unsprung */
    for (form = 1u; form <= 2u; ++form) {
        double e_on, e_off, e_nobias_on, e_nobias_off, d_est;
        test_table_make(&t, 4u);
        t.form = form;
        test_table_seal(&t);
        /* 1. a planted bias is found and removed at the window's end (sample 1000: flag at k = 999) */
        e_on = ls_run(&t, -1.0f, bias, 0.0f, 1500u, 0u, &a, &nf, &at);
        d_est = (double)a.bias_ls.delta_mps2;
        CHECK(nf == 1u && at == 999u, "form %u: applied once at the window's end (%u times, last at %u)",
              (unsigned)form, (unsigned)nf, (unsigned)at);
        CHECK(a.bias_ls.applied == 1u && fabs((double)a.bias_ls.delta_mps2 - bias) < 0.02 * bias,
              "form %u: estimate %.5f m/s^2 against the planted %.3f (2 %%)", (unsigned)form,
              (double)a.bias_ls.delta_mps2, bias);
        CHECK(fabs((double)a.bias_ls.delta_mps2) > (double)MROBS_BIAS_LS_T * sqrt((double)a.bias_ls.var_m2ps4),
              "form %u: significant", (unsigned)form);
        e_off = ls_run(&t, 0.0f, bias, 0.0f, 1500u, 0u, &b, &nf, &at);
        CHECK(nf == 0u && b.bias_ls.applied == 0u, "form %u: window 0 s: off", (unsigned)form);
        /* the planted bias integrates to ~0.1 m/s within the first second with the slow certified
         * gains; after the correction what is left is the linearisation's remainder */
        CHECK(e_on < 2e-3 && e_off > 10.0 * e_on, "form %u: |v error| 1-1.5 s %.3g m/s with it, %.3g without",
              (unsigned)form, e_on, e_off);
        /* 2. no bias: not applied, and the run is bit-identical to the run without the estimate */
        e_nobias_on = ls_run(&t, -1.0f, 0.0, 0.0f, 1500u, 0u, &a, &nf, &at);
        e_nobias_off = ls_run(&t, 0.0f, 0.0, 0.0f, 1500u, 0u, &b, &nf, &at);
        CHECK(a.bias_ls.applied == 0u && memcmp(a.x, b.x, sizeof a.x) == 0 && bits_of((float)e_nobias_on) == bits_of((float)e_nobias_off),
              "form %u: no bias: not applied (d = %.3g m/s^2, t = %.2f), state bit-identical", (unsigned)form,
              (double)a.bias_ls.delta_mps2,
              (a.bias_ls.var_m2ps4 > 0.0f) ? (double)a.bias_ls.delta_mps2 / sqrt((double)a.bias_ls.var_m2ps4) : 0.0);
        /* 3. the sensitivity S = dx/db0 against a finite difference of two runs without the
         *    estimate (b0 = 0 and b0 = eps), before the window ends; on the bias-free run, whose
         *    innovations are ~0 after the acquisition: S leaves out the change of the blended gain
         *    with the state (times r), second order where the fit is made */
        (void)ls_run(&t, -1.0f, 0.0, 0.0f, 999u, 0u, &a, &nf, &at);
        (void)ls_run(&t, 0.0f, 0.0, 0.0f, 999u, 0u, &b, &nf, &at);
        (void)ls_run(&t, 0.0f, 0.0, 1e-3f, 999u, 0u, &c, &nf, &at);
        /* tolerances: the difference of two float32 runs carries their rounding noise, largest on
         *    z (measured 0.4, 0.02, 2.2-2.4, 0.01 % with eps = 1e-3 m/s^2; with eps = 1e-4 the z figure
         *    grows to 13-69 %: rounding, not the linearisation, limits it) */
        for (s = 0u; s < MROBS_MAX_STATES; ++s) {
            static const double tol[MROBS_MAX_STATES] = {0.01, 0.01, 0.05, 0.01};
            const double fd = ((double)c.x[s] - (double)b.x[s]) / (double)1e-3f;
            const double an = (double)a.bias_ls.S[s];
            test_printf("  S[%u] %.6g, finite difference %.6g (%.2f %%)\n", (unsigned)s, an, fd, 100.0 * fabs(an - fd) / fabs(fd));
            CHECK(fabs(an - fd) <= tol[s] * fabs(fd), "form %u: S[%u] %.6g against the finite difference %.6g",
                  (unsigned)form, (unsigned)s, an, fd);
        }
        test_printf("start-up bias estimate form %u: d %.5f m/s^2 (planted %.3f), |v error| 1-1.5 s %.3g mm/s "
                    "(off: %.3g mm/s); S = %.4g s^2, %.4g s, %.4g s^2, %.4g\n",
                    (unsigned)form, d_est, bias, 1e3 * e_on, 1e3 * e_off,
                    (double)a.bias_ls.S[0], (double)a.bias_ls.S[1], (double)a.bias_ls.S[2], (double)a.bias_ls.S[3]);
    }
    /* 4. fewer than half of the window's samples clean: not applied */
    test_table_make(&t, 4u);
    (void)ls_run(&t, -1.0f, bias, 0.0f, 1500u, 3u, &a, &nf, &at);
    CHECK(nf == 0u, "two thirds of the samples rejected: not applied");
    CHECK(a.bias_ls.applied == 0u && a.bias_ls.clean == 334u, "... %u clean", (unsigned)a.bias_ls.clean);
    (void)ls_run(&t, -1.0f, bias, 0.0f, 1500u, 2u, &a, &nf, &at);
    CHECK(nf == 1u && a.bias_ls.clean == 500u, "half of them: applied (%u clean, d = %.4f m/s^2)", (unsigned)a.bias_ls.clean,
          (double)a.bias_ls.delta_mps2);
    /* 5. off where b is known or absent: after a warm start, with a 3-state table */
    CHECK(mrobs_observer_init(&a, &t) == MROBS_OK && mrobs_observer_warm_start(&a, 0.02f) == MROBS_OK &&
              a.bias_ls.active == 0u,
          "warm start: off");
    CHECK(mrobs_observer_set_bias_estimate(&a, 1.0f) == MROBS_OK && a.bias_ls.active == 0u,
          "warm start, then the setter: still off");
    test_table_make(&t3, 3u);
    CHECK(mrobs_observer_init(&a, &t3) == MROBS_OK && a.bias_ls.active == 0u, "3-state table: off");
    /* 6. setter contract: refusals leave obs unchanged; the window in whole blocks */
    CHECK(mrobs_observer_set_bias_estimate(NULL, 0.5f) == MROBS_ERR_NULL, "NULL obs");
    memset(&a, 0, sizeof a);
    CHECK(mrobs_observer_set_bias_estimate(&a, 0.5f) == MROBS_ERR_NULL, "not initialised");
    CHECK(mrobs_observer_init(&a, &t) == MROBS_OK && a.bias_ls.active == 1u &&
              a.bias_ls_block_samples * MROBS_BIAS_LS_BLOCKS == 1000u,
          "init: on, %u samples per block", (unsigned)a.bias_ls_block_samples);
    before = a;
    CHECK(mrobs_observer_set_bias_estimate(&a, float_of(0x7FC00000u)) == MROBS_ERR_RANGE, "NaN");
    CHECK(mrobs_observer_set_bias_estimate(&a, -1e-3f) == MROBS_ERR_RANGE, "negative");
    CHECK(mrobs_observer_set_bias_estimate(&a, MROBS_WARMUP_S * 1.001f) == MROBS_ERR_RANGE, "beyond the warm-up");
    CHECK(memcmp(&a, &before, sizeof a) == 0, "refusals leave obs unchanged");
    CHECK(mrobs_observer_set_bias_estimate(&a, 0.5f) == MROBS_OK && a.bias_ls_block_samples == 50u, "0.5 s: 50 per block");
    CHECK(mrobs_observer_set_bias_estimate(&a, 0.0f) == MROBS_OK && a.bias_ls.active == 0u, "0 s: off");
    (void)mrobs_observer_step(&a, &in, &out);
    before = a;
    CHECK(mrobs_observer_set_bias_estimate(&a, 1.0f) == MROBS_ERR_RANGE && memcmp(&a, &before, sizeof a) == 0,
          "refused after a step");
}

static int run(int argc, const char **argv)
{
    const char *g = (argc > 1) ? argv[1] : "all";
    int all = strcmp(g, "all") == 0;
    int ran = 0;
    if (all || strcmp(g, "api") == 0) { test_api(); ran = 1; }
    if (all || strcmp(g, "tables") == 0) { test_tables(); ran = 1; }
    if (all || strcmp(g, "samples") == 0) { test_samples(); ran = 1; }
    if (all || strcmp(g, "status") == 0) { test_status(); test_restart_keeps_bias(); test_warm_start(); ran = 1; }
    if (all || strcmp(g, "outage") == 0) { test_outage_limits(); test_gap_closure(); test_gap_slopes(); test_gap_error_sd(); ran = 1; }
    if (all || strcmp(g, "bounds") == 0) { test_bounds(); ran = 1; }
    if (all || strcmp(g, "fuzz") == 0) {
        test_fuzz((argc > 2) ? (uint32_t)strtoul(argv[2], NULL, 10) : 2000000u);
        ran = 1;
    }
    if (all || strcmp(g, "prediction") == 0) { test_prediction(); ran = 1; }
    if (all || strcmp(g, "bias") == 0) { test_bias(); test_bias_estimate(); ran = 1; }
    if (all || strcmp(g, "acquisition") == 0) { test_acquisition(); test_kalman_acquisition(); ran = 1; }
    if (!ran) {
        test_printf("unknown group '%s'\n", g);
        return 2;
    }
    test_printf("%s: %d checks, %d failures\n", g, g_checks, g_failures);
    return g_failures == 0 ? 0 : 1;
}

#ifdef __arm__
#include "mrobs/qemu_mps2.h"
int main(void)
{
    const char *argv[3];
    int argc = (int)mrobs_qemu_argc();
    argv[0] = "mrobs_test_core";
    argv[1] = (argc > 1) ? mrobs_qemu_argv(1u) : "all";
    argv[2] = (argc > 2) ? mrobs_qemu_argv(2u) : NULL;
    return run(argc > 3 ? 3 : (argc < 2 ? 2 : argc), argv);
}
#else
int main(int argc, char **argv)
{
    return run(argc, (const char **)argv);
}
#endif
