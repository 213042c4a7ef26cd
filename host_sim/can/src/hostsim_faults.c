/* mrobs-hostsim fault injection (see hostsim_faults.h). */
#define _POSIX_C_SOURCE 200809L /* strtok_r */
#include "hostsim_faults.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const KIND_NAMES[] = {"none",    "drop",  "crc", "freeze", "dataid", "dup",
                                         "reorder", "stuck", "sat", "bias",   "delay",  "linkdown"};
#define N_KINDS (sizeof KIND_NAMES / sizeof KIND_NAMES[0])

const char *hf_kind_name(hf_kind_t k)
{
    return ((unsigned)k < N_KINDS) ? KIND_NAMES[k] : "unknown";
}

static int fail(char *err, size_t n, const char *fmt, const char *a, const char *b)
{
    if (err && n) {
        snprintf(err, n, fmt, a, b);
    }
    return -1;
}

static int num(const char *key, const char *s, double lo, double hi, double *out, char *err, size_t n)
{
    char *end = NULL;
    errno = 0;
    const double v = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE || !isfinite(v) || v < lo || v > hi) {
        char range[64];
        snprintf(range, sizeof range, "[%g, %g]", lo, hi);
        fail(err, n, "--fault: %s='%s' is not a number in ", key, s);
        if (err && n && strlen(err) + strlen(range) < n) {
            strcat(err, range);
        }
        return -1;
    }
    *out = v;
    return 0;
}

int hf_parse(const char *spec, uint64_t seed, hf_fault_t *f, char *err, size_t err_len)
{
    char buf[256];
    memset(f, 0, sizeof *f);
    f->kind = HF_NONE;
    f->ch_mask = 1u << HF_SPRUNG;
    f->t0_s = 2.5;
    f->dur_s = 0.0;
    f->p = 1.0;
    mrobs_rng_seed(&f->rng, seed, 0xFA17u);
    if (spec == NULL || *spec == '\0') {
        return 0;
    }
    if (strlen(spec) >= sizeof buf) {
        return fail(err, err_len, "--fault: spec longer than %s characters%s", "255", "");
    }
    strcpy(buf, spec);
    char *save = NULL;
    char *tok = strtok_r(buf, ",", &save);
    size_t k;
    for (k = 0; k < N_KINDS; ++k) {
        if (tok && strcmp(tok, KIND_NAMES[k]) == 0) {
            break;
        }
    }
    if (!tok || k == N_KINDS) {
        return fail(err, err_len,
                    "--fault: unknown kind '%s' (want none, drop, crc, freeze, dataid, dup, reorder, stuck, "
                    "sat, bias, delay, linkdown)%s",
                    tok ? tok : "", "");
    }
    f->kind = (hf_kind_t)k;
    while ((tok = strtok_r(NULL, ",", &save)) != NULL) {
        char *eq = strchr(tok, '=');
        if (!eq) {
            return fail(err, err_len, "--fault: '%s' is not key=value%s", tok, "");
        }
        *eq = '\0';
        const char *key = tok, *val = eq + 1;
        if (strcmp(key, "ch") == 0) {
            if (strcmp(val, "sprung") == 0) {
                f->ch_mask = 1u << HF_SPRUNG;
            } else if (strcmp(val, "unsprung") == 0) {
                f->ch_mask = 1u << HF_UNSPRUNG;
            } else if (strcmp(val, "cmd") == 0) {
                f->ch_mask = 1u << HF_CMD;
            } else if (strcmp(val, "accel") == 0) {
                f->ch_mask = (1u << HF_SPRUNG) | (1u << HF_UNSPRUNG);
            } else if (strcmp(val, "all") == 0) {
                f->ch_mask = 7u;
            } else {
                return fail(err, err_len,
                            "--fault: ch='%s' unknown (want sprung, unsprung, cmd, accel, all)%s", val, "");
            }
        } else if (strcmp(key, "t0") == 0) {
            if (num(key, val, 0.0, 1e6, &f->t0_s, err, err_len) != 0) {
                return -1;
            }
        } else if (strcmp(key, "dur") == 0) {
            if (num(key, val, 0.0, 1e6, &f->dur_s, err, err_len) != 0) {
                return -1;
            }
        } else if (strcmp(key, "p") == 0) {
            if (num(key, val, 0.0, 1.0, &f->p, err, err_len) != 0) {
                return -1;
            }
        } else if (strcmp(key, "value") == 0) {
            if (num(key, val, -1e4, 1e4, &f->value, err, err_len) != 0) {
                return -1;
            }
            f->have_value = 1;
        } else if (strcmp(key, "delay_ms") == 0) {
            if (num(key, val, 0.0, 40.0, &f->delay_ms, err, err_len) != 0 ||
                f->delay_ms != floor(f->delay_ms)) {
                return fail(err, err_len, "--fault: delay_ms='%s': want a whole number of ms in [0, 40]%s",
                            val, "");
            }
        } else if (strcmp(key, "jitter_ms") == 0) {
            if (num(key, val, 0.0, 20.0, &f->jitter_ms, err, err_len) != 0 ||
                f->jitter_ms != floor(f->jitter_ms)) {
                return fail(err, err_len, "--fault: jitter_ms='%s': want a whole number of ms in [0, 20]%s",
                            val, "");
            }
        } else {
            return fail(err, err_len,
                        "--fault: unknown key '%s' (want ch, t0, dur, p, value, delay_ms, jitter_ms)%s", key,
                        "");
        }
    }
    if (f->kind == HF_BIAS && !f->have_value) {
        return fail(err, err_len, "--fault: bias needs value=OFFSET (m/s^2)%s%s", "", "");
    }
    if ((f->kind == HF_STUCK || f->kind == HF_SAT || f->kind == HF_BIAS) && (f->ch_mask & (1u << HF_CMD))) {
        return fail(err, err_len,
                    "--fault: %s acts on accelerometer values: ch must be sprung, unsprung or accel%s",
                    hf_kind_name(f->kind), "");
    }
    if (f->kind == HF_LINKDOWN && f->dur_s <= 0.0) {
        return fail(err, err_len,
                    "--fault: linkdown needs dur > 0 (the interface comes back up at t0 + dur)%s%s", "", "");
    }
    return 0;
}

int hf_active(const hf_fault_t *f, double t_s)
{
    if (f->kind == HF_NONE) {
        return 0;
    }
    /* 1e-9: sample times are k * 1 ms in double; t0 = 2.5 must include the sample at 2.5 s */
    if (t_s < f->t0_s - 1e-9) {
        return 0;
    }
    return (f->dur_s <= 0.0) || (t_s < f->t0_s + f->dur_s - 1e-9);
}

uint32_t hf_apply_values(hf_fault_t *f, double t_s, double *accel_sprung_mps2, double *accel_unsprung_mps2)
{
    double *v[2] = {accel_sprung_mps2, accel_unsprung_mps2};
    uint32_t changed = 0u;
    if (!hf_active(f, t_s) || (f->kind != HF_STUCK && f->kind != HF_SAT && f->kind != HF_BIAS)) {
        return 0u;
    }
    for (int c = 0; c < 2; ++c) {
        if (!(f->ch_mask & (1u << c))) {
            continue;
        }
        switch (f->kind) {
        case HF_STUCK:
            if (!f->held_have[c]) {
                f->held[c] = f->have_value ? f->value : *v[c];
                f->held_have[c] = 1;
            }
            *v[c] = f->held[c];
            break;
        case HF_SAT:
            /* beyond either sensor's range: build_frames clamps to the saturation code */
            *v[c] = (*v[c] >= 0.0) ? 1e6 : -1e6;
            break;
        default:
            *v[c] += f->value;
            break;
        }
        changed |= 1u << c;
        f->events++;
    }
    return changed;
}

uint32_t hf_frame_action(hf_fault_t *f, double t_s, int i, uint8_t *data, uint32_t len,
                         uint8_t (*crc_fn)(uint16_t data_id, const uint8_t *data, uint32_t len),
                         const uint16_t data_id[3])
{
    if (i < 0 || i > 2 || !(f->ch_mask & (1u << i)) || !hf_active(f, t_s) || len < 2u) {
        return 0u;
    }
    switch (f->kind) {
    case HF_DROP:
        if (f->p >= 1.0 || mrobs_rng_uniform(&f->rng) <= f->p) {
            f->events++;
            return HF_A_DROP;
        }
        return 0u;
    case HF_DUP:
        if (f->p >= 1.0 || mrobs_rng_uniform(&f->rng) <= f->p) {
            f->events++;
            return HF_A_DUP;
        }
        return 0u;
    case HF_CRC:
        if (f->p >= 1.0 || mrobs_rng_uniform(&f->rng) <= f->p) {
            const uint64_t r = mrobs_rng_next_u64(&f->rng);
            const uint32_t bit = (uint32_t)(r % (uint64_t)(len * 8u));
            data[bit / 8u] ^= (uint8_t)(1u << (bit % 8u));
            f->events++;
            return HF_A_MODIFIED;
        }
        return 0u;
    case HF_FREEZE:
        if (!f->frozen_have[i]) {
            f->frozen_counter[i] = (uint8_t)(data[1] & 0x0Fu);
            f->frozen_have[i] = 1;
        }
        data[1] = (uint8_t)((data[1] & 0xF0u) | f->frozen_counter[i]);
        data[0] = crc_fn(data_id[i], data, len);
        f->events++;
        return HF_A_MODIFIED;
    case HF_DATAID: {
        const int other = (i == HF_SPRUNG) ? HF_UNSPRUNG : HF_SPRUNG;
        data[0] = crc_fn(data_id[other], data, len);
        f->events++;
        return HF_A_MODIFIED;
    }
    case HF_REORDER: {
        const uint64_t n = f->reorder_n[i]++;
        f->events++;
        return (n % 2u == 0u) ? HF_A_HOLD : 0u;
    }
    default:
        return 0u;
    }
}

int hf_delay_would_apply(const hf_fault_t *f, double t_s, int i)
{
    return f->kind == HF_DELAY && i >= 0 && i <= 2 && (f->ch_mask & (1u << i)) && hf_active(f, t_s);
}

uint32_t hf_delay_ms(hf_fault_t *f, double t_s, int i)
{
    if (f->kind != HF_DELAY || i < 0 || i > 2 || !(f->ch_mask & (1u << i)) || !hf_active(f, t_s)) {
        return 0u;
    }
    uint32_t d = (uint32_t)f->delay_ms;
    if (f->jitter_ms > 0.0) {
        d += (uint32_t)(mrobs_rng_next_u64(&f->rng) % ((uint64_t)f->jitter_ms + 1u));
    }
    f->events++;
    return d;
}
