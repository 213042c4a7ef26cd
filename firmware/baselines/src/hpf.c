/*
 * mrobs baseline: model-free relative velocity by a high-pass (leaky) integrator
 * (baselines.h; corner choice in README.md, "HPF corner frequencies").
 *
 *   V(s) / A(s) = s / (s + wb)  *  1 / (s + wc)      A = a_s - a_u measured, V = v estimate
 *
 * DC blocker (removes the accelerometers' bias difference) and leaky integrator (bounds the drift
 * of integrated noise and low-frequency disturbances), each discretised with Tustin
 * (s = 2/Ts (1 - q^-1)/(1 + q^-1)):
 *   y_k = lam_b y_{k-1} + g_b (a_k - a_{k-1}),  lam_b = (2 - wb Ts)/(2 + wb Ts), g_b = 2/(2 + wb Ts)
 *   v_k = lam_c v_{k-1} + g_c (y_k + y_{k-1}),  lam_c = (2 - wc Ts)/(2 + wc Ts), g_c = Ts/(2 + wc Ts)
 */
#include "mrobs/baselines.h"

#include <stddef.h>

#include "bl_util.h"

#define HPF_TWO_PI 6.28318530717958647692f
#define HPF_V_BOUND_MPS 100.0f /* |v| beyond this is not a suspension velocity: clamp */

int32_t mrobs_hpf_config_from_table(mrobs_hpf_config_t *cfg, const mrobs_gain_table_t *t)
{
    int32_t err;
    if (cfg == NULL) {
        return MROBS_ERR_NULL;
    }
    memset(cfg, 0, sizeof *cfg);
    err = mrobs_table_check(t, NULL);
    if (err != MROBS_OK) {
        return err;
    }
    cfg->Ts_s = t->Ts_s;
    cfg->f_block_Hz = MROBS_HPF_DEFAULT_F_BLOCK_HZ;
    cfg->f_leak_Hz = MROBS_HPF_DEFAULT_F_LEAK_HZ;
    cfg->accel_limit_mps2 = t->accel_limit_mps2;
    cfg->invalid_after_samples = t->invalid_after_samples;
    return MROBS_OK;
}

static void hpf_reset(mrobs_hpf_t *h)
{
    h->a_prev_mps2 = 0.0f;
    h->y_prev_mps2 = 0.0f;
    h->v_mps = 0.0f;
    h->have_prev = 0u;
    h->samples_since_init = 0u;
}

int32_t mrobs_hpf_init(mrobs_hpf_t *h, const mrobs_hpf_config_t *cfg)
{
    float fmax, wb, wc;
    if (h == NULL) {
        return MROBS_ERR_NULL;
    }
    memset(h, 0, sizeof *h);
    if (cfg == NULL) {
        return MROBS_ERR_NULL;
    }
    if (!bl_finite(cfg->Ts_s) || !bl_finite(cfg->f_block_Hz) || !bl_finite(cfg->f_leak_Hz) ||
        !bl_finite(cfg->accel_limit_mps2)) {
        return MROBS_ERR_NONFINITE;
    }
    if (!bl_in(cfg->Ts_s, 1.0e-5f, 0.1f)) {
        return MROBS_ERR_RANGE;
    }
    fmax = 0.25f / cfg->Ts_s; /* half Nyquist: Tustin pole stays in (0, 1) */
    if (!(cfg->f_block_Hz > 0.0f) || !(cfg->f_block_Hz < fmax) || !(cfg->f_leak_Hz > 0.0f) ||
        !(cfg->f_leak_Hz < fmax) || !(cfg->accel_limit_mps2 > 0.0f) || !(cfg->accel_limit_mps2 <= 1.0e4f) ||
        (cfg->invalid_after_samples < 1u) || (cfg->invalid_after_samples > 1000000u)) {
        return MROBS_ERR_RANGE;
    }
    wb = HPF_TWO_PI * cfg->f_block_Hz * cfg->Ts_s;
    wc = HPF_TWO_PI * cfg->f_leak_Hz * cfg->Ts_s;
    h->Ts_s = cfg->Ts_s;
    h->lam_b = (2.0f - wb) / (2.0f + wb);
    h->g_b = 2.0f / (2.0f + wb);
    h->lam_c = (2.0f - wc) / (2.0f + wc);
    h->g_c = cfg->Ts_s / (2.0f + wc);
    h->accel_limit_mps2 = cfg->accel_limit_mps2;
    h->invalid_after_samples = cfg->invalid_after_samples;
    hpf_reset(h);
    h->ready = 1u;
    return MROBS_OK;
}

static uint32_t hpf_invalid(mrobs_hpf_output_t *out, uint32_t flags)
{
    if (out != NULL) {
        memset(out, 0, sizeof *out);
        out->status = MROBS_STATUS_INVALID;
        out->flags = flags;
    }
    return MROBS_STATUS_INVALID;
}

uint32_t mrobs_hpf_step(mrobs_hpf_t *h, const mrobs_input_t *in, mrobs_hpf_output_t *out)
{
    mrobs_health_t *hl;
    uint32_t flags = 0u;
    uint32_t as_ok, au_ok, rejected, clamped = 0u, status;
    float a, y, v;

    if ((h == NULL) || (h->ready == 0u) || (in == NULL)) {
        return hpf_invalid(out, 0u);
    }
    hl = &h->health;
    bl_inc(&hl->samples);
    as_ok = (uint32_t)bl_accel_ok(in, MROBS_IN_SPRUNG_OK, in->accel_sprung_mps2, h->accel_limit_mps2);
    au_ok = (uint32_t)bl_accel_ok(in, MROBS_IN_UNSPRUNG_OK, in->accel_unsprung_mps2, h->accel_limit_mps2);
    if (!as_ok) {
        flags |= MROBS_F_REJ_SPRUNG;
        bl_inc(&hl->rejected_sprung);
    }
    if (!au_ok) {
        flags |= MROBS_F_REJ_UNSPRUNG;
        bl_inc(&hl->rejected_unsprung);
    }
    rejected = (uint32_t)((!as_ok) || (!au_ok));
    if (rejected) {
        bl_inc(&hl->consecutive_rejected);
    } else {
        hl->consecutive_rejected = 0u;
    }
    if (h->invalid != 0u) {
        if (rejected) {
            bl_inc(&hl->invalid_samples);
            return hpf_invalid(out, flags);
        }
        h->invalid = 0u;
        hpf_reset(h);
        flags |= MROBS_F_REINIT;
        bl_inc(&hl->reinits);
    } else if (hl->consecutive_rejected >= h->invalid_after_samples) {
        h->invalid = 1u;
        hpf_reset(h);
        bl_inc(&hl->invalid_samples);
        return hpf_invalid(out, flags);
    }

    /* last trusted relative acceleration held while a channel is rejected */
    a = rejected ? h->a_prev_mps2 : (in->accel_sprung_mps2 - in->accel_unsprung_mps2);
    if (h->have_prev == 0u) {
        h->a_prev_mps2 = a; /* prime the DC blocker: a bias present from the start is no step */
        h->have_prev = 1u;
    }
    y = h->lam_b * h->y_prev_mps2 + h->g_b * (a - h->a_prev_mps2);
    v = h->lam_c * h->v_mps + h->g_c * (y + h->y_prev_mps2);
    v = bl_clamp(v, -HPF_V_BOUND_MPS, HPF_V_BOUND_MPS, &clamped);
    if (!bl_finite(y + v)) { /* cannot happen with accepted inputs; never let it reach outputs */
        flags |= MROBS_F_NUMERIC_FAULT;
        bl_inc(&hl->numeric_faults);
        hpf_reset(h);
        v = 0.0f;
    } else {
        h->a_prev_mps2 = a;
        h->y_prev_mps2 = y;
        h->v_mps = v;
    }
    if (clamped != 0u) {
        flags |= MROBS_F_STATE_CLAMPED;
        bl_inc(&hl->state_clamped);
    }
    bl_inc(&h->samples_since_init);
    status = MROBS_STATUS_VALID;
    if (rejected || ((flags & MROBS_F_NUMERIC_FAULT) != 0u)) {
        status = MROBS_STATUS_DEGRADED;
        bl_inc(&hl->degraded_samples);
    }
    if (out != NULL) {
        out->v_rel_mps = v;
        out->status = status;
        out->flags = flags;
        out->samples_since_init = h->samples_since_init;
    }
    return status;
}
