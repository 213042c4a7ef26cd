/* host_sim library checks in C: RNG reference vector and moments, lock-step API determinism,
 * bad-command handling, integrator-failure path, parameter validation, allocation-free steps. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
#include <malloc.h>
#define HAVE_MALLINFO2 1
#endif

#include "mrobs/plant.h"
#include "mrobs/sim_params.h"

static int failures = 0;
static int checks = 0;
#define EXPECT(cond, ...)                                    \
    do {                                                     \
        ++checks;                                            \
        if (!(cond)) {                                       \
            ++failures;                                      \
            printf("FAIL %s:%d: ", __FILE__, __LINE__);      \
            printf(__VA_ARGS__);                             \
            printf("\n");                                    \
        }                                                    \
    } while (0)

static int all_finite(const mrobs_plant_output_t *o)
{
    const double v[] = {o->accel_sprung_mps2, o->accel_unsprung_mps2, o->accel_sprung_true_mps2,
                        o->accel_unsprung_true_mps2, o->v_rel_true_mps, o->x_rel_true_m, o->z_bw_true,
                        o->current_true_A, o->road_m, o->damper_force_N};
    for (size_t i = 0; i < sizeof v / sizeof v[0]; ++i) {
        if (!isfinite(v[i])) return 0;
    }
    return 1;
}

static void test_rng(void)
{
    /* xoshiro256** reference vector (state 1, 2, 3, 4), Blackman & Vigna's reference code */
    mrobs_rng_t r;
    memset(&r, 0, sizeof r);
    r.s[0] = 1; r.s[1] = 2; r.s[2] = 3; r.s[3] = 4;
    const unsigned long long want[5] = {11520ull, 0ull, 1509978240ull, 1215971899390074240ull,
                                        1216172134540287360ull};
    for (int i = 0; i < 5; ++i) {
        const unsigned long long got = (unsigned long long)mrobs_rng_next_u64(&r);
        EXPECT(got == want[i], "xoshiro256** output %d = %llu, want %llu", i, got, want[i]);
    }
    /* Normal moments over N samples: mean within 5/sqrt(N), variance within 5 sqrt(2/N). */
    mrobs_rng_seed(&r, 42u, 7u);
    const int n = 400000;
    double s1 = 0, s2 = 0, s4 = 0, umin = 1.0;
    for (int i = 0; i < n; ++i) {
        const double x = mrobs_rng_normal(&r);
        s1 += x; s2 += x * x; s4 += x * x * x * x;
    }
    int u_bad = 0;
    for (int i = 0; i < 100000; ++i) {
        const double u = mrobs_rng_uniform(&r);
        u_bad += !(u > 0.0 && u <= 1.0);
        if (u < umin) umin = u;
    }
    EXPECT(u_bad == 0 && umin < 1e-4, "%d uniforms outside (0, 1]; min %g", u_bad, umin);
    const double mean = s1 / n, var = s2 / n - mean * mean, kurt = (s4 / n) / (var * var);
    EXPECT(fabs(mean) < 5.0 / sqrt(n), "normal mean %g", mean);
    EXPECT(fabs(var - 1.0) < 5.0 * sqrt(2.0 / n), "normal variance %g", var);
    EXPECT(fabs(kurt - 3.0) < 5.0 * sqrt(24.0 / n), "normal kurtosis %g", kurt);
    /* streams differ */
    mrobs_rng_t a, b;
    mrobs_rng_seed(&a, 1u, 2u);
    mrobs_rng_seed(&b, 1u, 3u);
    EXPECT(mrobs_rng_next_u64(&a) != mrobs_rng_next_u64(&b), "streams 2 and 3 of seed 1 start equal");
}

static void run(mrobs_plant_t *s, int steps, double *checksum)
{
    mrobs_plant_output_t o;
    for (int k = 0; k < steps; ++k) {
        mrobs_plant_step(s, mrobs_plant_scheduled_current(s), &o);
        *checksum += o.accel_sprung_mps2 + 3.0 * o.accel_unsprung_mps2 + 7.0 * o.v_rel_true_mps;
    }
}

static void test_lockstep(void)
{
    mrobs_plant_params_t p;
    mrobs_plant_params_default(&p);
    mrobs_scenario_t sc;
    mrobs_err_t err;
    EXPECT(mrobs_scenario_from_name("paper-2hz-high", &sc, &err) == 0, "scenario: %s", err.msg);
    static mrobs_plant_t a, b, c;
    EXPECT(mrobs_plant_init(&a, &p, &sc, &err) == 0, "init: %s", err.msg);
    EXPECT(mrobs_plant_init(&b, &p, &sc, &err) == 0, "init: %s", err.msg);
    sc.seed = 99u;
    EXPECT(mrobs_plant_init(&c, &p, &sc, &err) == 0, "init: %s", err.msg);
    double ca = 0, cb = 0, cc = 0;
#ifdef HAVE_MALLINFO2
    const size_t before = mallinfo2().uordblks;
#endif
    run(&a, 2000, &ca);
#ifdef HAVE_MALLINFO2
    const size_t after = mallinfo2().uordblks;
    EXPECT(before == after, "stepping allocated: heap in use %zu -> %zu bytes", before, after);
#endif
    run(&b, 2000, &cb);
    run(&c, 2000, &cc);
    EXPECT(memcmp(&a.last, &b.last, sizeof a.last) == 0 && ca == cb, "same seed, different outputs");
    EXPECT(a.last.accel_sprung_mps2 != c.last.accel_sprung_mps2, "different seed, same sensor noise");
    EXPECT(a.last.v_rel_true_mps == c.last.v_rel_true_mps, "the seed changed the sine-road truth");
    EXPECT(fabs(a.t_s - 2.0) < 1e-12 && a.k == 2000u, "time after 2000 steps %.17g", a.t_s);
    EXPECT(all_finite(&a.last), "non-finite output");

    /* Bad commands: NaN keeps the previous command; out-of-range is clamped; both flagged. */
    mrobs_plant_output_t o;
    mrobs_plant_step(&a, 0.7, &o);
    mrobs_plant_step(&a, NAN, &o);
    EXPECT((o.status & MROBS_SIM_CMD_NONFINITE) && o.current_cmd_prev_A == 0.7 && all_finite(&o),
           "NaN command: status %u cmd %g", o.status, o.current_cmd_prev_A);
    mrobs_plant_step(&a, -1.0, &o);
    EXPECT((o.status & MROBS_SIM_CMD_CLAMPED) && o.current_cmd_prev_A == 0.0, "negative command not clamped");
    mrobs_plant_step(&a, 1e9, &o);
    EXPECT((o.status & MROBS_SIM_CMD_CLAMPED) && o.current_cmd_prev_A == p.i_max_A, "huge command not clamped");
    mrobs_plant_step(&a, INFINITY, &o);
    EXPECT((o.status & MROBS_SIM_CMD_NONFINITE) && all_finite(&o), "Inf command");
    mrobs_plant_free(&a);
    mrobs_plant_free(&b);
    mrobs_plant_free(&c);
}

static void test_integrator_failure(void)
{
    /* Spencer's stiff z needs several substeps per ms at 0.3 m/s: a limit of 1 must trip the
     * failure path, which freezes the state and keeps every output finite and flagged. */
    mrobs_plant_params_t p;
    mrobs_plant_params_default(&p);
    p.model = MROBS_DAMPER_SPENCER;
    p.integrator.max_substeps = 1u;
    mrobs_scenario_t sc;
    mrobs_err_t err;
    mrobs_scenario_from_name("paper-2hz-low", &sc, &err);
    static mrobs_plant_t s;
    EXPECT(mrobs_plant_init(&s, &p, &sc, &err) == 0, "init: %s", err.msg);
    mrobs_plant_output_t o;
    int rc = 0, k;
    for (k = 0; k < 2000 && rc == 0; ++k) {
        rc = mrobs_plant_step(&s, 0.0, &o);
    }
    EXPECT(rc == -1 && (o.status & MROBS_SIM_INTEGRATOR_FAIL), "no failure with max_substeps 1 (k %d)", k);
    const double v = o.v_rel_true_mps;
    rc = mrobs_plant_step(&s, 0.0, &o);
    EXPECT(rc == -1 && o.v_rel_true_mps == v && all_finite(&o) && (o.status & MROBS_SIM_INTEGRATOR_FAIL),
           "after failure: state not frozen or not flagged");
    mrobs_plant_free(&s);
}

static void test_validation(void)
{
    mrobs_plant_params_t p;
    mrobs_err_t err;
    struct {
        double *f;
        double v;
        const char *name;
    } cases[6];
    mrobs_plant_params_default(&p);
    cases[0].f = &p.vehicle.m_s_kg; cases[0].v = NAN; cases[0].name = "vehicle.m_s_kg";
    cases[1].f = &p.vehicle.k_t_N_per_m; cases[1].v = -1.0; cases[1].name = "vehicle.k_t_N_per_m";
    cases[2].f = &p.bw.n; cases[2].v = 0.5; cases[2].name = "damper.n";
    cases[3].f = &p.bw.gamma_per_m_n; cases[3].v = -20000.0; cases[3].name = "damper.gamma_per_m_n";
    cases[4].f = &p.bw.eta_per_s; cases[4].v = INFINITY; cases[4].name = "damper.eta_per_s";
    cases[5].f = &p.sensor_unsprung.range_mps2; cases[5].v = 0.0; cases[5].name = "sensor.unsprung.range_mps2";
    for (int i = 0; i < 6; ++i) {
        mrobs_plant_params_default(&p);
        EXPECT(mrobs_plant_params_validate(&p, &err) == 0, "defaults invalid: %s", err.msg);
        *cases[i].f = cases[i].v;
        err.msg[0] = '\0';
        EXPECT(mrobs_plant_params_validate(&p, &err) == -1 && strstr(err.msg, cases[i].name) != NULL,
               "bad %s accepted or not named: '%s'", cases[i].name, err.msg);
        mrobs_scenario_t sc;
        mrobs_scenario_from_name("flat", &sc, &err);
        static mrobs_plant_t s;
        EXPECT(mrobs_plant_init(&s, &p, &sc, &err) == -1, "init accepted bad %s", cases[i].name);
    }
}

int main(void)
{
    test_rng();
    test_lockstep();
    test_integrator_failure();
    test_validation();
    printf("%d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
