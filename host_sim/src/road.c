/* Road inputs z_r(t) for host_sim. Analytic roads (sine, bump, pothole, step) are evaluated at
 * any t inside a step; sampled roads (ISO 8608 noise, CSV) are linear between samples.
 *
 * ISO 8608 (waviness w = 2): the displacement PSD Gd(n) = Gd(n0) (n/n0)^-2, n0 = 0.1 cycles/m,
 * is produced as filtered white noise in distance x (Ornstein-Uhlenbeck, i.e. integrated white
 * noise with a high-pass corner n_c so the variance stays finite):
 *     dz/dx = -2 pi n_c z + b w(x),  w unit-intensity white noise,
 *     one-sided PSD  G(n) = 2 b^2 / ((2 pi)^2 (n^2 + n_c^2)) = Gd(n0) n0^2 / (n^2 + n_c^2)
 *     for b = 2 pi n0 sqrt(Gd(n0) / 2); stationary variance pi n0^2 Gd(n0) / (2 n_c).
 * It is sampled exactly (AR(1)) at dx = V dt: z[k+1] = a z[k] + sigma e[k], a = exp(-2 pi n_c dx),
 * sigma^2 = var (1 - a^2), e ~ N(0,1) from the seeded stream; z[0] = 0 (car starts level).
 * G(n) is within 1 % of the class line for n >= 10 n_c (default n_c = 0.01 cycles/m). */
#include "mrobs/plant.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TWO_PI 6.283185307179586476925

double mrobs_iso8608_gd_n0_m3(int iso_class)
{
    if (iso_class < 0 || iso_class > 7) {
        return 0.0;
    }
    return 16e-6 * pow(4.0, (double)iso_class);
}

/* Strict CSV reader: header "t_s,road_m" or "x_m,road_m", then two finite numbers a line,
 * abscissa strictly increasing from <= 0. */
static int load_csv(mrobs_road_t *r, mrobs_err_t *err)
{
    const char *path = r->spec.csv_path;
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err->msg, sizeof err->msg, "road CSV %s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    char line[512];
    size_t cap = 0, n = 0;
    double *xs = NULL, *zs = NULL;
    long lineno = 0;
    int rc = -1;
    if (!fgets(line, sizeof line, f)) {
        snprintf(err->msg, sizeof err->msg, "road CSV %s:1: empty file (want header t_s,road_m or x_m,road_m)", path);
        goto out;
    }
    lineno = 1;
    line[strcspn(line, "\r\n")] = '\0';
    if (strcmp(line, "t_s,road_m") == 0) {
        r->csv_spatial = 0;
    } else if (strcmp(line, "x_m,road_m") == 0) {
        r->csv_spatial = 1;
    } else {
        snprintf(err->msg, sizeof err->msg, "road CSV %s:1: header must be 't_s,road_m' or 'x_m,road_m', got '%.60s'",
                 path, line);
        goto out;
    }
    while (fgets(line, sizeof line, f)) {
        ++lineno;
        if (strchr(line, '\n') == NULL && !feof(f)) {
            snprintf(err->msg, sizeof err->msg, "road CSV %s:%ld: line too long", path, lineno);
            goto out;
        }
        line[strcspn(line, "\r\n")] = '\0';
        if (line[0] == '\0') {
            continue;
        }
        char *end = NULL;
        errno = 0;
        double a = strtod(line, &end);
        if (end == line || *end != ',') {
            snprintf(err->msg, sizeof err->msg, "road CSV %s:%ld: want '<number>,<number>', got '%.60s'", path, lineno, line);
            goto out;
        }
        char *p2 = end + 1;
        double b = strtod(p2, &end);
        while (*end == ' ' || *end == '\t') {
            ++end;
        }
        if (end == p2 || *end != '\0' || errno == ERANGE) {
            snprintf(err->msg, sizeof err->msg, "road CSV %s:%ld: want '<number>,<number>', got '%.60s'", path, lineno, line);
            goto out;
        }
        if (!isfinite(a) || !isfinite(b)) {
            snprintf(err->msg, sizeof err->msg, "road CSV %s:%ld: non-finite value", path, lineno);
            goto out;
        }
        if (fabs(b) > 1.0) {
            snprintf(err->msg, sizeof err->msg, "road CSV %s:%ld: road_m %g outside [-1, 1] m", path, lineno, b);
            goto out;
        }
        if (n > 0 && !(a > xs[n - 1])) {
            snprintf(err->msg, sizeof err->msg, "road CSV %s:%ld: abscissa %g not increasing", path, lineno, a);
            goto out;
        }
        if (n == 0 && a > 0.0) {
            snprintf(err->msg, sizeof err->msg, "road CSV %s:%ld: profile must start at abscissa <= 0, got %g", path,
                     lineno, a);
            goto out;
        }
        if (n == cap) {
            size_t ncap = cap ? 2 * cap : 1024;
            if (ncap > 50000000u) {
                snprintf(err->msg, sizeof err->msg, "road CSV %s:%ld: more than 5e7 samples", path, lineno);
                goto out;
            }
            double *nx = realloc(xs, ncap * sizeof *nx);
            if (!nx) {
                goto oom;
            }
            xs = nx;
            double *nz = realloc(zs, ncap * sizeof *nz);
            if (!nz) {
                goto oom;
            }
            zs = nz;
            cap = ncap;
        }
        xs[n] = a;
        zs[n] = b;
        ++n;
    }
    if (n < 2) {
        snprintf(err->msg, sizeof err->msg, "road CSV %s: fewer than 2 samples", path);
        goto out;
    }
    r->csv_x = xs;
    r->csv_z = zs;
    r->csv_n = n;
    xs = zs = NULL;
    rc = 0;
    goto out;
oom:
    snprintf(err->msg, sizeof err->msg, "road CSV %s:%ld: out of memory", path, lineno);
out:
    free(xs);
    free(zs);
    fclose(f);
    return rc;
}

int mrobs_road_init(mrobs_road_t *r, const mrobs_road_spec_t *spec, double dt_s, uint64_t seed, mrobs_err_t *err)
{
    memset(r, 0, sizeof *r);
    r->spec = *spec;
    mrobs_rng_seed(&r->rng, seed, 1u);
    switch (spec->type) {
    case MROBS_ROAD_ISO8608: {
        const double gd = mrobs_iso8608_gd_n0_m3(spec->iso_class);
        const double nc = spec->iso_nc_per_m;
        const double dx = spec->speed_mps * dt_s;
        const double n0 = 0.1;
        const double var = 3.14159265358979323846 * n0 * n0 * gd / (2.0 * nc);
        r->iso_a = exp(-TWO_PI * nc * dx);
        r->iso_sigma = sqrt(var * (1.0 - r->iso_a * r->iso_a));
        break;
    }
    case MROBS_ROAD_CSV:
        if (load_csv(r, err) != 0) {
            return -1;
        }
        break;
    default:
        break;
    }
    r->t0_s = 0.0;
    r->t1_s = 0.0;
    r->z0_m = r->z1_m = 0.0;
    return 0;
}

void mrobs_road_free(mrobs_road_t *r)
{
    free(r->csv_x);
    free(r->csv_z);
    r->csv_x = r->csv_z = NULL;
    r->csv_n = 0;
}

void mrobs_road_begin_step(mrobs_road_t *r, double t0_s, double dt_s)
{
    r->t0_s = t0_s;
    r->t1_s = t0_s + dt_s;
    if (r->spec.type == MROBS_ROAD_ISO8608) {
        r->z0_m = r->z1_m;
        r->z1_m = r->iso_a * r->z0_m + r->iso_sigma * mrobs_rng_normal(&r->rng);
    }
}

static void eval_csv(const mrobs_road_t *r, double t_s, double *z, double *zd)
{
    const double scale = r->csv_spatial ? r->spec.speed_mps : 1.0;
    const double a = t_s * scale;
    const double *xs = r->csv_x;
    const size_t n = r->csv_n;
    if (a <= xs[0]) {
        *z = r->csv_z[0];
        *zd = 0.0;
        return;
    }
    if (a >= xs[n - 1]) {
        *z = r->csv_z[n - 1];   /* held beyond the end (init checks the scenario is covered) */
        *zd = 0.0;
        return;
    }
    size_t lo = 0, hi = n - 1;   /* xs[lo] <= a < xs[hi] */
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (xs[mid] <= a) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    const double slope = (r->csv_z[hi] - r->csv_z[lo]) / (xs[hi] - xs[lo]);
    *z = r->csv_z[lo] + slope * (a - xs[lo]);
    *zd = slope * scale;
}

void mrobs_road_eval(const mrobs_road_t *r, double t_s, double *z_m, double *zdot_mps)
{
    const mrobs_road_spec_t *sp = &r->spec;
    double z = 0.0, zd = 0.0;
    switch (sp->type) {
    case MROBS_ROAD_FLAT:
        break;
    case MROBS_ROAD_SINE: {
        const double w = TWO_PI * sp->freq_Hz;
        z = sp->amp_m * sin(w * t_s);
        zd = sp->amp_m * w * cos(w * t_s);
        break;
    }
    case MROBS_ROAD_ISO8608: {
        const double dt = r->t1_s - r->t0_s;
        const double f = dt > 0.0 ? (t_s - r->t0_s) / dt : 0.0;
        z = r->z0_m + (r->z1_m - r->z0_m) * f;
        zd = dt > 0.0 ? (r->z1_m - r->z0_m) / dt : 0.0;
        break;
    }
    case MROBS_ROAD_BUMP: {
        const double s = sp->speed_mps * (t_s - sp->t_start_s);
        if (s > 0.0 && s < sp->length_m) {
            const double ph = TWO_PI * s / sp->length_m;
            z = 0.5 * sp->amp_m * (1.0 - cos(ph));
            zd = 0.5 * sp->amp_m * sin(ph) * TWO_PI * sp->speed_mps / sp->length_m;
        }
        break;
    }
    case MROBS_ROAD_POTHOLE: {
        const double s = sp->speed_mps * (t_s - sp->t_start_s);
        const double L = sp->length_m, rr = sp->ramp_m, h = sp->amp_m;
        if (s <= 0.0 || s >= L) {
            break;
        }
        if (rr > 0.0 && s < rr) {
            z = -h * s / rr;
            zd = -h * sp->speed_mps / rr;
        } else if (rr > 0.0 && s > L - rr) {
            z = -h * (L - s) / rr;
            zd = h * sp->speed_mps / rr;
        } else {
            z = -h;
        }
        break;
    }
    case MROBS_ROAD_STEP: {
        const double s = sp->speed_mps * (t_s - sp->t_start_s);
        const double rr = sp->ramp_m, h = sp->amp_m;
        if (s <= 0.0) {
            break;
        }
        if (rr > 0.0 && s < rr) {
            z = h * s / rr;
            zd = h * sp->speed_mps / rr;
        } else {
            z = h;
        }
        break;
    }
    case MROBS_ROAD_CSV:
        eval_csv(r, t_s, &z, &zd);
        break;
    }
    *z_m = z;
    *zdot_mps = zd;
}
