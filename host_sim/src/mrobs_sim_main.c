/* mrobs-sim: batch run of the host_sim plant for a named scenario; CSV at the plant rate. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mrobs/plant.h"
#include "mrobs/sim_params.h"

#ifdef MROBS_HAVE_LCM
#include <lcm/lcm.h>

#include "mrobs_truth_t.h"
#endif

static const char USAGE[] =
    "usage: mrobs-sim SCENARIO [options]\n"
    "Run the quarter-car MR-damper plant alone (no CAN) and write a CSV at 1 kHz.\n"
    "Scenarios: %s\n"
    "Options:\n"
    "  --plant bouc-wen|spencer   damper model of the plant (default bouc-wen)\n"
    "  --design FILE              gains/<name>/design.json: damper (Bouc-Wen) and vehicle keys\n"
    "  --spencer-fit FILE         gains/fit/damper_fit.json: spencer.params\n"
    "  --params FILE              key = value overrides (see --dump-params), applied after the JSON files\n"
    "  --duration S               length in s (default per scenario; csv: the whole profile)\n"
    "  --current SPEC             const:I | step:T:I0:I1 | pwm:PERIOD:DUTY:ILO:IHI | skyhook:C[:IMAX]\n"
    "  --speed-mps V              vehicle speed for iso/bump/pothole/step/csv (spatial) roads\n"
    "  --road-csv FILE            road profile for scenario csv (header t_s,road_m or x_m,road_m)\n"
    "  --noise-mps2 X             accelerometer noise RMS per sample, both channels (default 0.02)\n"
    "  --bias-mps2 X              accelerometer bias, both channels (default 0)\n"
    "  --mass-scale X             multiply the sprung mass by X in (0.1, 10] (payload mismatch)\n"
    "  --seed N                   seed of the road and sensor noise streams (default 1)\n"
    "  --out FILE                 CSV output (default: stdout)\n"
    "  --summary-json FILE        run statistics as JSON (speed, substeps, saturation, status)\n"
    "  --lcm-log FILE             also write an LCM log (file://) of mrobs.truth_t on MROBS_TRUTH\n"
    "  --dump-params              print the effective parameters as key = value and exit\n"
    "  --quiet                    no summary line on stderr\n"
    "CSV columns: t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A,v_rel_true_mps,x_rel_true_m,\n"
    "z_bw_true,current_true_A,road_m,accel_sprung_true_mps2,accel_unsprung_true_mps2\n"
    "(row k: sample at t_k; current_cmd_A is the command held over [t_k, t_k+1)).\n";

static int die(const char *fmt, const char *a, const char *b)
{
    fprintf(stderr, "mrobs-sim: error: ");
    fprintf(stderr, fmt, a, b);
    fputc('\n', stderr);
    return 2;
}

static int num(const char *opt, const char *s, double *v)
{
    char *end = NULL;
    errno = 0;
    const double x = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE || !isfinite(x)) {
        fprintf(stderr, "mrobs-sim: error: %s: '%s' is not a finite number\n", opt, s);
        return -1;
    }
    *v = x;
    return 0;
}

/* Fast CSV number: 9 significant digits in exponent form (d.dddddddde+XX), enough to round-trip
 * the 1e-9 relative detail of the traces; printf("%.9g") is 5x slower and dominated the batch
 * time. Exact zero prints "0"; magnitudes outside [1e-15, 1e15) fall back to printf. */
static char *put_num(char *p, double x)
{
    static const double P10[] = {1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1e0,  1e1,  1e2,  1e3,  1e4,
                                 1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
                                 1e17, 1e18, 1e19, 1e20, 1e21, 1e22, 1e23, 1e24};
    const double ax = fabs(x);
    if (!(ax > 0.0) && !isnan(x)) { /* exact zero prints as 0 */
        *p++ = '0';
        return p;
    }
    if (!(ax >= 1e-15 && ax < 1e15)) {
        return p + sprintf(p, "%.9g", x);
    }
    if (x < 0.0) {
        *p++ = '-';
    }
    int e = (int)floor(log10(ax));
    unsigned long long q = 0;
    for (int tries = 0; tries < 3; ++tries) {
        q = (unsigned long long)llround(ax * P10[8 - e + 7]); /* mantissa in [1e8, 1e9) */
        if (q >= 1000000000ull) {
            ++e;
        } else if (q < 100000000ull) {
            --e;
        } else {
            break;
        }
    }
    if (q >= 1000000000ull) { /* rounded up to 10.00000000 */
        q = 100000000ull;
        ++e;
    }
    char d[9];
    for (int i = 8; i >= 0; --i) {
        d[i] = (char)('0' + (int)(q % 10u));
        q /= 10u;
    }
    *p++ = d[0];
    *p++ = '.';
    memcpy(p, d + 1, 8);
    p += 8;
    *p++ = 'e';
    if (e < 0) {
        *p++ = '-';
        e = -e;
    } else {
        *p++ = '+';
    }
    *p++ = (char)('0' + e / 10);
    *p++ = (char)('0' + e % 10);
    return p;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    enum {
        O_PLANT = 1000, O_DESIGN, O_SPENCER, O_PARAMS, O_DURATION, O_CURRENT, O_SPEED, O_ROADCSV, O_NOISE,
        O_BIAS, O_MASS, O_SEED, O_OUT, O_DUMP, O_QUIET, O_HELP, O_SUMMARY, O_LCMLOG
    };
    static const struct option opts[] = {
        {"plant", required_argument, 0, O_PLANT},       {"design", required_argument, 0, O_DESIGN},
        {"spencer-fit", required_argument, 0, O_SPENCER}, {"params", required_argument, 0, O_PARAMS},
        {"duration", required_argument, 0, O_DURATION}, {"current", required_argument, 0, O_CURRENT},
        {"speed-mps", required_argument, 0, O_SPEED},   {"road-csv", required_argument, 0, O_ROADCSV},
        {"noise-mps2", required_argument, 0, O_NOISE},  {"bias-mps2", required_argument, 0, O_BIAS},
        {"mass-scale", required_argument, 0, O_MASS},   {"seed", required_argument, 0, O_SEED},
        {"out", required_argument, 0, O_OUT},           {"dump-params", no_argument, 0, O_DUMP},
        {"quiet", no_argument, 0, O_QUIET},             {"help", no_argument, 0, O_HELP},
        {"summary-json", required_argument, 0, O_SUMMARY}, {"lcm-log", required_argument, 0, O_LCMLOG},
        {0, 0, 0, 0}};
    const char *plant = NULL, *design = NULL, *spencer = NULL, *params = NULL, *current = NULL, *roadcsv = NULL,
               *outpath = NULL, *summary = NULL, *lcm_log = NULL;
    double duration = -1.0, speed = -1.0, noise = -1.0, bias = 0.0, mass = 1.0;
    int have_bias = 0, dump = 0, quiet = 0;
    unsigned long long seed = 1u;
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case O_PLANT: plant = optarg; break;
        case O_DESIGN: design = optarg; break;
        case O_SPENCER: spencer = optarg; break;
        case O_PARAMS: params = optarg; break;
        case O_CURRENT: current = optarg; break;
        case O_ROADCSV: roadcsv = optarg; break;
        case O_OUT: outpath = optarg; break;
        case O_SUMMARY: summary = optarg; break;
        case O_LCMLOG: lcm_log = optarg; break;
        case O_DUMP: dump = 1; break;
        case O_QUIET: quiet = 1; break;
        case O_HELP: printf(USAGE, mrobs_scenario_names()); return 0;
        case O_DURATION:
            if (num("--duration", optarg, &duration) != 0) return 2;
            if (!(duration > 0.0 && duration <= 1e6)) return die("--duration: '%s' outside (0, 1e6] s%s", optarg, "");
            break;
        case O_SPEED:
            if (num("--speed-mps", optarg, &speed) != 0) return 2;
            if (!(speed > 0.0 && speed <= 100.0)) return die("--speed-mps: '%s' outside (0, 100] m/s%s", optarg, "");
            break;
        case O_NOISE:
            if (num("--noise-mps2", optarg, &noise) != 0) return 2;
            if (!(noise >= 0.0 && noise < 1e3)) return die("--noise-mps2: '%s' outside [0, 1e3)%s", optarg, "");
            break;
        case O_BIAS:
            if (num("--bias-mps2", optarg, &bias) != 0) return 2;
            if (!(fabs(bias) < 1e3)) return die("--bias-mps2: '%s' outside (-1e3, 1e3)%s", optarg, "");
            have_bias = 1;
            break;
        case O_MASS:
            if (num("--mass-scale", optarg, &mass) != 0) return 2;
            if (!(mass > 0.1 && mass <= 10.0)) return die("--mass-scale: '%s' outside (0.1, 10]%s", optarg, "");
            break;
        case O_SEED: {
            char *end = NULL;
            errno = 0;
            if (optarg[0] == '-' || optarg[0] == '\0') return die("--seed: '%s' is not an unsigned integer%s", optarg, "");
            seed = strtoull(optarg, &end, 10);
            if (*end != '\0' || errno == ERANGE) return die("--seed: '%s' is not an unsigned integer%s", optarg, "");
            break;
        }
        default:
            if (optopt) {
                return die("option '%s' needs a value or is unknown (see --help)%s", argv[optind - 1], "");
            }
            return die("unknown option '%s' (see --help)%s", argv[optind - 1], "");
        }
    }
    mrobs_err_t err = {{0}};
    mrobs_plant_params_t p;
    mrobs_plant_params_default(&p);
    if (design && mrobs_params_load_design_json(design, &p, &err) != 0) return die("%s%s", err.msg, "");
    if (spencer && mrobs_params_load_spencer_json(spencer, &p, &err) != 0) return die("%s%s", err.msg, "");
    if (params && mrobs_params_load_kv(params, &p, &err) != 0) return die("%s%s", err.msg, "");
    if (plant) {
        if (strcmp(plant, "bouc-wen") == 0) {
            p.model = MROBS_DAMPER_BOUC_WEN;
        } else if (strcmp(plant, "spencer") == 0) {
            p.model = MROBS_DAMPER_SPENCER;
        } else {
            return die("--plant: '%s' unknown; want bouc-wen or spencer%s", plant, "");
        }
    }
    if (noise >= 0.0) {
        p.sensor_sprung.noise_rms_mps2 = noise;
        p.sensor_unsprung.noise_rms_mps2 = noise;
    }
    if (have_bias) {
        p.sensor_sprung.bias_mps2 = bias;
        p.sensor_unsprung.bias_mps2 = bias;
    }
    p.vehicle.m_s_kg *= mass;
    if (mrobs_plant_params_validate(&p, &err) != 0) return die("%s%s", err.msg, "");
    if (dump) {
        mrobs_params_write(stdout, &p);
        return 0;
    }
    if (optind >= argc) return die("no scenario given; known: %s%s", mrobs_scenario_names(), "");
    if (optind + 1 < argc) return die("unexpected argument '%s'%s", argv[optind + 1], "");
    const char *name = argv[optind];
    mrobs_scenario_t sc;
    if (mrobs_scenario_from_name(name, &sc, &err) != 0) return die("%s%s", err.msg, "");
    sc.seed = (uint64_t)seed;
    if (duration > 0.0) sc.duration_s = duration;
    if (current && mrobs_current_spec_parse(current, &sc.current, &err) != 0) return die("%s%s", err.msg, "");
    if (speed > 0.0) {
        if (sc.road.type == MROBS_ROAD_SINE || sc.road.type == MROBS_ROAD_FLAT) {
            return die("--speed-mps: scenario '%s' has no vehicle speed%s", name, "");
        }
        sc.road.speed_mps = speed;
    }
    if (roadcsv) {
        if (sc.road.type != MROBS_ROAD_CSV) return die("--road-csv: only for scenario csv, not '%s'%s", name, "");
        if (strlen(roadcsv) >= sizeof sc.road.csv_path) return die("--road-csv: path too long%s%s", "", "");
        snprintf(sc.road.csv_path, sizeof sc.road.csv_path, "%s", roadcsv);
    }
    static mrobs_plant_t plant_state; /* large: keep it off the stack */
    if (mrobs_plant_init(&plant_state, &p, &sc, &err) != 0) return die("%s%s", err.msg, "");
    FILE *out = stdout;
    if (outpath && strcmp(outpath, "-") != 0) {
        out = fopen(outpath, "w");
        if (!out) {
            mrobs_plant_free(&plant_state);
            return die("--out %s: %s", outpath, strerror(errno));
        }
    }
#ifdef MROBS_HAVE_LCM
    lcm_t *lcm = NULL;
    static uint8_t lcm_buf[512]; /* truth_t encodes to 120 bytes; static: no allocation per sample */
    if (lcm_log) {
        char url[600];
        if (strlen(lcm_log) > 500) return die("--lcm-log: path too long%s%s", "", "");
        snprintf(url, sizeof url, "file://%s?mode=w", lcm_log);
        lcm = lcm_create(url);
        if (!lcm) {
            mrobs_plant_free(&plant_state);
            return die("--lcm-log %s: cannot open the LCM log for writing%s", lcm_log, "");
        }
    }
#else
    if (lcm_log) {
        mrobs_plant_free(&plant_state);
        return die("--lcm-log: this mrobs-sim was built without LCM (host_sim/lcm not configured)%s%s", "", "");
    }
#endif
    static char obuf[1 << 20];
    setvbuf(out, obuf, _IOFBF, sizeof obuf);
    fputs("t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A,v_rel_true_mps,x_rel_true_m,z_bw_true,"
          "current_true_A,road_m,accel_sprung_true_mps2,accel_unsprung_true_mps2\n",
          out);
    const double dt = p.dt_s;
    const uint64_t n = (uint64_t)llround(plant_state.sc.duration_s / dt);
    const double t0 = now_s();
    int failed = 0;
    double t_fail = 0.0, t_step = 0.0;
    unsigned long long n_sat_s = 0, n_sat_u = 0, n_air = 0, n_rows = 0;
    /* The sampling floor: the trapezoid of the TRUE relative acceleration at the 1 kHz sample
     * instants against the true relative velocity. Every estimator that integrates sampled
     * accelerations (the core's step 2, the EKF, the leaky integrator) inherits this drift, noise
     * or not: an impact shorter than the sample period (the pothole's edges) leaves an offset
     * that only the estimator's correction can remove (host_sim/README.md "Sampling floor"). */
    double v_trap = 0.0, arel_prev = 0.0, drift_max = 0.0, drift = 0.0, t_drift_max = 0.0;
    /* and its largest change within 0.1 s: an event's offset (a pothole's edges) stands out of
     * the slow random walk a rough road's aliasing adds up to over a long run */
    enum { DRIFT_RING = 4096 };
    static double drift_ring[DRIFT_RING];
    uint64_t w_jump = (uint64_t)llround(0.1 / p.dt_s);
    if (w_jump < 1u) w_jump = 1u;
    if (w_jump >= DRIFT_RING) w_jump = DRIFT_RING - 1u;
    double jump_max = 0.0, t_jump_max = 0.0;
    mrobs_plant_output_t o;
    for (uint64_t k = 0; k < n; ++k) {
        mrobs_plant_output(&plant_state, &o);
        ++n_rows;
        n_sat_s += (o.status & MROBS_SIM_SAT_SPRUNG) != 0u;
        n_sat_u += (o.status & MROBS_SIM_SAT_UNSPRUNG) != 0u;
        n_air += (o.status & MROBS_SIM_WHEEL_AIRBORNE) != 0u;
        {
            const double arel = o.accel_sprung_true_mps2 - o.accel_unsprung_true_mps2;
            v_trap = (k == 0u) ? o.v_rel_true_mps : v_trap + 0.5 * dt * (arel + arel_prev);
            arel_prev = arel;
            drift = v_trap - o.v_rel_true_mps;
            if (fabs(drift) > drift_max) {
                drift_max = fabs(drift);
                t_drift_max = o.t_s;
            }
            drift_ring[k % DRIFT_RING] = drift;
            if (k >= w_jump) {
                const double jump = fabs(drift - drift_ring[(k - w_jump) % DRIFT_RING]);
                if (jump > jump_max) {
                    jump_max = jump;
                    t_jump_max = o.t_s;
                }
            }
        }
        const double cmd = mrobs_plant_scheduled_current(&plant_state);
        char line[512];
        char *q = line + sprintf(line, "%.3f", o.t_s);
        const double cols[10] = {o.accel_sprung_mps2, o.accel_unsprung_mps2, cmd, o.v_rel_true_mps,
                                 o.x_rel_true_m, o.z_bw_true, o.current_true_A, o.road_m,
                                 o.accel_sprung_true_mps2, o.accel_unsprung_true_mps2};
        for (int j = 0; j < 10; ++j) {
            *q++ = ',';
            q = put_num(q, cols[j]);
        }
        *q++ = '\n';
        fwrite(line, 1, (size_t)(q - line), out);
#ifdef MROBS_HAVE_LCM
        if (lcm) {
            struct timespec wt;
            clock_gettime(CLOCK_REALTIME, &wt);
            mrobs_truth_t m;
            m.utime = (int64_t)wt.tv_sec * 1000000 + (int64_t)(wt.tv_nsec / 1000);
            m.sample = (int64_t)k;
            m.t_s = o.t_s;
            m.v_rel_mps = o.v_rel_true_mps;
            m.x_rel_m = o.x_rel_true_m;
            m.z_bw_m = o.z_bw_true;
            m.current_A = o.current_true_A;
            m.current_cmd_A = cmd;
            m.road_m = o.road_m;
            m.damper_force_N = o.damper_force_N;
            m.accel_sprung_mps2 = o.accel_sprung_mps2;
            m.accel_unsprung_mps2 = o.accel_unsprung_mps2;
            m.accel_sprung_true_mps2 = o.accel_sprung_true_mps2;
            m.accel_unsprung_true_mps2 = o.accel_unsprung_true_mps2;
            m.plant_status = (int32_t)o.status;
            const int len = mrobs_truth_t_encode(lcm_buf, 0, (int)sizeof lcm_buf, &m);
            if (len <= 0 || lcm_publish(lcm, "MROBS_TRUTH", lcm_buf, (unsigned int)len) != 0) {
                fprintf(stderr, "mrobs-sim: error: --lcm-log %s: write failed at t = %.3f s\n", lcm_log, o.t_s);
                lcm_destroy(lcm);
                lcm = NULL;
                failed = 2;
                break;
            }
        }
#endif
        const double ts = now_s();
        const int step_rc = (k + 1u < n) ? mrobs_plant_step(&plant_state, cmd, NULL) : 0;
        t_step += now_s() - ts;
        if (step_rc != 0) {
            failed = 1;
            t_fail = plant_state.t_s;
            break;
        }
    }
    const double wall = now_s() - t0;
    int rc = 0;
#ifdef MROBS_HAVE_LCM
    if (lcm) {
        lcm_destroy(lcm);
    }
#endif
    if (failed == 2) {
        mrobs_plant_free(&plant_state);
        return 1;
    }
    if (fflush(out) != 0 || ferror(out)) {
        fprintf(stderr, "mrobs-sim: error: writing %s failed\n", outpath ? outpath : "stdout");
        rc = 1;
    }
    if (out != stdout) {
        fclose(out);
    }
    const double sim_s = (double)n * dt;
    if (failed) {
        fprintf(stderr,
                "mrobs-sim: error: integrator failed at t = %.3f s (more than %u substeps in one %.4f s step or a "
                "non-finite state): check the damper constants\n",
                t_fail, (unsigned)p.integrator.max_substeps, dt);
        rc = 1;
    }
    if (!quiet) {
        const mrobs_plant_t *s = &plant_state;
        fprintf(stderr,
                "mrobs-sim: %s, %s plant: %llu samples (%.3f s) in %.3f s wall = %.0fx real time (plant alone "
                "%.3f s = %.0fx); substeps/sample mean %.2f max %u, rejected %llu; max |dzdot/dz| %.3g 1/s; "
                "saturation %s; sampling floor: trapezoid of the true accelerations off by %.3g mm/s at most "
                "(t = %.3f s), %.3g at the end, changing by %.3g mm/s at most within 0.1 s (to t = %.3f s)\n",
                name, p.model == MROBS_DAMPER_SPENCER ? "spencer" : "bouc-wen", (unsigned long long)n, sim_s, wall,
                wall > 0.0 ? sim_s / wall : 0.0, t_step, t_step > 0.0 ? sim_s / t_step : 0.0, n > 1 ? (double)s->substeps_total / (double)(n - 1u) : 0.0,
                (unsigned)s->substeps_max, (unsigned long long)s->rejected_total, s->stiffness_max_per_s,
                (s->status_sticky & (MROBS_SIM_SAT_SPRUNG | MROBS_SIM_SAT_UNSPRUNG)) ? "YES" : "none",
                1e3 * drift_max, t_drift_max, 1e3 * drift, 1e3 * jump_max, t_jump_max);
    }
    if (summary) {
        FILE *js = fopen(summary, "w");
        if (!js) {
            fprintf(stderr, "mrobs-sim: error: --summary-json %s: %s\n", summary, strerror(errno));
            rc = rc ? rc : 2;
        } else {
            const mrobs_plant_t *s = &plant_state;
            fprintf(js,
                    "{\"scenario\": \"%s\", \"plant\": \"%s\", \"seed\": %llu, \"samples\": %llu, "
                    "\"simulated_s\": %.6f, \"wall_s\": %.6f, \"realtime_factor\": %.1f, \"plant_wall_s\": %.6f, "
                    "\"substeps_mean\": %.4f, \"substeps_max\": %u, \"rejected_substeps\": %llu, "
                    "\"stiffness_max_per_s\": %.6g, \"saturated_sprung_samples\": %llu, "
                    "\"saturated_unsprung_samples\": %llu, \"wheel_airborne_samples\": %llu, "
                    "\"sampling_drift_max_mps\": %.6g, \"sampling_drift_max_t_s\": %.3f, "
                    "\"sampling_drift_end_mps\": %.6g, \"sampling_drift_jump_100ms_mps\": %.6g, "
                    "\"sampling_drift_jump_100ms_t_s\": %.3f, \"status\": \"%s\"}\n",
                    name, p.model == MROBS_DAMPER_SPENCER ? "spencer" : "bouc-wen", seed, n_rows, (double)n_rows * dt,
                    wall, wall > 0.0 ? (double)n_rows * dt / wall : 0.0, t_step,
                    n > 1 ? (double)s->substeps_total / (double)(n - 1u) : 0.0, (unsigned)s->substeps_max,
                    (unsigned long long)s->rejected_total, s->stiffness_max_per_s, n_sat_s, n_sat_u, n_air,
                    drift_max, t_drift_max, drift, jump_max, t_jump_max, failed ? "integrator_failed" : "ok");
            if (fclose(js) != 0) {
                rc = rc ? rc : 2;
            }
        }
    }
    mrobs_plant_free(&plant_state);
    return rc;
}
