/* Named scenarios and current schedules for host_sim. */
#include "mrobs/plant.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char NAMES[] =
    "paper-2hz-low, paper-2hz-high, paper-3hz-low, paper-3hz-high, paper-4hz-low, paper-4hz-high, "
    "iso-<A..H>-<speed m/s> (e.g. iso-B-15), sine-<f>hz-<amp>mm (e.g. sine-1.2hz-20mm), bump, pothole, step, "
    "flat, csv";

const char *mrobs_scenario_names(void) { return NAMES; }

static void base(mrobs_scenario_t *sc, const char *name)
{
    memset(sc, 0, sizeof *sc);
    snprintf(sc->name, sizeof sc->name, "%s", name);
    sc->road.iso_nc_per_m = 0.01;
    sc->current.type = MROBS_CURRENT_CONST;
    sc->current.i0_A = 0.5;
    sc->duration_s = 30.0;
    sc->seed = 1u;
}

/* Parse a whole string as a finite double. */
static int parse_num(const char *s, double *v)
{
    if (!s || !*s) {
        return -1;
    }
    char *end = NULL;
    errno = 0;
    const double x = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE || !isfinite(x)) {
        return -1;
    }
    *v = x;
    return 0;
}

int mrobs_scenario_from_name(const char *name, mrobs_scenario_t *sc, mrobs_err_t *err)
{
    base(sc, name);
    /* Paper section IV: 2 Hz / 14.8 mm, 3 Hz / 10 mm, 4 Hz / 8.2 mm sine roads, 30 s, current
     * stepped at 15 s from 0 A to the "low" or "high" level (0.5 A / 1.0 A here; the paper's rig
     * used 1.06 A / 2.12 A). */
    static const struct {
        const char *tag;
        double f, a;
    } sines[3] = {{"2hz", 2.0, 14.8e-3}, {"3hz", 3.0, 10e-3}, {"4hz", 4.0, 8.2e-3}};
    for (int i = 0; i < 3; ++i) {
        char lo[32], hi[32];
        snprintf(lo, sizeof lo, "paper-%s-low", sines[i].tag);
        snprintf(hi, sizeof hi, "paper-%s-high", sines[i].tag);
        const int is_lo = strcmp(name, lo) == 0, is_hi = strcmp(name, hi) == 0;
        if (is_lo || is_hi) {
            sc->road.type = MROBS_ROAD_SINE;
            sc->road.freq_Hz = sines[i].f;
            sc->road.amp_m = sines[i].a;
            sc->current.type = MROBS_CURRENT_STEP;
            sc->current.i0_A = 0.0;
            sc->current.i1_A = is_lo ? 0.5 : 1.0;
            sc->current.t_step_s = 15.0;
            sc->duration_s = 30.0;
            return 0;
        }
    }
    if (strncmp(name, "iso-", 4) == 0) {
        const char c = (char)toupper((unsigned char)name[4]);
        double v = 0.0;
        if (c < 'A' || c > 'H' || name[5] != '-' || parse_num(name + 6, &v) != 0 || !(v > 0.0 && v <= 100.0)) {
            snprintf(err->msg, sizeof err->msg,
                     "scenario '%.40s': want iso-<class A..H>-<speed m/s in (0, 100]>, e.g. iso-B-15", name);
            return -1;
        }
        sc->road.type = MROBS_ROAD_ISO8608;
        sc->road.iso_class = c - 'A';
        sc->road.speed_mps = v;
        return 0;
    }
    if (strncmp(name, "sine-", 5) == 0) {
        /* sine-<f>hz-<amp>mm: any sine road, constant 0.5 A, 10 s */
        char buf[64];
        snprintf(buf, sizeof buf, "%s", name + 5);
        char *hz = strstr(buf, "hz-");
        const size_t len = strlen(buf);
        double f = 0.0, a = 0.0;
        int ok = hz != NULL && len > 2 && strcmp(buf + len - 2, "mm") == 0;
        if (ok) {
            *hz = '\0';
            buf[len - 2] = '\0';
            ok = parse_num(buf, &f) == 0 && parse_num(hz + 3, &a) == 0 && f > 0.0 && f <= 100.0 && a > 0.0 &&
                 a <= 500.0;
        }
        if (!ok) {
            snprintf(err->msg, sizeof err->msg,
                     "scenario '%.40s': want sine-<f Hz in (0, 100]>hz-<amplitude mm in (0, 500]>mm, e.g. sine-1.2hz-20mm",
                     name);
            return -1;
        }
        sc->road.type = MROBS_ROAD_SINE;
        sc->road.freq_Hz = f;
        sc->road.amp_m = a * 1e-3;
        sc->duration_s = 10.0;
        return 0;
    }
    if (strcmp(name, "bump") == 0) {
        /* 50 mm high, 0.5 m long (1 - cos) bump at 10 m/s, reached at t = 1 s */
        sc->road.type = MROBS_ROAD_BUMP;
        sc->road.amp_m = 0.05;
        sc->road.length_m = 0.5;
        sc->road.speed_mps = 10.0;
        sc->road.t_start_s = 1.0;
        sc->duration_s = 4.0;
        return 0;
    }
    if (strcmp(name, "pothole") == 0) {
        /* 50 mm deep, 0.5 m long, 10 mm edge ramps at 15 m/s (point contact: no tyre enveloping) */
        sc->road.type = MROBS_ROAD_POTHOLE;
        sc->road.amp_m = 0.05;
        sc->road.length_m = 0.5;
        sc->road.ramp_m = 0.01;
        sc->road.speed_mps = 15.0;
        sc->road.t_start_s = 1.0;
        sc->duration_s = 4.0;
        return 0;
    }
    if (strcmp(name, "step") == 0) {
        /* 30 mm up-step (kerb) with a 10 mm ramp at 10 m/s */
        sc->road.type = MROBS_ROAD_STEP;
        sc->road.amp_m = 0.03;
        sc->road.ramp_m = 0.01;
        sc->road.speed_mps = 10.0;
        sc->road.t_start_s = 1.0;
        sc->duration_s = 4.0;
        return 0;
    }
    if (strcmp(name, "flat") == 0) {
        sc->road.type = MROBS_ROAD_FLAT;
        sc->duration_s = 5.0;
        return 0;
    }
    if (strcmp(name, "csv") == 0) {
        sc->road.type = MROBS_ROAD_CSV;
        sc->road.speed_mps = 10.0;
        sc->duration_s = 0.0; /* 0: to the end of the profile (set at init) */
        return 0;
    }
    snprintf(err->msg, sizeof err->msg, "unknown scenario '%.60s'; known: %s", name, NAMES);
    return -1;
}

int mrobs_current_spec_parse(const char *text, mrobs_current_spec_t *c, mrobs_err_t *err)
{
    char buf[128];
    if (strlen(text) >= sizeof buf) {
        snprintf(err->msg, sizeof err->msg, "--current: too long");
        return -1;
    }
    snprintf(buf, sizeof buf, "%s", text);
    char *parts[6] = {0};
    int n = 0;
    char *save = NULL;
    for (char *tok = strtok_r(buf, ":", &save); tok && n < 6; tok = strtok_r(NULL, ":", &save)) {
        parts[n++] = tok;
    }
    double v[5] = {0};
    for (int i = 1; i < n; ++i) {
        if (parse_num(parts[i], &v[i - 1]) != 0) {
            snprintf(err->msg, sizeof err->msg, "--current %.60s: field %d '%.20s' is not a finite number", text, i + 1,
                     parts[i]);
            return -1;
        }
    }
    memset(c, 0, sizeof *c);
    if (n == 2 && strcmp(parts[0], "const") == 0) {
        c->type = MROBS_CURRENT_CONST;
        c->i0_A = v[0];
    } else if (n == 4 && strcmp(parts[0], "step") == 0) {
        c->type = MROBS_CURRENT_STEP;
        c->t_step_s = v[0];
        c->i0_A = v[1];
        c->i1_A = v[2];
    } else if (n == 5 && strcmp(parts[0], "pwm") == 0) {
        c->type = MROBS_CURRENT_PWM;
        c->period_s = v[0];
        c->duty = v[1];
        c->i0_A = v[2];
        c->i1_A = v[3];
    } else if ((n == 2 || n == 3) && strcmp(parts[0], "skyhook") == 0) {
        c->type = MROBS_CURRENT_SKYHOOK;
        c->c_sky_Ns_per_m = v[0];
        c->i0_A = 0.0;
        c->i1_A = (n == 3) ? v[1] : 1.0;
    } else {
        snprintf(err->msg, sizeof err->msg,
                 "--current '%.60s': want const:I | step:T:I0:I1 | pwm:PERIOD:DUTY:ILO:IHI | skyhook:C_NS_PER_M[:IMAX]",
                 text);
        return -1;
    }
    return 0;
}

static int sbad(mrobs_err_t *err, const char *field, double v, const char *want)
{
    snprintf(err->msg, sizeof err->msg, "scenario %s = %g: %s", field, v, want);
    return -1;
}

#define SCHECK(cond, field, v, want)          \
    do {                                      \
        if (!(isfinite(v) && (cond))) {       \
            return sbad(err, field, v, want); \
        }                                     \
    } while (0)

int mrobs_scenario_validate(const mrobs_scenario_t *sc, mrobs_err_t *err)
{
    const mrobs_road_spec_t *r = &sc->road;
    SCHECK(sc->duration_s >= 0.0 && sc->duration_s <= 1e6, "duration_s", sc->duration_s, "want (0, 1e6] s");
    if (sc->duration_s <= 0.0 && r->type != MROBS_ROAD_CSV) {
        return sbad(err, "duration_s", sc->duration_s, "want (0, 1e6] s");
    }
    switch (r->type) {
    case MROBS_ROAD_FLAT:
        break;
    case MROBS_ROAD_SINE:
        SCHECK(r->amp_m > 0.0 && r->amp_m <= 0.5, "road.amp_m", r->amp_m, "want (0, 0.5] m");
        SCHECK(r->freq_Hz > 0.0 && r->freq_Hz <= 100.0, "road.freq_Hz", r->freq_Hz, "want (0, 100] Hz");
        break;
    case MROBS_ROAD_ISO8608:
        if (r->iso_class < 0 || r->iso_class > 7) {
            return sbad(err, "road.iso_class", (double)r->iso_class, "want 0..7 (A..H)");
        }
        SCHECK(r->speed_mps > 0.0 && r->speed_mps <= 100.0, "road.speed_mps", r->speed_mps, "want (0, 100] m/s");
        SCHECK(r->iso_nc_per_m > 0.0 && r->iso_nc_per_m < 1.0, "road.iso_nc_per_m", r->iso_nc_per_m,
               "want (0, 1) cycles/m");
        break;
    case MROBS_ROAD_BUMP:
    case MROBS_ROAD_POTHOLE:
    case MROBS_ROAD_STEP:
        SCHECK(r->amp_m > 0.0 && r->amp_m <= 0.5, "road.height_m", r->amp_m, "want (0, 0.5] m");
        SCHECK(r->speed_mps > 0.0 && r->speed_mps <= 100.0, "road.speed_mps", r->speed_mps, "want (0, 100] m/s");
        SCHECK(r->t_start_s >= 0.0, "road.t_start_s", r->t_start_s, "want >= 0 s");
        SCHECK(r->ramp_m >= 0.0 && r->ramp_m <= 10.0, "road.ramp_m", r->ramp_m, "want [0, 10] m");
        if (r->type != MROBS_ROAD_STEP) {
            SCHECK(r->length_m > 0.0 && r->length_m <= 100.0, "road.length_m", r->length_m, "want (0, 100] m");
            SCHECK(2.0 * r->ramp_m <= r->length_m, "road.ramp_m", r->ramp_m, "want 2 ramp <= length");
        }
        break;
    case MROBS_ROAD_CSV:
        if (r->csv_path[0] == '\0') {
            snprintf(err->msg, sizeof err->msg, "scenario csv: no road profile given (--road-csv FILE)");
            return -1;
        }
        SCHECK(r->speed_mps > 0.0 && r->speed_mps <= 100.0, "road.speed_mps", r->speed_mps, "want (0, 100] m/s");
        break;
    }
    const mrobs_current_spec_t *c = &sc->current;
    SCHECK(c->i0_A >= 0.0 && c->i0_A <= 100.0, "current.i0_A", c->i0_A, "want [0, 100] A");
    SCHECK(c->i1_A >= 0.0 && c->i1_A <= 100.0, "current.i1_A", c->i1_A, "want [0, 100] A");
    if (c->type == MROBS_CURRENT_STEP) {
        SCHECK(c->t_step_s >= 0.0, "current.t_step_s", c->t_step_s, "want >= 0 s");
    }
    if (c->type == MROBS_CURRENT_PWM) {
        SCHECK(c->period_s > 0.0 && c->period_s <= 1e3, "current.period_s", c->period_s, "want (0, 1e3] s");
        SCHECK(c->duty >= 0.0 && c->duty <= 1.0, "current.duty", c->duty, "want [0, 1]");
    }
    if (c->type == MROBS_CURRENT_SKYHOOK) {
        SCHECK(c->c_sky_Ns_per_m >= 0.0 && c->c_sky_Ns_per_m <= 1e6, "current.c_sky_Ns_per_m", c->c_sky_Ns_per_m,
               "want [0, 1e6] N s/m");
        SCHECK(c->i1_A > c->i0_A, "current.i1_A", c->i1_A, "skyhook maximum must exceed the minimum");
    }
    return 0;
}
