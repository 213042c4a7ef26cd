/*
 * Unit tests of the baseline estimators (firmware/baselines): API and configuration checks,
 * bad-input handling (rejection, counting, INVALID and re-initialisation), and a fuzz run on
 * random bit patterns (no NaN/Inf output ever, counters match an independent count).
 *
 *   mrobs_test_baselines api|inputs|invalid|bias|fuzz [steps]
 *
 * Runs natively (host., asan.) and under QEMU on the Cortex-M4F (arm.). Exit 0 = pass; each
 * failure prints "FAIL <file>:<line>: <condition>" and the test exits 1.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mrobs/baselines.h"
#include "mrobs/observer.h"
#include "mrobs_gains_default.h"

#ifdef MROBS_TEST_ON_QEMU
#include "mrobs/qemu_mps2.h"
#endif

static int g_fail = 0;

static void report(const char *file, int line, const char *cond)
{
#ifdef MROBS_TEST_ON_QEMU
    mrobs_semihost_write0("FAIL ");
    mrobs_semihost_write0(file);
    mrobs_semihost_write0(":");
    mrobs_semihost_write_i32((int32_t)line);
    mrobs_semihost_write0(": ");
    mrobs_semihost_write0(cond);
    mrobs_semihost_write0("\n");
#else
    fprintf(stderr, "FAIL %s:%d: %s\n", file, line, cond);
#endif
    g_fail = 1;
}

#define CHECK(c)                              \
    do {                                      \
        if (!(c)) {                           \
            report(__FILE__, __LINE__, #c);   \
        }                                     \
    } while (0)

static int finite_f(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return (u & 0x7F800000u) != 0x7F800000u;
}

static float f_from_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static uint32_t xorshift32(uint32_t *s)
{
    uint32_t x = *s;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    *s = x;
    return x;
}

static mrobs_input_t good_input(float as, float au, float cmd)
{
    mrobs_input_t in;
    in.accel_sprung_mps2 = as;
    in.accel_unsprung_mps2 = au;
    in.current_cmd_A = cmd;
    in.current_meas_A = 0.0f;
    in.valid_flags = MROBS_IN_REQUIRED;
    return in;
}

/* ---------------------------------------------------------------------------------------- api */
static void test_api(void)
{
    mrobs_ekf_config_t c, bad;
    mrobs_hpf_config_t hc, hbad;
    mrobs_ekf_t e;
    mrobs_hpf_t h;
    mrobs_ekf_output_t eo;
    mrobs_hpf_output_t ho;
    mrobs_input_t in = good_input(0.0f, 0.0f, 0.0f);
    mrobs_gain_table_t t = mrobs_gains_default;

    CHECK(mrobs_ekf_config_from_table(NULL, &mrobs_gains_default, 0.03f, 0.03f) == MROBS_ERR_NULL);
    CHECK(mrobs_ekf_config_from_table(&c, NULL, 0.03f, 0.03f) == MROBS_ERR_NULL);
    CHECK(mrobs_ekf_config_from_table(&c, &mrobs_gains_default, 0.0f, 0.03f) == MROBS_ERR_RANGE);
    CHECK(mrobs_ekf_config_from_table(&c, &mrobs_gains_default, 0.03f, -1.0f) == MROBS_ERR_RANGE);
    CHECK(mrobs_ekf_config_from_table(&c, &mrobs_gains_default, f_from_bits(0x7FC00000u), 0.0f) ==
          MROBS_ERR_RANGE);
    t.m_s_kg = 401.0f; /* CRC no longer matches: the table check of the core refuses it */
    CHECK(mrobs_ekf_config_from_table(&c, &t, 0.03f, 0.03f) == MROBS_ERR_CRC);
    CHECK(mrobs_hpf_config_from_table(&hc, &t) == MROBS_ERR_CRC);
    CHECK(mrobs_ekf_config_from_table(&c, &mrobs_gains_default, 0.03f, 0.03f) == MROBS_OK);
    CHECK(c.m_s_kg == mrobs_gains_default.m_s_kg); /* the model is the table's */
    CHECK(c.q_z_m > 0.0f && c.state_max[MROBS_X_V] >= 5.0f && c.state_max[MROBS_X_Z] == mrobs_gains_default.state_max[MROBS_X_Z]);

    CHECK(mrobs_ekf_init(NULL, &c) == MROBS_ERR_NULL);
    CHECK(mrobs_ekf_init(&e, NULL) == MROBS_ERR_NULL);
    CHECK(mrobs_ekf_step(&e, &in, &eo) == MROBS_STATUS_INVALID); /* failed init: unusable */
    CHECK(eo.v_rel_mps == 0.0f && eo.status == MROBS_STATUS_INVALID);
    bad = c;
    bad.gamma_per_m2 = f_from_bits(0x7F800000u);
    CHECK(mrobs_ekf_init(&e, &bad) == MROBS_ERR_NONFINITE);
    bad = c;
    bad.beta_per_m2 = 2.0f * c.gamma_per_m2; /* |beta| > gamma: z unbounded, J2 > 0 possible */
    CHECK(mrobs_ekf_init(&e, &bad) == MROBS_ERR_RANGE);
    bad = c;
    bad.state_min[1] = 0.1f; /* initial state 0 outside the box */
    CHECK(mrobs_ekf_init(&e, &bad) == MROBS_ERR_RANGE);
    bad = c;
    bad.noise_sprung_mps2 = 0.0f; /* R = 0 */
    CHECK(mrobs_ekf_init(&e, &bad) == MROBS_ERR_RANGE);
    bad = c;
    bad.p0_sd[2] = 0.0f;
    CHECK(mrobs_ekf_init(&e, &bad) == MROBS_ERR_RANGE);
    bad = c;
    bad.invalid_after_samples = 0u;
    CHECK(mrobs_ekf_init(&e, &bad) == MROBS_ERR_RANGE);
    bad = c;
    bad.n_states = 5u;
    CHECK(mrobs_ekf_init(&e, &bad) == MROBS_ERR_RANGE);
    bad = c;
    bad.n_states = 4u;
    bad.p0_sd[MROBS_X_B] = f_from_bits(0x7FC00000u); /* checked only when the row is used */
    CHECK(mrobs_ekf_init(&e, &bad) == MROBS_ERR_NONFINITE);
    bad.p0_sd[MROBS_X_B] = 0.1f;
    bad.q_b_mps2 = -1.0f;
    CHECK(mrobs_ekf_init(&e, &bad) == MROBS_ERR_RANGE);
    CHECK(c.n_states == 3u && c.state_max[MROBS_X_B] > 0.0f && c.state_min[MROBS_X_B] < 0.0f);
    CHECK(mrobs_ekf_init(&e, &c) == MROBS_OK);
    CHECK(mrobs_ekf_step(NULL, &in, &eo) == MROBS_STATUS_INVALID);
    CHECK(mrobs_ekf_step(&e, NULL, &eo) == MROBS_STATUS_INVALID);
    CHECK(mrobs_ekf_step(&e, &in, NULL) == MROBS_STATUS_VALID);
    CHECK(mrobs_ekf_step(&e, &in, &eo) == MROBS_STATUS_VALID && eo.samples_since_init == 2u);

    CHECK(mrobs_hpf_config_from_table(&hc, &mrobs_gains_default) == MROBS_OK);
    CHECK(hc.f_block_Hz == MROBS_HPF_DEFAULT_F_BLOCK_HZ && hc.f_leak_Hz == MROBS_HPF_DEFAULT_F_LEAK_HZ);
    CHECK(mrobs_hpf_init(NULL, &hc) == MROBS_ERR_NULL);
    CHECK(mrobs_hpf_init(&h, NULL) == MROBS_ERR_NULL);
    CHECK(mrobs_hpf_step(&h, &in, &ho) == MROBS_STATUS_INVALID);
    hbad = hc;
    hbad.f_leak_Hz = 0.0f;
    CHECK(mrobs_hpf_init(&h, &hbad) == MROBS_ERR_RANGE);
    hbad = hc;
    hbad.f_block_Hz = 300.0f; /* beyond Nyquist/2 */
    CHECK(mrobs_hpf_init(&h, &hbad) == MROBS_ERR_RANGE);
    hbad = hc;
    hbad.Ts_s = f_from_bits(0xFF800000u);
    CHECK(mrobs_hpf_init(&h, &hbad) == MROBS_ERR_NONFINITE);
    CHECK(mrobs_hpf_init(&h, &hc) == MROBS_OK);
    CHECK(mrobs_hpf_step(&h, &in, &ho) == MROBS_STATUS_VALID && ho.v_rel_mps == 0.0f);
}

/* ------------------------------------------------------------------------------------- inputs */
static void test_inputs(void)
{
    mrobs_ekf_config_t c;
    mrobs_hpf_config_t hc;
    mrobs_ekf_t e;
    mrobs_hpf_t h;
    mrobs_ekf_output_t eo;
    mrobs_hpf_output_t ho;
    mrobs_input_t in;
    float v_before;
    CHECK(mrobs_ekf_config_from_table(&c, &mrobs_gains_default, 0.03f, 0.03f) == MROBS_OK);
    CHECK(mrobs_ekf_init(&e, &c) == MROBS_OK);
    CHECK(mrobs_hpf_config_from_table(&hc, &mrobs_gains_default) == MROBS_OK);
    CHECK(mrobs_hpf_init(&h, &hc) == MROBS_OK);

    /* one sample at rest (primes the HPF's DC blocker), then a relative acceleration of 1 m/s^2 */
    {
        int k;
        for (k = 0; k < 10; ++k) {
            in = good_input(0.0f, (k == 0) ? 0.0f : -1.0f, 0.5f);
            (void)mrobs_ekf_step(&e, &in, &eo);
            (void)mrobs_hpf_step(&h, &in, &ho);
        }
    }
    /* out-of-range sprung accel: rejected, counted, no update (gain 0, innovation 0), DEGRADED */
    v_before = eo.v_rel_mps;
    in = good_input(2.0f * mrobs_gains_default.accel_limit_mps2, -1.0f, 0.5f);
    CHECK(mrobs_ekf_step(&e, &in, &eo) == MROBS_STATUS_DEGRADED);
    CHECK((eo.flags & MROBS_F_REJ_SPRUNG) != 0u && eo.innovation_mps2 == 0.0f && eo.gain[1] == 0.0f);
    CHECK(eo.v_rel_mps != v_before); /* prediction continues with the held relative accel */
    CHECK(e.health.rejected_sprung == 1u && e.health.degraded_samples == 1u);
    /* NaN unsprung, flag missing on the command */
    in = good_input(0.0f, f_from_bits(0x7FC00001u), 0.5f);
    in.valid_flags &= ~MROBS_IN_CMD_OK;
    CHECK(mrobs_ekf_step(&e, &in, &eo) == MROBS_STATUS_DEGRADED);
    CHECK((eo.flags & MROBS_F_REJ_UNSPRUNG) != 0u && (eo.flags & MROBS_F_REJ_CMD) != 0u);
    CHECK(e.health.rejected_unsprung == 1u && e.health.rejected_cmd == 1u);
    /* command out of range: clamped and flagged; the modelled current approaches current_max_A */
    {
        int k;
        for (k = 0; k < 200; ++k) {
            in = good_input(0.0f, 0.0f, 50.0f);
            (void)mrobs_ekf_step(&e, &in, &eo);
        }
        CHECK((eo.flags & MROBS_F_CMD_CLAMPED) != 0u && e.health.cmd_clamped == 200u);
        CHECK(eo.current_A <= mrobs_gains_default.current_max_A && eo.current_A > 0.99f * mrobs_gains_default.current_max_A);
    }
    /* measured current: used when flagged and plausible, rejected when implausible */
    in = good_input(0.0f, 0.0f, 1.0f);
    in.current_meas_A = 0.25f;
    in.valid_flags |= MROBS_IN_MEAS_OK;
    (void)mrobs_ekf_step(&e, &in, &eo);
    CHECK(eo.current_A == 0.25f);
    in.current_meas_A = 10.0f;
    CHECK(mrobs_ekf_step(&e, &in, &eo) == MROBS_STATUS_DEGRADED && (eo.flags & MROBS_F_REJ_MEAS) != 0u);

    /* hpf: a rejected sample holds the last relative acceleration (the integral continues) */
    v_before = ho.v_rel_mps;
    in = good_input(f_from_bits(0xFF800000u), -1.0f, 0.0f);
    CHECK(mrobs_hpf_step(&h, &in, &ho) == MROBS_STATUS_DEGRADED);
    CHECK((ho.flags & MROBS_F_REJ_SPRUNG) != 0u && h.health.rejected_sprung == 1u);
    CHECK(ho.v_rel_mps > v_before); /* 1 m/s^2 held */
}

/* ------------------------------------------------------------------------------------ invalid */
static void test_invalid(void)
{
    mrobs_ekf_config_t c;
    mrobs_hpf_config_t hc;
    mrobs_ekf_t e;
    mrobs_hpf_t h;
    mrobs_ekf_output_t eo;
    mrobs_hpf_output_t ho;
    mrobs_input_t in;
    uint32_t k, n_inv = mrobs_gains_default.invalid_after_samples;
    CHECK(mrobs_ekf_config_from_table(&c, &mrobs_gains_default, 0.03f, 0.03f) == MROBS_OK);
    CHECK(mrobs_ekf_init(&e, &c) == MROBS_OK);
    CHECK(mrobs_hpf_config_from_table(&hc, &mrobs_gains_default) == MROBS_OK);
    CHECK(mrobs_hpf_init(&h, &hc) == MROBS_OK);
    for (k = 0u; k < 100u; ++k) {
        in = good_input(0.1f, (k == 0u) ? 0.1f : -2.0f, 0.5f);
        (void)mrobs_ekf_step(&e, &in, &eo);
        (void)mrobs_hpf_step(&h, &in, &ho);
    }
    CHECK(eo.v_rel_mps != 0.0f && ho.v_rel_mps != 0.0f);
    /* n_inv - 1 rejected samples: DEGRADED; the n_inv-th: INVALID with zero outputs */
    for (k = 1u; k <= n_inv; ++k) {
        uint32_t se, sh;
        in = good_input(0.1f, -2.0f, 0.5f);
        in.valid_flags = MROBS_IN_CMD_OK; /* both accelerometers missing */
        se = mrobs_ekf_step(&e, &in, &eo);
        sh = mrobs_hpf_step(&h, &in, &ho);
        if (k < n_inv) {
            CHECK(se == MROBS_STATUS_DEGRADED && sh == MROBS_STATUS_DEGRADED);
        } else {
            CHECK(se == MROBS_STATUS_INVALID && sh == MROBS_STATUS_INVALID);
            CHECK(eo.v_rel_mps == 0.0f && ho.v_rel_mps == 0.0f && eo.x[0] == 0.0f);
        }
    }
    in.valid_flags = 0u;
    CHECK(mrobs_ekf_step(&e, &in, &eo) == MROBS_STATUS_INVALID);
    CHECK(e.health.invalid_samples == 2u);
    /* data back: clean restart from the initial state */
    in = good_input(0.0f, 0.0f, 0.5f);
    CHECK(mrobs_ekf_step(&e, &in, &eo) == MROBS_STATUS_VALID);
    CHECK((eo.flags & MROBS_F_REINIT) != 0u && e.health.reinits == 1u && eo.samples_since_init == 1u);
    CHECK(mrobs_hpf_step(&h, &in, &ho) == MROBS_STATUS_VALID);
    CHECK((ho.flags & MROBS_F_REINIT) != 0u && ho.v_rel_mps == 0.0f);
}

/* --------------------------------------------------------------------------------------- bias */
/* At rest with a constant offset between the accelerometers (a_s = 0, a_u = -0.1 m/s^2, i.e.
 * a_s - a_u = +0.1 m/s^2 that is no motion), the 4-state filter must attribute it to b: the
 * only constant solution of the model with a_s = 0 is x1 = v = z = 0, b = 0.1. The 3-state
 * filter has no such state and must show a velocity offset (what the bench's harsh set sees). */
static void test_bias(void)
{
    mrobs_ekf_config_t c;
    mrobs_ekf_t e3, e4;
    mrobs_ekf_output_t o3, o4;
    uint32_t k;
    CHECK(mrobs_ekf_config_from_table(&c, &mrobs_gains_default, 0.03f, 0.03f) == MROBS_OK);
    CHECK(mrobs_ekf_init(&e3, &c) == MROBS_OK);
    c.n_states = 4u;
    CHECK(mrobs_ekf_init(&e4, &c) == MROBS_OK);
    for (k = 0u; k < 30000u; ++k) {
        const mrobs_input_t in = good_input(0.0f, -0.1f, 0.5f);
        (void)mrobs_ekf_step(&e3, &in, &o3);
        (void)mrobs_ekf_step(&e4, &in, &o4);
    }
    CHECK(o4.x[MROBS_X_B] > 0.099f && o4.x[MROBS_X_B] < 0.101f);
    CHECK(o4.v_rel_mps > -1.0e-3f && o4.v_rel_mps < 1.0e-3f);
    CHECK(o4.p_diag[MROBS_X_B] > 0.0f && o3.p_diag[MROBS_X_B] == 0.0f && o3.x[MROBS_X_B] == 0.0f);
    CHECK(o3.v_rel_mps > 1.0e-3f || o3.v_rel_mps < -1.0e-3f);
}

/* --------------------------------------------------------------------------------------- fuzz */
static void fuzz(uint32_t steps)
{
    mrobs_ekf_config_t c;
    mrobs_hpf_config_t hc;
    mrobs_ekf_t e, eb;
    mrobs_hpf_t h;
    uint32_t seed = 0x9E3779B9u, k;
    uint32_t n_rej_s = 0u, n_rej_u = 0u, n_rej_c = 0u;
    const float lim = mrobs_gains_default.accel_limit_mps2;
    CHECK(mrobs_ekf_config_from_table(&c, &mrobs_gains_default, 0.03f, 0.03f) == MROBS_OK);
    CHECK(mrobs_ekf_init(&e, &c) == MROBS_OK);
    c.n_states = 4u;
    CHECK(mrobs_ekf_init(&eb, &c) == MROBS_OK);
    c.n_states = 3u;
    CHECK(mrobs_hpf_config_from_table(&hc, &mrobs_gains_default) == MROBS_OK);
    CHECK(mrobs_hpf_init(&h, &hc) == MROBS_OK);
    for (k = 0u; k < steps; ++k) {
        mrobs_input_t in;
        mrobs_ekf_output_t eo, ebo;
        mrobs_hpf_output_t ho;
        const uint32_t mode = xorshift32(&seed) & 3u;
        uint32_t s, es, hs;
        if (mode == 0u) { /* raw bit patterns everywhere */
            in.accel_sprung_mps2 = f_from_bits(xorshift32(&seed));
            in.accel_unsprung_mps2 = f_from_bits(xorshift32(&seed));
            in.current_cmd_A = f_from_bits(xorshift32(&seed));
            in.current_meas_A = f_from_bits(xorshift32(&seed));
            in.valid_flags = xorshift32(&seed);
        } else { /* in-range extremes: full-scale accelerations, any command */
            in.accel_sprung_mps2 = lim * ((float)(int32_t)xorshift32(&seed) * 4.656613e-10f);
            in.accel_unsprung_mps2 = lim * ((float)(int32_t)xorshift32(&seed) * 4.656613e-10f);
            in.current_cmd_A = 3.0f * ((float)(xorshift32(&seed) >> 8) * 5.96046448e-8f) - 1.0f;
            in.current_meas_A = 0.0f;
            in.valid_flags = (mode == 1u) ? (xorshift32(&seed) & 0xFu) : MROBS_IN_REQUIRED;
        }
        /* independent count of rejections, from the documented acceptance rule */
        {
            const uint32_t f = in.valid_flags;
            const float as = in.accel_sprung_mps2, au = in.accel_unsprung_mps2;
            if (!((f & MROBS_IN_SPRUNG_OK) && finite_f(as) && as <= lim && as >= -lim)) {
                ++n_rej_s;
            }
            if (!((f & MROBS_IN_UNSPRUNG_OK) && finite_f(au) && au <= lim && au >= -lim)) {
                ++n_rej_u;
            }
            if (!((f & MROBS_IN_CMD_OK) && finite_f(in.current_cmd_A))) {
                ++n_rej_c;
            }
        }
        es = mrobs_ekf_step(&e, &in, &eo);
        (void)mrobs_ekf_step(&eb, &in, &ebo);
        hs = mrobs_hpf_step(&h, &in, &ho);
        CHECK(es <= MROBS_STATUS_INVALID && hs <= MROBS_STATUS_INVALID);
        CHECK(finite_f(eo.v_rel_mps) && finite_f(eo.current_A) && finite_f(eo.innovation_mps2));
        CHECK(finite_f(ho.v_rel_mps));
        CHECK(finite_f(ebo.v_rel_mps) && finite_f(ebo.innovation_mps2));
        for (s = 0u; s < MROBS_EKF_N; ++s) {
            CHECK(finite_f(eo.x[s]) && finite_f(eo.gain[s]) && finite_f(eo.p_diag[s]));
            CHECK(finite_f(ebo.x[s]) && finite_f(ebo.gain[s]) && finite_f(ebo.p_diag[s]));
            CHECK(ebo.x[s] >= c.state_min[s] && ebo.x[s] <= c.state_max[s]);
            CHECK(s == MROBS_X_B ? eo.x[s] == 0.0f : (eo.x[s] >= c.state_min[s] && eo.x[s] <= c.state_max[s]));
        }
        if (g_fail) {
            break;
        }
    }
    CHECK(e.health.rejected_sprung == n_rej_s && e.health.rejected_unsprung == n_rej_u);
    CHECK(e.health.rejected_cmd == n_rej_c && h.health.rejected_sprung == n_rej_s);
    CHECK(e.health.numeric_faults == 0u && h.health.numeric_faults == 0u && eb.health.numeric_faults == 0u);
    CHECK(e.health.samples == steps);
}

int main(int argc, char **argv)
{
    const char *group;
    uint32_t steps = 200000u;
#ifdef MROBS_TEST_ON_QEMU
    (void)argc;
    (void)argv;
    group = mrobs_qemu_argv(1u);
    if (mrobs_qemu_argv(2u) != NULL) {
        steps = (uint32_t)strtoul(mrobs_qemu_argv(2u), NULL, 10);
    }
#else
    group = (argc > 1) ? argv[1] : NULL;
    if (argc > 2) {
        steps = (uint32_t)strtoul(argv[2], NULL, 10);
    }
#endif
    if (group == NULL) {
        return 2;
    }
    if (strcmp(group, "api") == 0) {
        test_api();
    } else if (strcmp(group, "inputs") == 0) {
        test_inputs();
    } else if (strcmp(group, "invalid") == 0) {
        test_invalid();
    } else if (strcmp(group, "bias") == 0) {
        test_bias();
    } else if (strcmp(group, "fuzz") == 0) {
        fuzz(steps);
    } else {
        return 2;
    }
    return g_fail ? 1 : 0;
}
