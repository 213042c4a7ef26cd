/*
 * mrobs baseline: extended Kalman filter on the core's damper model (baselines.h, README.md).
 *
 * Model (the core's discrete step, gain_table.h step 2; b = 0 with 3 states):
 *   v-  = v + Ts ((a_{k-1} + a_k) / 2 - b)                 a = a_s - a_u, measured (input)
 *   x1- = x1 + Ts (v + v-) / 2
 *   vm  = (v + v-) / 2
 *   z-  = z + Ts g(vm, z) / (1 - Ts J2(vm, z))            eq. 2, n = 2, linearly implicit Euler
 *   b-  = b                                                (random walk q_b; 4 states only)
 *   y   = -((k_s + k0) x1 + c0(i) v + alpha(i) z) / m_s   eq. 6 with eqs. 1, 3, 4 (output a_s)
 * Filter (correlated process / measurement noise, one-step shifted form: the prediction into
 * step k uses a_k, which contains the same sprung-accelerometer noise as the measurement y_k):
 *   P-  = F P F' + sr^2 G G' + q_z^2 e_z e_z' + q_b^2 e_b e_b'   G = d(x-)/dw, w = input noise held over
 *                                                         the step, sr^2 = ss^2 + su^2
 *   S   = cov(e-, n_s,k) = -ss^2 Gk                       Gk = d(x-)/d(a_k)
 *   Pxy = P- H' + S,  Pyy = H P- H' + 2 H S + ss^2,  K = Pxy / Pyy
 *   x+  = x- + K (a_s - y(x-)),  P+ = P- - Pxy Pxy' / Pyy
 *
 * Float determinism: +, -, *, / only, -ffp-contract=off (as the core).
 */
#include "mrobs/baselines.h"

#include <stddef.h>

#include "bl_util.h"

#define EKF_TS_MIN_S 1.0e-5f
#define EKF_TS_MAX_S 0.1f
#define EKF_PARAM_MAX 1.0e9f
#define EKF_BW_MAX 1.0e12f
#define EKF_STATE_BOUND_MAX 1.0e6f
#define EKF_NOISE_MAX 1.0e3f
#define EKF_INVALID_AFTER_MAX 1000000u
/* Covariance guard rails: a variance never falls below VAR_FLOOR (keeps Pyy > 0 and the
 * filter responsive after long quiet stretches) and never exceeds VAR_CAP_FACTOR times its
 * initial value (the unobservable static-balance direction, shared notes gap 2, must not grow
 * without bound in float). */
#define EKF_VAR_FLOOR 1.0e-24f
#define EKF_VAR_CAP_FACTOR 100.0f

/* default tuning (README.md, "EKF tuning") */
#define EKF_DEFAULT_P0_X1_M 0.01f
#define EKF_DEFAULT_P0_V_MPS 0.1f
#define EKF_DEFAULT_QZ_PER_SQRT_S                                                                            \
    1.0f                            /* q_z = this * z_max * sqrt(Ts): z may wander its whole                 \
                                       range in about a second (README.md) */
#define EKF_DEFAULT_Z_MAX_M 0.01f   /* used when the table bounds z by less than 1e-9 */
#define EKF_PHYS_X1_MAX_M 0.25f     /* suspension travel bound */
#define EKF_PHYS_V_MAX_MPS 5.0f     /* damper velocity bound (a pothole edge reaches ~2 m/s) */
#define EKF_DEFAULT_B_MAX_MPS2 0.5f /* bias clamp when the table has no bias row */
#define EKF_DEFAULT_P0_B_MPS2 0.1f  /* two channels of +-0.05 m/s^2 (design.json bias_max) */
#define EKF_DEFAULT_QB_MPS2 1.0e-5f /* per step: 3e-4 m/s^2 per sqrt(s) bias instability */

/* index of P(i, j) (i, j in 0..3) in the upper-triangle storage */
static const uint8_t TRI[4][4] = {{0u, 1u, 2u, 3u}, {1u, 4u, 5u, 6u}, {2u, 5u, 7u, 8u}, {3u, 6u, 8u, 9u}};

static int32_t cfg_check(const mrobs_ekf_config_t *c)
{
    const float f[14] = {c->Ts_s,
                         c->m_s_kg,
                         c->k_s_N_per_m,
                         c->c0a_Ns_per_m,
                         c->c0b_Ns_per_mA,
                         c->k0_N_per_m,
                         c->alpha_a_N_per_m,
                         c->alpha_b_N_per_mA,
                         c->A,
                         c->beta_per_m2,
                         c->gamma_per_m2,
                         c->current_lag,
                         c->current_max_A,
                         c->accel_limit_mps2};
    uint32_t s;
    for (s = 0u; s < 14u; ++s) {
        if (!bl_finite(f[s])) {
            return MROBS_ERR_NONFINITE;
        }
    }
    if ((c->n_states != 3u) && (c->n_states != 4u)) {
        return MROBS_ERR_RANGE;
    }
    for (s = 0u; s < c->n_states; ++s) {
        if (!bl_finite(c->state_min[s]) || !bl_finite(c->state_max[s]) || !bl_finite(c->p0_sd[s])) {
            return MROBS_ERR_NONFINITE;
        }
    }
    if (!bl_finite(c->noise_sprung_mps2) || !bl_finite(c->noise_unsprung_mps2) || !bl_finite(c->q_z_m) ||
        !bl_finite(c->q_b_mps2)) {
        return MROBS_ERR_NONFINITE;
    }
    if (!bl_in(c->Ts_s, EKF_TS_MIN_S, EKF_TS_MAX_S) || !bl_in(c->m_s_kg, 1.0f, 1.0e4f) ||
        !bl_in(c->k_s_N_per_m, 0.0f, EKF_PARAM_MAX) || !bl_in(c->k0_N_per_m, 0.0f, EKF_PARAM_MAX) ||
        !bl_in(c->current_max_A, 1.0e-3f, 100.0f) || !bl_in(c->c0a_Ns_per_m, 0.0f, EKF_PARAM_MAX) ||
        !bl_in(c->c0b_Ns_per_mA, -EKF_PARAM_MAX, EKF_PARAM_MAX) ||
        !(c->c0a_Ns_per_m + c->c0b_Ns_per_mA * c->current_max_A >= 0.0f) ||
        !bl_in(c->alpha_a_N_per_m, 0.0f, EKF_PARAM_MAX) ||
        !bl_in(c->alpha_b_N_per_mA, -EKF_PARAM_MAX, EKF_PARAM_MAX) ||
        !(c->alpha_a_N_per_m + c->alpha_b_N_per_mA * c->current_max_A >= 0.0f) ||
        !bl_in(c->A, 0.0f, EKF_PARAM_MAX) || !bl_in(c->gamma_per_m2, 0.0f, EKF_BW_MAX) ||
        !bl_in(c->beta_per_m2, -c->gamma_per_m2, c->gamma_per_m2) || !(c->current_lag > 0.0f) ||
        !(c->current_lag <= 1.0f) || !(c->accel_limit_mps2 > 0.0f) || !(c->accel_limit_mps2 <= 1.0e4f) ||
        (c->invalid_after_samples < 1u) || (c->invalid_after_samples > EKF_INVALID_AFTER_MAX) ||
        !bl_in(c->noise_sprung_mps2, 1.0e-6f, EKF_NOISE_MAX) ||
        !bl_in(c->noise_unsprung_mps2, 0.0f, EKF_NOISE_MAX) || !bl_in(c->q_z_m, 0.0f, 1.0f) ||
        !bl_in(c->q_b_mps2, 0.0f, 1.0f)) {
        return MROBS_ERR_RANGE;
    }
    for (s = 0u; s < c->n_states; ++s) {
        if (!bl_in(c->state_min[s], -EKF_STATE_BOUND_MAX, 0.0f) ||
            !bl_in(c->state_max[s], 0.0f, EKF_STATE_BOUND_MAX) || !(c->state_max[s] > c->state_min[s]) ||
            !bl_in(c->p0_sd[s], 1.0e-9f, 1.0e3f)) {
            return MROBS_ERR_RANGE;
        }
    }
    return MROBS_OK;
}

/* sqrt of x in [1e-5, 0.1] (a validated Ts) by Newton's method from x0 = 1 (no libm):
 * monotone convergence from above, 20 iterations reach float precision for x >= 1e-5. */
static float sqrt_pos(float x)
{
    float r = 1.0f;
    uint32_t n;
    for (n = 0u; n < 20u; ++n) {
        r = 0.5f * (r + x / r);
    }
    return r;
}

int32_t mrobs_ekf_config_from_table(mrobs_ekf_config_t *cfg, const mrobs_gain_table_t *t,
                                    float noise_sprung_mps2, float noise_unsprung_mps2)
{
    int32_t err;
    uint32_t s;
    float z_max;
    if (cfg == NULL) {
        return MROBS_ERR_NULL;
    }
    memset(cfg, 0, sizeof *cfg);
    err = mrobs_table_check(t, NULL);
    if (err != MROBS_OK) {
        return err;
    }
    if (!bl_in(noise_sprung_mps2, 1.0e-6f, EKF_NOISE_MAX) ||
        !bl_in(noise_unsprung_mps2, 0.0f, EKF_NOISE_MAX)) {
        return MROBS_ERR_RANGE;
    }
    cfg->Ts_s = t->Ts_s;
    cfg->m_s_kg = t->m_s_kg;
    cfg->k_s_N_per_m = t->k_s_N_per_m;
    cfg->c0a_Ns_per_m = t->c0a_Ns_per_m;
    cfg->c0b_Ns_per_mA = t->c0b_Ns_per_mA;
    cfg->k0_N_per_m = t->k0_N_per_m;
    cfg->alpha_a_N_per_m = t->alpha_a_N_per_m;
    cfg->alpha_b_N_per_mA = t->alpha_b_N_per_mA;
    cfg->A = t->A;
    cfg->beta_per_m2 = t->beta_per_m2;
    cfg->gamma_per_m2 = t->gamma_per_m2;
    cfg->current_lag = t->current_lag;
    cfg->current_max_A = t->current_max_A;
    cfg->accel_limit_mps2 = t->accel_limit_mps2;
    cfg->invalid_after_samples = t->invalid_after_samples;
    cfg->n_states = 3u;
    /* z keeps the table's bound (the Bouc-Wen envelope); x1 and v get at least the physical
     * bounds below: the table's x1/v bounds are sector limits of the T-S design, which the EKF
     * does not have (README.md, "EKF tuning"). */
    for (s = 0u; s < MROBS_EKF_N; ++s) {
        cfg->state_min[s] = t->state_min[s];
        cfg->state_max[s] = t->state_max[s];
    }
    if (cfg->state_max[MROBS_X_X1] < EKF_PHYS_X1_MAX_M) {
        cfg->state_max[MROBS_X_X1] = EKF_PHYS_X1_MAX_M;
    }
    if (cfg->state_min[MROBS_X_X1] > -EKF_PHYS_X1_MAX_M) {
        cfg->state_min[MROBS_X_X1] = -EKF_PHYS_X1_MAX_M;
    }
    if (cfg->state_max[MROBS_X_V] < EKF_PHYS_V_MAX_MPS) {
        cfg->state_max[MROBS_X_V] = EKF_PHYS_V_MAX_MPS;
    }
    if (cfg->state_min[MROBS_X_V] > -EKF_PHYS_V_MAX_MPS) {
        cfg->state_min[MROBS_X_V] = -EKF_PHYS_V_MAX_MPS;
    }
    if (!(cfg->state_max[MROBS_X_B] > 0.0f) || !(cfg->state_min[MROBS_X_B] < 0.0f)) {
        cfg->state_min[MROBS_X_B] = -EKF_DEFAULT_B_MAX_MPS2; /* 3-state table: no bias row */
        cfg->state_max[MROBS_X_B] = EKF_DEFAULT_B_MAX_MPS2;
    }
    cfg->noise_sprung_mps2 = noise_sprung_mps2;
    cfg->noise_unsprung_mps2 = noise_unsprung_mps2;
    z_max = t->state_max[MROBS_X_Z];
    if (!(z_max > 1.0e-9f)) {
        z_max = EKF_DEFAULT_Z_MAX_M;
    }
    cfg->q_z_m = EKF_DEFAULT_QZ_PER_SQRT_S * z_max * sqrt_pos(t->Ts_s);
    cfg->p0_sd[MROBS_X_X1] = EKF_DEFAULT_P0_X1_M;
    cfg->p0_sd[MROBS_X_V] = EKF_DEFAULT_P0_V_MPS;
    cfg->p0_sd[MROBS_X_Z] = 0.5f * z_max;
    cfg->p0_sd[MROBS_X_B] = EKF_DEFAULT_P0_B_MPS2;
    cfg->q_b_mps2 = EKF_DEFAULT_QB_MPS2;
    return MROBS_OK;
}

static void ekf_reset(mrobs_ekf_t *e)
{
    uint32_t s;
    for (s = 0u; s < MROBS_EKF_N; ++s) {
        e->x[s] = 0.0f;
    }
    for (s = 0u; s < 10u; ++s) {
        e->P[s] = 0.0f;
    }
    for (s = 0u; s < e->cfg.n_states; ++s) {
        e->P[TRI[s][s]] = e->cfg.p0_sd[s] * e->cfg.p0_sd[s];
    }
    e->have_prev = 0u;
    e->am_prev_mps2 = 0.0f;
    e->samples_since_init = 0u;
}

int32_t mrobs_ekf_init(mrobs_ekf_t *ekf, const mrobs_ekf_config_t *cfg)
{
    int32_t err;
    if (ekf == NULL) {
        return MROBS_ERR_NULL;
    }
    memset(ekf, 0, sizeof *ekf);
    if (cfg == NULL) {
        return MROBS_ERR_NULL;
    }
    err = cfg_check(cfg);
    if (err != MROBS_OK) {
        return err;
    }
    ekf->cfg = *cfg;
    ekf_reset(ekf);
    ekf->ready = 1u;
    return MROBS_OK;
}

static uint32_t ekf_invalid(mrobs_ekf_output_t *out, float current_A, uint32_t flags)
{
    if (out != NULL) {
        memset(out, 0, sizeof *out);
        out->current_A = current_A;
        out->status = MROBS_STATUS_INVALID;
        out->flags = flags;
    }
    return MROBS_STATUS_INVALID;
}

/* Keep one covariance entry pair consistent: |P_ij| <= sqrt(P_ii P_jj) without a square root
 * (if P_ij^2 > P_ii P_jj, P_ij -> P_ii P_jj / P_ij, whose magnitude is below the bound). */
static float corr_limit(float pij, float pii, float pjj)
{
    const float lim = pii * pjj;
    if (pij * pij > lim) {
        return lim / pij;
    }
    return pij;
}

uint32_t mrobs_ekf_step(mrobs_ekf_t *e, const mrobs_input_t *in, mrobs_ekf_output_t *out)
{
    const mrobs_ekf_config_t *c;
    mrobs_health_t *hl;
    uint32_t flags = 0u;
    uint32_t clamped;
    uint32_t as_ok, au_ok, cmd_ok, meas_ok, required_rejected, status, s;
    float as, au, u, i_k, am, a_prev, Ts, hT;
    float x1, v, z, b, v_p, x1_p, vm, az, g, j1, j2, den, dj2dz, dj2dv, dzdz, dzdv;
    float xp[MROBS_EKF_N];
    float Pm[10];
    float G[3], Gk[MROBS_EKF_N], H[3], K[MROBS_EKF_N] = {0.0f, 0.0f, 0.0f, 0.0f};
    uint32_t n;
    float r = 0.0f;
    float var_in;

    if ((e == NULL) || (e->ready == 0u) || (in == NULL)) {
        return ekf_invalid(out, 0.0f, 0u);
    }
    c = &e->cfg;
    hl = &e->health;
    n = c->n_states;
    Ts = c->Ts_s;
    hT = 0.5f * Ts;
    bl_inc(&hl->samples);

    /* ---- input acceptance (as the core) ---- */
    as = in->accel_sprung_mps2;
    au = in->accel_unsprung_mps2;
    as_ok = (uint32_t)bl_accel_ok(in, MROBS_IN_SPRUNG_OK, as, c->accel_limit_mps2);
    au_ok = (uint32_t)bl_accel_ok(in, MROBS_IN_UNSPRUNG_OK, au, c->accel_limit_mps2);
    cmd_ok = ((in->valid_flags & MROBS_IN_CMD_OK) != 0u) && bl_finite(in->current_cmd_A);
    meas_ok = 0u;
    if ((in->valid_flags & MROBS_IN_MEAS_OK) != 0u) {
        meas_ok = (uint32_t)bl_in(in->current_meas_A, -0.5f * c->current_max_A, 1.5f * c->current_max_A);
        if (!meas_ok) {
            flags |= MROBS_F_REJ_MEAS;
            bl_inc(&hl->rejected_meas);
        }
    }
    if (!as_ok) {
        flags |= MROBS_F_REJ_SPRUNG;
        bl_inc(&hl->rejected_sprung);
    }
    if (!au_ok) {
        flags |= MROBS_F_REJ_UNSPRUNG;
        bl_inc(&hl->rejected_unsprung);
    }

    /* ---- coil current, eq. 5 discretised exactly ---- */
    if (cmd_ok) {
        clamped = 0u;
        e->u_hold_A = bl_clamp(in->current_cmd_A, 0.0f, c->current_max_A, &clamped);
        if (clamped != 0u) {
            flags |= MROBS_F_CMD_CLAMPED;
            bl_inc(&hl->cmd_clamped);
        }
    } else {
        flags |= MROBS_F_REJ_CMD;
        bl_inc(&hl->rejected_cmd);
    }
    u = e->u_hold_A;
    i_k = e->i_A + c->current_lag * (u - e->i_A);
    if (meas_ok) {
        clamped = 0u;
        i_k = bl_clamp(in->current_meas_A, 0.0f, c->current_max_A, &clamped);
    }
    e->i_A = i_k;

    /* ---- consecutive rejections -> INVALID, clean restart when data returns ---- */
    required_rejected = (uint32_t)((!as_ok) || (!au_ok) || (!cmd_ok));
    if (required_rejected) {
        bl_inc(&hl->consecutive_rejected);
    } else {
        hl->consecutive_rejected = 0u;
    }
    if (e->invalid != 0u) {
        if (required_rejected) {
            bl_inc(&hl->invalid_samples);
            return ekf_invalid(out, i_k, flags);
        }
        e->invalid = 0u;
        ekf_reset(e);
        flags |= MROBS_F_REINIT;
        bl_inc(&hl->reinits);
    } else if (hl->consecutive_rejected >= c->invalid_after_samples) {
        e->invalid = 1u;
        ekf_reset(e);
        bl_inc(&hl->invalid_samples);
        return ekf_invalid(out, i_k, flags);
    }

    /* ---- prediction: the core's step 2 (b = 0 with 3 states) ---- */
    am = (as_ok && au_ok) ? (as - au) : e->am_prev_mps2;
    if (e->have_prev == 0u) {
        e->am_prev_mps2 = am;
        e->have_prev = 1u;
    }
    a_prev = e->am_prev_mps2;
    e->am_prev_mps2 = am;

    x1 = e->x[MROBS_X_X1];
    v = e->x[MROBS_X_V];
    z = e->x[MROBS_X_Z];
    b = (n == 4u) ? e->x[MROBS_X_B] : 0.0f;
    v_p = v + hT * ((a_prev - b) + (am - b));
    x1_p = x1 + hT * (v + v_p);
    vm = 0.5f * (v + v_p);
    az = fabsf(z);
    /* eq. 2, n = 2: g = A v - gamma |v| z|z| - beta v z^2, J1 = dg/dv, J2 = dg/dz */
    g = c->A * vm - c->gamma_per_m2 * fabsf(vm) * z * az - c->beta_per_m2 * vm * z * z;
    j1 = c->A - c->gamma_per_m2 * bl_sign(vm) * z * az - c->beta_per_m2 * z * z;
    j2 = -2.0f * c->gamma_per_m2 * fabsf(vm) * az - 2.0f * c->beta_per_m2 * vm * z;
    den = 1.0f - Ts * j2; /* >= 1 since gamma >= |beta| (validated) */
    xp[MROBS_X_X1] = x1_p;
    xp[MROBS_X_V] = v_p;
    xp[MROBS_X_Z] = z + Ts * g / den;
    xp[MROBS_X_B] = b;
    /* Jacobian of the implicit step: d/dz and d/dvm of z + Ts g / (1 - Ts J2) */
    dj2dz = -2.0f * c->gamma_per_m2 * fabsf(vm) * bl_sign(z) - 2.0f * c->beta_per_m2 * vm;
    dj2dv = -2.0f * c->gamma_per_m2 * bl_sign(vm) * az - 2.0f * c->beta_per_m2 * z;
    dzdz = 1.0f + Ts * j2 / den + Ts * Ts * g * dj2dz / (den * den);
    dzdv = Ts * j1 / den + Ts * Ts * g * dj2dv / (den * den);
    /* F = [[1, Ts, 0, -Ts^2/2], [0, 1, 0, -Ts], [0, dzdv, dzdz, -dzdv Ts/2], [0, 0, 0, 1]]
     * (d vm/d v = 1, d vm/d b = -Ts/2). With 3 states row/column 3 of P are 0, so the b terms
     * add exact zeros. P- = F P F' + Q, computed as A = F P, then A F' (upper triangle). */
    if (n == 3u) {
        /* 3 states: F P F' written out on the upper triangle (the b terms are exact zeros) */
        const float *P = e->P;
        const float a00 = P[0] + Ts * P[1], a01 = P[1] + Ts * P[4], a02 = P[2] + Ts * P[5];
        const float a11 = P[4], a12 = P[5];
        const float a21 = dzdv * P[4] + dzdz * P[5];
        const float a22 = dzdv * P[5] + dzdz * P[7];
        Pm[0] = a00 + Ts * a01;
        Pm[1] = a01;
        Pm[2] = dzdv * a01 + dzdz * a02;
        Pm[4] = a11;
        Pm[5] = dzdv * a11 + dzdz * a12;
        Pm[7] = dzdv * a21 + dzdz * a22;
        Pm[3] = 0.0f;
        Pm[6] = 0.0f;
        Pm[8] = 0.0f;
        Pm[9] = 0.0f;
    } else {
        const float fb0 = -hT * Ts, fb1 = -Ts, fb2 = -dzdv * hT;
        float p[4][4], a[4][4];
        uint32_t i, j;
        for (i = 0u; i < 4u; ++i) {
            for (j = 0u; j < 4u; ++j) {
                p[i][j] = e->P[TRI[i][j]];
            }
        }
        for (j = 0u; j < 4u; ++j) {
            a[0][j] = p[0][j] + Ts * p[1][j] + fb0 * p[3][j];
            a[1][j] = p[1][j] + fb1 * p[3][j];
            a[2][j] = dzdv * p[1][j] + dzdz * p[2][j] + fb2 * p[3][j];
            a[3][j] = p[3][j];
        }
        for (i = 0u; i < 4u; ++i) {
            if (i == 0u) {
                Pm[0] = a[0][0] + Ts * a[0][1] + fb0 * a[0][3];
            }
            if (i <= 1u) {
                Pm[TRI[i][1]] = a[i][1] + fb1 * a[i][3];
            }
            if (i <= 2u) {
                Pm[TRI[i][2]] = dzdv * a[i][1] + dzdz * a[i][2] + fb2 * a[i][3];
            }
            Pm[TRI[i][3]] = a[i][3];
        }
    }
    /* input noise: w held over the step -> dx1 = Ts^2/2 w, dv = Ts w, dvm = Ts/2 w */
    var_in = c->noise_sprung_mps2 * c->noise_sprung_mps2 + c->noise_unsprung_mps2 * c->noise_unsprung_mps2;
    G[0] = hT * Ts;
    G[1] = Ts;
    G[2] = dzdv * hT;
    Pm[0] = Pm[0] + var_in * G[0] * G[0];
    Pm[1] = Pm[1] + var_in * G[0] * G[1];
    Pm[2] = Pm[2] + var_in * G[0] * G[2];
    Pm[4] = Pm[4] + var_in * G[1] * G[1];
    Pm[5] = Pm[5] + var_in * G[1] * G[2];
    Pm[7] = Pm[7] + var_in * G[2] * G[2] + c->q_z_m * c->q_z_m;
    if (n == 4u) {
        Pm[TRI[3][3]] = Pm[TRI[3][3]] + c->q_b_mps2 * c->q_b_mps2;
    }

    /* ---- update with the sprung-mass acceleration (skipped while a_s is rejected) ---- */
    if (as_ok) {
        const float c0 = c->c0a_Ns_per_m + c->c0b_Ns_per_mA * i_k;
        const float alpha = c->alpha_a_N_per_m + c->alpha_b_N_per_mA * i_k;
        const float ss2 = c->noise_sprung_mps2 * c->noise_sprung_mps2;
        float pxy[MROBS_EKF_N];
        float hs, pyy, y;
        H[0] = -(c->k_s_N_per_m + c->k0_N_per_m) / c->m_s_kg;
        H[1] = -c0 / c->m_s_kg;
        H[2] = -alpha / c->m_s_kg; /* b does not enter the output */
        y = H[0] * xp[0] + H[1] * xp[1] + H[2] * xp[2];
        r = as - y;
        /* Gk = d(x-)/d(a_k): a_k enters v- with Ts/2, x1- with Ts^2/4, vm with Ts/4 */
        Gk[0] = 0.5f * hT * Ts;
        Gk[1] = hT;
        Gk[2] = dzdv * 0.5f * hT;
        Gk[3] = 0.0f;
        pxy[0] = Pm[0] * H[0] + Pm[1] * H[1] + Pm[2] * H[2] - ss2 * Gk[0];
        pxy[1] = Pm[1] * H[0] + Pm[4] * H[1] + Pm[5] * H[2] - ss2 * Gk[1];
        pxy[2] = Pm[2] * H[0] + Pm[5] * H[1] + Pm[7] * H[2] - ss2 * Gk[2];
        pxy[3] = Pm[3] * H[0] + Pm[6] * H[1] + Pm[8] * H[2]; /* 0 with 3 states */
        hs = -ss2 * (H[0] * Gk[0] + H[1] * Gk[1] + H[2] * Gk[2]);
        /* H P- H' + 2 H S + R = H (P- H' + S) + H S + R */
        pyy = H[0] * pxy[0] + H[1] * pxy[1] + H[2] * pxy[2] + hs + ss2;
        if (pyy > 0.0f) {
            const float inv = 1.0f / pyy;
            for (s = 0u; s < n; ++s) {
                K[s] = pxy[s] * inv;
                xp[s] = xp[s] + K[s] * r;
            }
            /* P+ = P- - K Pxy' on the upper triangle (K = Pxy / Pyy: symmetric) */
            Pm[0] = Pm[0] - K[0] * pxy[0];
            Pm[1] = Pm[1] - K[0] * pxy[1];
            Pm[2] = Pm[2] - K[0] * pxy[2];
            Pm[4] = Pm[4] - K[1] * pxy[1];
            Pm[5] = Pm[5] - K[1] * pxy[2];
            Pm[7] = Pm[7] - K[2] * pxy[2];
            if (n == 4u) {
                Pm[3] = Pm[3] - K[0] * pxy[3];
                Pm[6] = Pm[6] - K[1] * pxy[3];
                Pm[8] = Pm[8] - K[2] * pxy[3];
                Pm[9] = Pm[9] - K[3] * pxy[3];
            }
        } else {
            flags |= MROBS_F_NUMERIC_FAULT; /* Pyy >= R > 0 in exact arithmetic */
        }
    }

    /* ---- guard rails: variances in [floor, cap], correlations <= 1, everything finite ---- */
    {
        /* diagonal entries; off-diagonal pairs (entry, its two variances), 3 for 3 states */
        static const uint8_t diag[4] = {0u, 4u, 7u, 9u};
        static const uint8_t pairs[6][3] = {{1u, 0u, 4u}, {2u, 0u, 7u}, {5u, 4u, 7u},
                                            {3u, 0u, 9u}, {6u, 4u, 9u}, {8u, 7u, 9u}};
        const uint32_t n_pairs = (n == 4u) ? 6u : 3u;
        float fsum = r;
        for (s = 0u; s < n; ++s) {
            const float cap = EKF_VAR_CAP_FACTOR * c->p0_sd[s] * c->p0_sd[s];
            float d = Pm[diag[s]];
            if (!(d >= EKF_VAR_FLOOR)) {
                d = EKF_VAR_FLOOR; /* also catches NaN; the finiteness sum below sees the rest */
            }
            if (d > cap) {
                d = cap;
            }
            Pm[diag[s]] = d;
            fsum = fsum + xp[s] + K[s];
        }
        for (s = 0u; s < n_pairs; ++s) {
            Pm[pairs[s][0]] = corr_limit(Pm[pairs[s][0]], Pm[pairs[s][1]], Pm[pairs[s][2]]);
        }
        for (s = 0u; s < 10u; ++s) {
            fsum = fsum + Pm[s];
        }
        if (!bl_finite(fsum)) {
            flags |= MROBS_F_NUMERIC_FAULT;
        }
    }
    clamped = 0u;
    if ((flags & MROBS_F_NUMERIC_FAULT) != 0u) {
        bl_inc(&hl->numeric_faults);
        ekf_reset(e);
        e->have_prev = 1u;
        e->am_prev_mps2 = bl_finite(am) ? am : 0.0f;
        r = 0.0f;
        for (s = 0u; s < MROBS_EKF_N; ++s) {
            K[s] = 0.0f;
        }
    } else {
        for (s = 0u; s < n; ++s) {
            e->x[s] = bl_clamp(xp[s], c->state_min[s], c->state_max[s], &clamped);
        }
        for (s = 0u; s < 10u; ++s) {
            e->P[s] = Pm[s];
        }
    }
    if (clamped != 0u) {
        flags |= MROBS_F_STATE_CLAMPED;
        bl_inc(&hl->state_clamped);
    }
    bl_inc(&e->samples_since_init);

    status = MROBS_STATUS_VALID;
    if (required_rejected || ((flags & (MROBS_F_REJ_MEAS | MROBS_F_NUMERIC_FAULT)) != 0u)) {
        status = MROBS_STATUS_DEGRADED;
        bl_inc(&hl->degraded_samples);
    }
    if (out != NULL) {
        for (s = 0u; s < MROBS_EKF_N; ++s) {
            out->x[s] = e->x[s];
            out->gain[s] = K[s];
        }
        for (s = 0u; s < MROBS_EKF_N; ++s) {
            out->p_diag[s] = e->P[TRI[s][s]];
        }
        out->v_rel_mps = e->x[MROBS_X_V];
        out->current_A = i_k;
        out->innovation_mps2 = r;
        out->status = status;
        out->flags = flags;
        out->samples_since_init = e->samples_since_init;
    }
    return status;
}
