/* host_sim parameter files: strict key = value files and the project's JSON files (cJSON). */
#include "mrobs/sim_params.h"

#include <cjson/cJSON.h>
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    const char *key;
    size_t off; /* offset of a double in mrobs_plant_params_t */
} key_t_;

#define K(name, field) {name, offsetof(mrobs_plant_params_t, field)}
static const key_t_ KEYS[] = {
    K("vehicle.m_s_kg", vehicle.m_s_kg),
    K("vehicle.m_u_kg", vehicle.m_u_kg),
    K("vehicle.k_s_N_per_m", vehicle.k_s_N_per_m),
    K("vehicle.k_t_N_per_m", vehicle.k_t_N_per_m),
    K("vehicle.c_t_Ns_per_m", vehicle.c_t_Ns_per_m),
    K("damper.c0a_Ns_per_m", bw.c0a_Ns_per_m),
    K("damper.c0b_Ns_per_mA", bw.c0b_Ns_per_mA),
    K("damper.k0_N_per_m", bw.k0_N_per_m),
    K("damper.alpha_a_N_per_m", bw.alpha_a_N_per_m),
    K("damper.alpha_b_N_per_mA", bw.alpha_b_N_per_mA),
    K("damper.A", bw.A),
    K("damper.beta_per_m_n", bw.beta_per_m_n),
    K("damper.gamma_per_m_n", bw.gamma_per_m_n),
    K("damper.n", bw.n),
    K("damper.eta_per_s", bw.eta_per_s),
    K("spencer.c0a_Ns_per_m", spencer.c0a_Ns_per_m),
    K("spencer.c0b_Ns_per_mA", spencer.c0b_Ns_per_mA),
    K("spencer.k0_N_per_m", spencer.k0_N_per_m),
    K("spencer.c1a_Ns_per_m", spencer.c1a_Ns_per_m),
    K("spencer.c1b_Ns_per_mA", spencer.c1b_Ns_per_mA),
    K("spencer.k1_N_per_m", spencer.k1_N_per_m),
    K("spencer.x0_m", spencer.x0_m),
    K("spencer.alpha_a_N_per_m", spencer.alpha_a_N_per_m),
    K("spencer.alpha_b_N_per_mA", spencer.alpha_b_N_per_mA),
    K("spencer.A", spencer.A),
    K("spencer.beta_per_m_n", spencer.beta_per_m_n),
    K("spencer.gamma_per_m_n", spencer.gamma_per_m_n),
    K("spencer.n", spencer.n),
    K("driver.i_max_A", i_max_A),
    K("sensor.sprung.noise_rms_mps2", sensor_sprung.noise_rms_mps2),
    K("sensor.sprung.bias_mps2", sensor_sprung.bias_mps2),
    K("sensor.sprung.scale_error", sensor_sprung.scale_error),
    K("sensor.sprung.range_mps2", sensor_sprung.range_mps2),
    K("sensor.sprung.lsb_mps2", sensor_sprung.lsb_mps2),
    K("sensor.sprung.bandwidth_Hz", sensor_sprung.bandwidth_Hz),
    K("sensor.sprung.average_over_sample", sensor_sprung.average_over_sample),
    K("sensor.unsprung.noise_rms_mps2", sensor_unsprung.noise_rms_mps2),
    K("sensor.unsprung.bias_mps2", sensor_unsprung.bias_mps2),
    K("sensor.unsprung.scale_error", sensor_unsprung.scale_error),
    K("sensor.unsprung.range_mps2", sensor_unsprung.range_mps2),
    K("sensor.unsprung.lsb_mps2", sensor_unsprung.lsb_mps2),
    K("sensor.unsprung.bandwidth_Hz", sensor_unsprung.bandwidth_Hz),
    K("sensor.unsprung.average_over_sample", sensor_unsprung.average_over_sample),
    K("integrator.rtol", integrator.rtol),
    K("sim.dt_s", dt_s),
};
#undef K
#define NKEYS (sizeof KEYS / sizeof KEYS[0])
/* keys handled specially, after the table */
#define KEY_MODEL NKEYS
#define KEY_MAXSUB (NKEYS + 1)
#define KEY_DENS_S (NKEYS + 2)
#define KEY_DENS_U (NKEYS + 3)
#define KEY_LIFTOFF (NKEYS + 4)
#define NALL (NKEYS + 5)

static double *field(mrobs_plant_params_t *p, size_t i) { return (double *)(void *)((char *)p + KEYS[i].off); }
static const double *cfield(const mrobs_plant_params_t *p, size_t i)
{
    return (const double *)(const void *)((const char *)p + KEYS[i].off);
}

static char *trim(char *s)
{
    while (isspace((unsigned char)*s)) {
        ++s;
    }
    char *e = s + strlen(s);
    while (e > s && isspace((unsigned char)e[-1])) {
        *--e = '\0';
    }
    return s;
}

static int parse_finite(const char *s, double *v)
{
    char *end = NULL;
    errno = 0;
    const double x = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE || !isfinite(x)) {
        return -1;
    }
    *v = x;
    return 0;
}

int mrobs_params_load_kv(const char *path, mrobs_plant_params_t *p, mrobs_err_t *err)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err->msg, sizeof err->msg, "%s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    long seen[NALL];
    memset(seen, 0, sizeof seen);
    double dens[2] = {-1.0, -1.0};
    char buf[512];
    long ln = 0;
    int rc = -1;
    while (fgets(buf, sizeof buf, f)) {
        ++ln;
        if (strchr(buf, '\n') == NULL && !feof(f)) {
            snprintf(err->msg, sizeof err->msg, "%s:%ld: line too long", path, ln);
            goto out;
        }
        char *hash = strchr(buf, '#');
        if (hash) {
            *hash = '\0';
        }
        char *line = trim(buf);
        if (*line == '\0') {
            continue;
        }
        char *eq = strchr(line, '=');
        if (!eq) {
            snprintf(err->msg, sizeof err->msg, "%s:%ld: want 'key = value', got '%.60s'", path, ln, line);
            goto out;
        }
        *eq = '\0';
        char *key = trim(line);
        char *val = trim(eq + 1);
        size_t idx = NALL;
        for (size_t i = 0; i < NKEYS; ++i) {
            if (strcmp(key, KEYS[i].key) == 0) {
                idx = i;
            }
        }
        if (strcmp(key, "damper.model") == 0) idx = KEY_MODEL;
        if (strcmp(key, "integrator.max_substeps") == 0) idx = KEY_MAXSUB;
        if (strcmp(key, "sensor.sprung.noise_density_mps2_per_rtHz") == 0) idx = KEY_DENS_S;
        if (strcmp(key, "sensor.unsprung.noise_density_mps2_per_rtHz") == 0) idx = KEY_DENS_U;
        if (strcmp(key, "vehicle.tyre_lift_off") == 0) idx = KEY_LIFTOFF;
        if (idx == NALL) {
            snprintf(err->msg, sizeof err->msg, "%s:%ld: unknown key '%.60s'", path, ln, key);
            goto out;
        }
        if (seen[idx]) {
            snprintf(err->msg, sizeof err->msg, "%s:%ld: key '%.60s' repeated (first at line %ld)", path, ln, key,
                     seen[idx]);
            goto out;
        }
        seen[idx] = ln;
        if (*val == '\0') {
            snprintf(err->msg, sizeof err->msg, "%s:%ld: %s: empty value", path, ln, key);
            goto out;
        }
        if (idx == KEY_MODEL) {
            if (strcmp(val, "bouc-wen") == 0) {
                p->model = MROBS_DAMPER_BOUC_WEN;
            } else if (strcmp(val, "spencer") == 0) {
                p->model = MROBS_DAMPER_SPENCER;
            } else {
                snprintf(err->msg, sizeof err->msg, "%s:%ld: damper.model: want bouc-wen or spencer, got '%.40s'", path,
                         ln, val);
                goto out;
            }
            continue;
        }
        double v;
        if (parse_finite(val, &v) != 0) {
            snprintf(err->msg, sizeof err->msg, "%s:%ld: %s: '%.40s' is not a finite number", path, ln, key, val);
            goto out;
        }
        if (idx == KEY_LIFTOFF) {
            if (strcmp(val, "0") != 0 && strcmp(val, "1") != 0) {
                snprintf(err->msg, sizeof err->msg, "%s:%ld: %s: want 0 or 1, got '%.40s'", path, ln, key, val);
                goto out;
            }
            p->vehicle.tyre_lift_off = val[0] == '1';
        } else if (idx == KEY_MAXSUB) {
            if (!(v >= 1.0 && v <= 1e7) || floor(v) < v) {
                snprintf(err->msg, sizeof err->msg, "%s:%ld: %s: want an integer in [1, 1e7], got '%.40s'", path, ln,
                         key, val);
                goto out;
            }
            p->integrator.max_substeps = (uint32_t)v;
        } else if (idx == KEY_DENS_S || idx == KEY_DENS_U) {
            if (!(v >= 0.0)) {
                snprintf(err->msg, sizeof err->msg, "%s:%ld: %s: want >= 0, got '%.40s'", path, ln, key, val);
                goto out;
            }
            dens[idx - KEY_DENS_S] = v;
        } else {
            *field(p, idx) = v;
        }
    }
    if (ferror(f)) {
        snprintf(err->msg, sizeof err->msg, "%s: read error", path);
        goto out;
    }
    static const char *const rms_key[2] = {"sensor.sprung.noise_rms_mps2", "sensor.unsprung.noise_rms_mps2"};
    mrobs_sensor_params_t *chan[2] = {&p->sensor_sprung, &p->sensor_unsprung};
    for (int c = 0; c < 2; ++c) {
        if (dens[c] < 0.0) {
            continue;
        }
        for (size_t i = 0; i < NKEYS; ++i) {
            if (strcmp(KEYS[i].key, rms_key[c]) == 0 && seen[i]) {
                snprintf(err->msg, sizeof err->msg, "%s:%ld: give %s or the noise density, not both", path,
                         seen[KEY_DENS_S + (size_t)c], rms_key[c]);
                goto out;
            }
        }
        /* white noise flat to Nyquist: rms = density * sqrt(fs / 2) */
        chan[c]->noise_rms_mps2 = dens[c] * sqrt(0.5 / p->dt_s);
    }
    rc = 0;
out:
    fclose(f);
    return rc;
}

void mrobs_params_write(FILE *f, const mrobs_plant_params_t *p)
{
    fprintf(f, "damper.model = %s\n", p->model == MROBS_DAMPER_SPENCER ? "spencer" : "bouc-wen");
    for (size_t i = 0; i < NKEYS; ++i) {
        fprintf(f, "%s = %.17g\n", KEYS[i].key, *cfield(p, i));
    }
    fprintf(f, "vehicle.tyre_lift_off = %d\n", p->vehicle.tyre_lift_off);
    fprintf(f, "integrator.max_substeps = %u\n", (unsigned)p->integrator.max_substeps);
}

/* ------------------------------------------------------------------ JSON */
static cJSON *read_json(const char *path, mrobs_err_t *err)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err->msg, sizeof err->msg, "%s: cannot open: %s", path, strerror(errno));
        return NULL;
    }
    if (fseek(f, 0, SEEK_END) != 0) {
        fclose(f);
        snprintf(err->msg, sizeof err->msg, "%s: cannot seek", path);
        return NULL;
    }
    const long len = ftell(f);
    if (len < 0 || len > (16L << 20)) {
        fclose(f);
        snprintf(err->msg, sizeof err->msg, "%s: size %ld outside [0, 16 MiB]", path, len);
        return NULL;
    }
    rewind(f);
    char *buf = malloc((size_t)len + 1u);
    if (!buf) {
        fclose(f);
        snprintf(err->msg, sizeof err->msg, "%s: out of memory", path);
        return NULL;
    }
    const size_t got = fread(buf, 1, (size_t)len, f);
    fclose(f);
    buf[got] = '\0';
    const char *end = NULL;
    cJSON *root = cJSON_ParseWithOpts(buf, &end, 1);
    if (!root) {
        long line = 1;
        const char *stop = end ? end : cJSON_GetErrorPtr();
        for (const char *c = buf; stop && c < stop && *c; ++c) {
            if (*c == '\n') {
                ++line;
            }
        }
        snprintf(err->msg, sizeof err->msg, "%s:%ld: invalid JSON (NaN/Infinity are not JSON)", path, line);
    } else if (!cJSON_IsObject(root)) {
        snprintf(err->msg, sizeof err->msg, "%s: top level is not a JSON object", path);
        cJSON_Delete(root);
        root = NULL;
    }
    free(buf);
    return root;
}

static const cJSON *get_obj(const cJSON *parent, const char *name, const char *path, const char *where,
                            mrobs_err_t *err)
{
    const cJSON *o = cJSON_GetObjectItemCaseSensitive(parent, name);
    if (!cJSON_IsObject(o)) {
        snprintf(err->msg, sizeof err->msg, "%s: %s%s%s: %s", path, where, *where ? "." : "", name,
                 o ? "is not an object" : "missing");
        return NULL;
    }
    return o;
}

/* Copy the listed number fields of obj into doubles; all required unless optional[i]. */
static int get_nums(const cJSON *obj, const char *prefix, const char *const *names, double *const *dst,
                    const int *optional, size_t n, const char *path, mrobs_err_t *err)
{
    for (size_t i = 0; i < n; ++i) {
        const cJSON *it = cJSON_GetObjectItemCaseSensitive(obj, names[i]);
        if (!it) {
            if (optional && optional[i]) {
                continue;
            }
            snprintf(err->msg, sizeof err->msg, "%s: missing key %s.%s", path, prefix, names[i]);
            return -1;
        }
        if (!cJSON_IsNumber(it) || !isfinite(it->valuedouble)) {
            snprintf(err->msg, sizeof err->msg, "%s: %s.%s is not a finite number", path, prefix, names[i]);
            return -1;
        }
        *dst[i] = it->valuedouble;
    }
    return 0;
}

int mrobs_params_load_design_json(const char *path, mrobs_plant_params_t *p, mrobs_err_t *err)
{
    cJSON *root = read_json(path, err);
    if (!root) {
        return -1;
    }
    int rc = -1;
    const cJSON *d = get_obj(root, "damper", path, "", err);
    const cJSON *v = d ? get_obj(root, "vehicle", path, "", err) : NULL;
    if (d && v) {
        mrobs_bouc_wen_params_t *b = &p->bw;
        const char *dn[] = {"c0a_Ns_per_m", "c0b_Ns_per_mA", "k0_N_per_m", "alpha_a_N_per_m", "alpha_b_N_per_mA",
                            "A", "beta_per_m_n", "gamma_per_m_n", "n", "eta_per_s"};
        double *dd[] = {&b->c0a_Ns_per_m, &b->c0b_Ns_per_mA, &b->k0_N_per_m, &b->alpha_a_N_per_m,
                        &b->alpha_b_N_per_mA, &b->A, &b->beta_per_m_n, &b->gamma_per_m_n, &b->n, &b->eta_per_s};
        const char *vn[] = {"m_s_kg", "m_u_kg", "k_s_N_per_m", "k_t_N_per_m", "c_t_Ns_per_m"};
        double *vd[] = {&p->vehicle.m_s_kg, &p->vehicle.m_u_kg, &p->vehicle.k_s_N_per_m, &p->vehicle.k_t_N_per_m,
                        &p->vehicle.c_t_Ns_per_m};
        const int vopt[] = {0, 0, 0, 0, 1};
        if (get_nums(d, "damper", dn, dd, NULL, 10, path, err) == 0 &&
            get_nums(v, "vehicle", vn, vd, vopt, 5, path, err) == 0) {
            rc = 0;
        }
    }
    cJSON_Delete(root);
    return rc;
}

int mrobs_params_load_spencer_json(const char *path, mrobs_plant_params_t *p, mrobs_err_t *err)
{
    cJSON *root = read_json(path, err);
    if (!root) {
        return -1;
    }
    int rc = -1;
    const cJSON *s = get_obj(root, "spencer", path, "", err);
    const cJSON *pp = s ? get_obj(s, "params", path, "spencer", err) : NULL;
    if (pp) {
        mrobs_spencer_params_t *q = &p->spencer;
        const char *nm[] = {"c0a_Ns_per_m", "c0b_Ns_per_mA", "k0_N_per_m", "c1a_Ns_per_m", "c1b_Ns_per_mA",
                            "k1_N_per_m", "x0_m", "alpha_a_N_per_m", "alpha_b_N_per_mA", "A",
                            "beta_per_m_n", "gamma_per_m_n", "n"};
        double *dd[] = {&q->c0a_Ns_per_m, &q->c0b_Ns_per_mA, &q->k0_N_per_m, &q->c1a_Ns_per_m, &q->c1b_Ns_per_mA,
                        &q->k1_N_per_m, &q->x0_m, &q->alpha_a_N_per_m, &q->alpha_b_N_per_mA, &q->A,
                        &q->beta_per_m_n, &q->gamma_per_m_n, &q->n};
        /* tools/fit names the current-dependent terms per unit of its command: _mA (current) or,
         * for the NEES voltage-driven prototype, _mV; a V-based set is read as per ampere (the
         * same convention as the built-in Spencer 1997 constants). */
        char alt[3][40];
        const int cur_idx[3] = {1, 4, 8};
        for (int k = 0; k < 3; ++k) {
            const char *base_name = nm[cur_idx[k]];
            if (!cJSON_GetObjectItemCaseSensitive(pp, base_name)) {
                snprintf(alt[k], sizeof alt[k], "%s", base_name);
                alt[k][strlen(alt[k]) - 1] = 'V';
                if (cJSON_GetObjectItemCaseSensitive(pp, alt[k])) {
                    nm[cur_idx[k]] = alt[k];
                }
            }
        }
        if (get_nums(pp, "spencer.params", nm, dd, NULL, 13, path, err) == 0) {
            rc = 0;
        }
    }
    cJSON_Delete(root);
    return rc;
}
