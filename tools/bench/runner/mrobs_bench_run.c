/*
 * mrobs-bench-run: run one estimator over a host_sim CSV at the 1 kHz step and write its estimate.
 *
 *   mrobs-bench-run --estimator ts|ekf|ekf-b|hpf --in SIM.csv [--out EST.csv] [--table FILE.bin]
 *                   [--noise-sprung-mps2 X] [--noise-unsprung-mps2 X] [--qz-m X] [--qb-mps2 X]
 *                   [--f-block-Hz X] [--f-leak-Hz X] [--time-repeat N] [--detail 1]
 *                   [--warm-start-bias-mps2 X]
 *
 * SIM.csv: mrobs-sim output (columns located by header name: t_s, accel_sprung_mps2,
 * accel_unsprung_mps2, current_cmd_A). Every row is one step with all inputs flagged valid; a
 * non-finite cell is passed through as is (the estimator rejects and counts it).
 * EST.csv: t_s,v_est_mps,status (default stdout); --detail 1 adds, for ekf(-b): x1_m, z_m,
 * b_mps2, k_x1, k_v, k_z, k_b (Kalman gain), p_x1, p_v, p_z, p_b (posterior variances),
 * innovation_mps2, flags (b columns 0 for ekf); for
 * ts: x1_m, z_m, b_mps2, current_A, innovation_mps2, flags.
 * ekf-b: the EKF with the 4th state b (relative-acceleration bias, as the core's 4-state form).
 * Model: the linked gains/default table (or --table, a raw mrobs_gain_table_t). ekf noise: the
 * sensor noise RMS it is tuned for (default 0.03 m/s^2 on each channel, gains/default/design.json
 * "sensors.noise_rms_mps2"). --time-repeat N: also time N passes over the whole input (process CPU
 * time, best of 3) and report steps per second. --warm-start-bias-mps2 X (ts only): start the core
 * with mrobs_observer_warm_start(obs, X) after init, as an ECU does with the relative-acceleration
 * bias b it stored at the end of its previous drive (observer.h "Restart after an outage": b is
 * kept and held, no start-up bias estimate); to measure what a stored bias buys over a cold start.
 * The last line on stderr for ts gives the run's final b, the value such an ECU would store.
 * stderr: one summary line "mrobs-bench-run: <est>: <n> samples, <rejected> rejected, <numeric>
 * numeric faults, <steps/s> steps/s". Exit 0, or 2 with a one-line reason naming the file/line.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mrobs/baselines.h"
#include "mrobs/observer.h"
#include "mrobs_gains_default.h"

#define PROG "mrobs-bench-run"
#define MAX_LINE 4096
#define MAX_COLS 64

enum { EST_TS, EST_EKF, EST_HPF }; /* ekf-b is EST_EKF with n_states = 4 */

typedef struct {
    double t_s;
    float as, au, cmd;
} row_t;

static void die(const char *fmt, ...) __attribute__((noreturn, format(printf, 1, 2)));
static void die(const char *fmt, ...)
{
    va_list ap;
    fprintf(stderr, PROG ": error: ");
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    exit(2);
}

static double parse_num(const char *s, const char *file, long line, const char *col)
{
    char *end = NULL;
    double v;
    errno = 0;
    v = strtod(s, &end);
    while (end && (*end == ' ' || *end == '\r' || *end == '\n')) {
        ++end;
    }
    if (end == s || (end && *end != '\0')) {
        die("%s:%ld: column %s is not a number", file, line, col);
    }
    return v;
}

static float opt_float(const char *s, const char *opt)
{
    char *end = NULL;
    double v = strtod(s, &end);
    if (end == s || *end != '\0' || !isfinite(v)) {
        die("option %s: '%s' is not a finite number", opt, s);
    }
    return (float)v;
}

/* split a CSV line in place; returns the number of fields */
static int split(char *line, char **f, int max)
{
    int n = 0;
    char *p = line;
    while (n < max) {
        f[n++] = p;
        p = strchr(p, ',');
        if (p == NULL) {
            break;
        }
        *p++ = '\0';
    }
    return n;
}

static row_t *read_csv(const char *path, size_t *n_out)
{
    static const char *want[4] = {"t_s", "accel_sprung_mps2", "accel_unsprung_mps2", "current_cmd_A"};
    int idx[4] = {-1, -1, -1, -1};
    char line[MAX_LINE];
    char *f[MAX_COLS];
    FILE *fp = fopen(path, "r");
    size_t n = 0, cap = 65536;
    row_t *rows;
    long lineno = 1;
    int nf, i, j;
    if (fp == NULL) {
        die("%s: cannot open (%s)", path, strerror(errno));
    }
    if (fgets(line, sizeof line, fp) == NULL) {
        die("%s:1: empty file", path);
    }
    line[strcspn(line, "\r\n")] = '\0';
    nf = split(line, f, MAX_COLS);
    for (j = 0; j < 4; ++j) {
        for (i = 0; i < nf; ++i) {
            if (strcmp(f[i], want[j]) == 0) {
                idx[j] = i;
            }
        }
        if (idx[j] < 0) {
            die("%s:1: header has no column %s", path, want[j]);
        }
    }
    rows = malloc(cap * sizeof *rows);
    if (rows == NULL) {
        die("%s: out of memory", path);
    }
    while (fgets(line, sizeof line, fp) != NULL) {
        ++lineno;
        line[strcspn(line, "\r\n")] = '\0';
        if (line[0] == '\0') {
            continue;
        }
        nf = split(line, f, MAX_COLS);
        for (j = 0; j < 4; ++j) {
            if (idx[j] >= nf) {
                die("%s:%ld: too few columns (no %s)", path, lineno, want[j]);
            }
        }
        if (n == cap) {
            row_t *bigger;
            cap *= 2u;
            bigger = realloc(rows, cap * sizeof *rows);
            if (bigger == NULL) {
                die("%s:%ld: out of memory", path, lineno);
            }
            rows = bigger;
        }
        rows[n].t_s = parse_num(f[idx[0]], path, lineno, want[0]);
        rows[n].as = (float)parse_num(f[idx[1]], path, lineno, want[1]);
        rows[n].au = (float)parse_num(f[idx[2]], path, lineno, want[2]);
        rows[n].cmd = (float)parse_num(f[idx[3]], path, lineno, want[3]);
        ++n;
    }
    fclose(fp);
    if (n == 0) {
        die("%s:%ld: no data rows", path, lineno);
    }
    *n_out = n;
    return rows;
}

typedef struct {
    int est;
    const mrobs_gain_table_t *table;
    int warm;          /* --warm-start-bias-mps2 given */
    float warm_bias_mps2;
    mrobs_ekf_config_t ekf_cfg;
    mrobs_hpf_config_t hpf_cfg;
    mrobs_observer_t obs;
    mrobs_ekf_t ekf;
    mrobs_hpf_t hpf;
} runner_t;

static void runner_init(runner_t *r)
{
    int32_t err = MROBS_OK;
    switch (r->est) {
    case EST_TS:
        err = mrobs_observer_init(&r->obs, r->table);
        if (err == MROBS_OK && r->warm) {
            err = mrobs_observer_warm_start(&r->obs, r->warm_bias_mps2);
            if (err != MROBS_OK) {
                die("--warm-start-bias-mps2 %g: refused by the core's warm start (%s: outside the table's b bounds)",
                    (double)r->warm_bias_mps2, mrobs_error_name(err));
            }
        }
        break;
    case EST_EKF:
        err = mrobs_ekf_init(&r->ekf, &r->ekf_cfg);
        break;
    default:
        err = mrobs_hpf_init(&r->hpf, &r->hpf_cfg);
        break;
    }
    if (err != MROBS_OK) {
        die("estimator init refused its configuration: %s", mrobs_error_name(err));
    }
}

/* last full outputs, for --detail */
static mrobs_output_t g_ts_out;
static mrobs_ekf_output_t g_ekf_out;

static float runner_step(runner_t *r, const row_t *row, uint32_t *status)
{
    mrobs_input_t in;
    in.accel_sprung_mps2 = row->as;
    in.accel_unsprung_mps2 = row->au;
    in.current_cmd_A = row->cmd;
    in.current_meas_A = 0.0f;
    in.valid_flags = MROBS_IN_REQUIRED;
    switch (r->est) {
    case EST_TS:
        *status = mrobs_observer_step(&r->obs, &in, &g_ts_out);
        return g_ts_out.v_rel_mps;
    case EST_EKF:
        *status = mrobs_ekf_step(&r->ekf, &in, &g_ekf_out);
        return g_ekf_out.v_rel_mps;
    default: {
        mrobs_hpf_output_t o;
        *status = mrobs_hpf_step(&r->hpf, &in, &o);
        return o.v_rel_mps;
    }
    }
}

static const mrobs_health_t *runner_health(const runner_t *r)
{
    switch (r->est) {
    case EST_TS:
        return mrobs_observer_health(&r->obs);
    case EST_EKF:
        return &r->ekf.health;
    default:
        return &r->hpf.health;
    }
}

static double cpu_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv)
{
    static mrobs_gain_table_t loaded;
    static runner_t r;
    const char *est = NULL, *in_path = NULL, *out_path = NULL;
    float noise_s = 0.03f, noise_u = 0.03f, qz = -1.0f, qb = -1.0f, f_block = -1.0f, f_leak = -1.0f;
    int with_bias = 0;
    unsigned long repeat = 0;
    int detail = 0;
    size_t n, k;
    row_t *rows;
    FILE *out;
    double steps_per_s = 0.0;
    const mrobs_health_t *hl;
    uint32_t rejected, numeric;
    int i;
    int32_t err;

    r.table = &mrobs_gains_default;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        if (v == NULL) {
            die("option %s needs a value", a);
        }
        ++i;
        if (strcmp(a, "--estimator") == 0) {
            est = v;
        } else if (strcmp(a, "--in") == 0) {
            in_path = v;
        } else if (strcmp(a, "--out") == 0) {
            out_path = v;
        } else if (strcmp(a, "--table") == 0) {
            FILE *tf = fopen(v, "rb");
            if (tf == NULL || fread(&loaded, 1, sizeof loaded, tf) != sizeof loaded) {
                die("%s: cannot read a %u-byte gain table", v, (unsigned)sizeof loaded);
            }
            fclose(tf);
            r.table = &loaded;
        } else if (strcmp(a, "--noise-sprung-mps2") == 0) {
            noise_s = opt_float(v, a);
        } else if (strcmp(a, "--noise-unsprung-mps2") == 0) {
            noise_u = opt_float(v, a);
        } else if (strcmp(a, "--qz-m") == 0) {
            qz = opt_float(v, a);
        } else if (strcmp(a, "--qb-mps2") == 0) {
            qb = opt_float(v, a);
        } else if (strcmp(a, "--f-block-Hz") == 0) {
            f_block = opt_float(v, a);
        } else if (strcmp(a, "--f-leak-Hz") == 0) {
            f_leak = opt_float(v, a);
        } else if (strcmp(a, "--detail") == 0) {
            detail = (strcmp(v, "1") == 0);
        } else if (strcmp(a, "--warm-start-bias-mps2") == 0) {
            r.warm = 1;
            r.warm_bias_mps2 = opt_float(v, a);
        } else if (strcmp(a, "--time-repeat") == 0) {
            repeat = strtoul(v, NULL, 10);
        } else {
            die("unknown option %s (see the header of mrobs_bench_run.c)", a);
        }
    }
    if (est == NULL || in_path == NULL) {
        die("usage: " PROG " --estimator ts|ekf|hpf --in SIM.csv [--out EST.csv] ...");
    }
    if (strcmp(est, "ts") == 0) {
        r.est = EST_TS;
    } else if (strcmp(est, "ekf") == 0) {
        r.est = EST_EKF;
    } else if (strcmp(est, "ekf-b") == 0) {
        r.est = EST_EKF;
        with_bias = 1;
    } else if (strcmp(est, "hpf") == 0) {
        r.est = EST_HPF;
    } else {
        die("--estimator %s: want ts, ekf, ekf-b or hpf", est);
    }
    if (r.warm && r.est != EST_TS) {
        die("--warm-start-bias-mps2: only for --estimator ts (the core's warm start)");
    }
    err = mrobs_table_check(r.table, NULL);
    if (err != MROBS_OK) {
        die("gain table refused: %s", mrobs_error_name(err));
    }
    err = mrobs_ekf_config_from_table(&r.ekf_cfg, r.table, noise_s, noise_u);
    if (err != MROBS_OK) {
        die("ekf configuration refused: %s (noise must be > 0)", mrobs_error_name(err));
    }
    if (qz >= 0.0f) {
        r.ekf_cfg.q_z_m = qz;
    }
    if (qb >= 0.0f) {
        r.ekf_cfg.q_b_mps2 = qb;
    }
    if (with_bias) {
        r.ekf_cfg.n_states = 4u;
    }
    (void)mrobs_hpf_config_from_table(&r.hpf_cfg, r.table);
    if (f_block > 0.0f) {
        r.hpf_cfg.f_block_Hz = f_block;
    }
    if (f_leak > 0.0f) {
        r.hpf_cfg.f_leak_Hz = f_leak;
    }

    rows = read_csv(in_path, &n);
    out = stdout;
    if (out_path != NULL) {
        out = fopen(out_path, "w");
        if (out == NULL) {
            die("%s: cannot write (%s)", out_path, strerror(errno));
        }
    }
    runner_init(&r);
    fprintf(out, "t_s,v_est_mps,status");
    if (detail && r.est == EST_EKF) {
        fprintf(out, ",x1_m,z_m,b_mps2,current_A,k_x1,k_v,k_z,k_b,p_x1,p_v,p_z,p_b,innovation_mps2,flags");
    } else if (detail && r.est == EST_TS) {
        fprintf(out, ",x1_m,z_m,b_mps2,current_A,innovation_mps2,flags");
    }
    fputc('\n', out);
    for (k = 0; k < n; ++k) {
        uint32_t st;
        const float v = runner_step(&r, &rows[k], &st);
        fprintf(out, "%.3f,%.9e,%u", rows[k].t_s, (double)v, (unsigned)st);
        if (detail && r.est == EST_EKF) {
            const mrobs_ekf_output_t *o = &g_ekf_out;
            fprintf(out, ",%.9e,%.9e,%.9e,%.9e,%.9e,%.9e,%.9e,%.9e,%.9e,%.9e,%.9e,%.9e,%.9e,%u", (double)o->x[0],
                    (double)o->x[2], (double)o->x[3], (double)o->current_A, (double)o->gain[0], (double)o->gain[1],
                    (double)o->gain[2], (double)o->gain[3], (double)o->p_diag[0], (double)o->p_diag[1],
                    (double)o->p_diag[2], (double)o->p_diag[3], (double)o->innovation_mps2, (unsigned)o->flags);
        } else if (detail && r.est == EST_TS) {
            const mrobs_output_t *o = &g_ts_out;
            fprintf(out, ",%.9e,%.9e,%.9e,%.9e,%.9e,%u", (double)o->x[0], (double)o->x[2], (double)o->x[3],
                    (double)o->current_A, (double)o->innovation_mps2, (unsigned)o->flags);
        }
        fputc('\n', out);
    }
    if (out != stdout && fclose(out) != 0) {
        die("%s: write failed", out_path);
    }
    hl = runner_health(&r);
    rejected = hl->rejected_sprung + hl->rejected_unsprung + hl->rejected_cmd;
    numeric = hl->numeric_faults;
    if (repeat > 0) {
        double best = 1e30, sink = 0.0;
        int round_;
        for (round_ = 0; round_ < 3; ++round_) {
            unsigned long rep;
            const double t0 = cpu_s();
            for (rep = 0; rep < repeat; ++rep) {
                runner_init(&r);
                for (k = 0; k < n; ++k) {
                    uint32_t st;
                    sink += (double)runner_step(&r, &rows[k], &st);
                }
            }
            {
                const double dt = cpu_s() - t0;
                if (dt < best) {
                    best = dt;
                }
            }
        }
        steps_per_s = (best > 0.0) ? (double)n * (double)repeat / best : 0.0;
        if (!isfinite(sink)) {
            fprintf(stderr, PROG ": warning: non-finite checksum\n");
        }
    }
    fprintf(stderr, PROG ": %s: %zu samples, %u rejected, %u numeric faults, %.0f steps/s\n", est, n,
            (unsigned)rejected, (unsigned)numeric, steps_per_s);
    if (r.est == EST_TS) {
        /* observer.h "Start-up bias estimate": the window's fit and its t, applied or not */
        const mrobs_bias_ls_t *ls = &r.obs.bias_ls;
        fprintf(stderr, PROG ": ts: start-up bias estimate %.4f m/s^2, t = %.2f, %s\n", (double)ls->delta_mps2,
                (ls->var_m2ps4 > 0.0f) ? (double)ls->delta_mps2 / sqrt((double)ls->var_m2ps4) : 0.0,
                ls->applied ? "applied" : "not applied");
        fprintf(stderr, PROG ": ts: bias state at the end b = %.5f m/s^2%s\n", (double)g_ts_out.x[MROBS_X_B],
                r.warm ? " (warm start)" : "");
    }
    free(rows);
    return 0;
}
