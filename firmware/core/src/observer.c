/*
 * mrobs observer core: table validation and the per-sample step of MROBS_FORM_DMVT_BLENDED.
 * The algorithm is the one written out in gain_table.h (steps 1-4 and the clarifications);
 * comments here name the step and the paper's equation where a line implements one.
 *
 * Float determinism: only +, -, *, / and comparisons on float, in source order, built with
 * -ffp-contract=off, so x86-64 (SSE) and Cortex-M4F (FPv4-SP) round identically. fabsf is a
 * compiler builtin (vabs.f32 / andps), not a libm call; `nm` of the ARM build checks that.
 */
#include "mrobs/observer.h"

#include <math.h> /* fabsf, sqrtf: builtins, inlined (VSQRT.F32 / sqrtss; -fno-math-errno) */
#include <stdbool.h>
#include <stddef.h>
#include <string.h>

/* ---- sane ranges of table entries --------------------------------------------------------
 * Chosen wide enough for any real quarter car and damper, and tight enough that no float
 * operation of a step can overflow once the states are clamped: with |state| <= 1e6,
 * |parameter| <= 1e9, |gamma|,|beta| <= 1e12, the largest intermediate is
 * gamma |v| z^2 <= 1e12 * 1e6 * 1e12 = 1e30 < FLT_MAX = 3.4e38. */
#define MROBS_TS_MIN_S 1.0e-5f
#define MROBS_TS_MAX_S 0.1f
#define MROBS_MASS_MIN_KG 1.0f
#define MROBS_MASS_MAX_KG 1.0e4f
#define MROBS_PARAM_MAX 1.0e9f      /* stiffness, damping, alpha, A */
#define MROBS_BW_MAX_PER_M2 1.0e12f /* gamma, beta */
#define MROBS_CURRENT_MAX_A 100.0f
#define MROBS_ACCEL_LIMIT_MAX 1.0e4f /* ~1000 g */
#define MROBS_STATE_BOUND_MAX 1.0e6f
#define MROBS_PREMISE_BOUND_MAX 1.0e30f
#define MROBS_GAIN_MAX 1.0e9f
#define MROBS_INVALID_AFTER_MAX 1000000u

/* ---- small helpers ---------------------------------------------------------------------- */

static uint32_t f32_bits(float f)
{
    uint32_t u;
    (void)memcpy(&u, &f, sizeof u);
    return u;
}

/* Finite (not NaN, not Inf): exponent field not all ones. */
static bool is_finite_f32(float f)
{
    return (f32_bits(f) & 0x7F800000u) != 0x7F800000u;
}

/* +0 or -0 */
static bool is_zero_f32(float f)
{
    return (f32_bits(f) & 0x7FFFFFFFu) == 0u;
}

/* In [lo, hi]; false for NaN. */
static bool in_range(float f, float lo, float hi)
{
    return (f >= lo) && (f <= hi);
}

static float clampf(float f, float lo, float hi, uint32_t *clamped)
{
    if (f < lo) {
        *clamped = 1u;
        return lo;
    }
    if (f > hi) {
        *clamped = 1u;
        return hi;
    }
    return f;
}

static void sat_inc(uint32_t *c)
{
    if (*c != UINT32_MAX) {
        *c += 1u;
    }
}

static float sign_f(float f)
{
    if (f > 0.0f) {
        return 1.0f;
    }
    if (f < 0.0f) {
        return -1.0f;
    }
    return 0.0f;
}

/* ---- CRC-32/ISO-HDLC, nibble table (64 bytes of flash, 2 lookups per byte) -------------- */

uint32_t mrobs_crc32(const void *data, uint32_t len)
{
    static const uint32_t nib[16] = {0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu,
                                     0x76DC4190u, 0x6B6B51F4u, 0x4DB26158u, 0x5005713Cu,
                                     0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
                                     0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu};
    const uint8_t *p = (const uint8_t *)data;
    uint32_t crc = 0xFFFFFFFFu;
    uint32_t n;
    if (p == NULL) {
        return 0u; /* only meaningful for len == 0: crc32 of nothing is 0 */
    }
    for (n = 0u; n < len; ++n) {
        crc ^= (uint32_t)p[n];
        crc = (crc >> 4) ^ nib[crc & 0x0Fu];
        crc = (crc >> 4) ^ nib[crc & 0x0Fu];
    }
    return crc ^ 0xFFFFFFFFu;
}

/* ---- table validation ------------------------------------------------------------------- */

#define OFF(field) ((uint32_t)offsetof(mrobs_gain_table_t, field))

/* Form 2's z step (gain_table.h step 2): implicit Euler of eq. 2, z+ = z + Ts g(vm, z+), solved
 * exactly. In u = sign(vm) z the equation is u+ + tau K(u+) u+^2 = c with tau = Ts |vm|,
 * c = u + tau A; its left side is increasing, so it has one root, with the sign of c, written in
 * the cancellation-free form 2c / (1 + sqrt(1 + 4 tau K c)). K c >= 0 because gamma >= |beta|
 * (validated), so the root argument is >= 1 and the denominator >= 2. */
static float implicit_z_step(const mrobs_gain_table_t *t, float v_m, float z)
{
    const float s = sign_f(v_m);
    const float tau = t->Ts_s * fabsf(v_m);
    const float c = s * z + tau * t->A;
    const float k = (c >= 0.0f) ? (t->gamma_per_m2 + t->beta_per_m2) : (t->beta_per_m2 - t->gamma_per_m2);
    if (!(v_m > 0.0f) && !(v_m < 0.0f)) {
        return z; /* vm = 0: dz/dt = 0 */
    }
    return s * (2.0f * c / (1.0f + sqrtf(1.0f + 4.0f * tau * k * c)));
}

static int32_t fail(uint32_t *bad, uint32_t off, int32_t err)
{
    if (bad != NULL) {
        *bad = off;
    }
    return err;
}

/* A gain matrix: columns below ns within +-MROBS_GAIN_MAX, the others exactly 0. Returns the byte
 * offset of the first bad entry (base_off: the matrix's; never 0, the table starts with other
 * fields), or 0 if all are good. */
static uint32_t gains_check(const float g[MROBS_N_VERTICES][MROBS_MAX_STATES], uint32_t ns, uint32_t base_off)
{
    uint32_t j;
    uint32_t s;
    for (j = 0u; j < MROBS_N_VERTICES; ++j) {
        for (s = 0u; s < MROBS_MAX_STATES; ++s) {
            const bool ok =
                (s < ns) ? in_range(g[j][s], -MROBS_GAIN_MAX, MROBS_GAIN_MAX) : is_zero_f32(g[j][s]);
            if (!ok) {
                return base_off + 4u * (j * MROBS_MAX_STATES + s);
            }
        }
    }
    return 0u;
}

/* A range rule of one of the table's binary32 fields with constant bounds */
typedef struct {
    uint32_t off;
    float lo;
    float hi;
} range_rule_t;

int32_t mrobs_table_check(const mrobs_gain_table_t *t, uint32_t *bad_offset_bytes)
{
    /* in check order; eq. 1-4: c0a, alpha_a, A and gamma non-negative */
    static const range_rule_t k_range[] = {
        {OFF(Ts_s), MROBS_TS_MIN_S, MROBS_TS_MAX_S},         /* the step */
        {OFF(m_s_kg), MROBS_MASS_MIN_KG, MROBS_MASS_MAX_KG}, /* sprung mass */
        {OFF(k_s_N_per_m), 0.0f, MROBS_PARAM_MAX},           /* suspension spring */
        {OFF(k0_N_per_m), 0.0f, MROBS_PARAM_MAX},            /* damper spring, eq. 1 */
        {OFF(current_max_A), 1.0e-3f, MROBS_CURRENT_MAX_A},  /* current range */
        {OFF(c0a_Ns_per_m), 0.0f, MROBS_PARAM_MAX},          /* eq. 4 */
        {OFF(alpha_a_N_per_m), 0.0f, MROBS_PARAM_MAX},       /* eq. 3 */
        {OFF(A), 0.0f, MROBS_PARAM_MAX},                     /* eq. 2 */
        {OFF(gamma_per_m2), 0.0f, MROBS_BW_MAX_PER_M2},      /* eq. 2 */
    };
    const uint32_t first_float = OFF(Ts_s);
    const uint32_t crc_off = OFF(crc32);
    const uint8_t *bytes = (const uint8_t *)t;
    uint32_t off;
    uint32_t s;
    uint32_t j;
    uint32_t ns;

    if (bad_offset_bytes != NULL) {
        *bad_offset_bytes = 0u;
    }
    if (t == NULL) {
        return MROBS_ERR_NULL;
    }
    if (t->schema_version != MROBS_GAIN_SCHEMA_VERSION) {
        return fail(bad_offset_bytes, OFF(schema_version), MROBS_ERR_SCHEMA);
    }
    if ((t->form != MROBS_FORM_DMVT_BLENDED) && (t->form != MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z)) {
        return fail(bad_offset_bytes, OFF(form), MROBS_ERR_FORM);
    }
    if ((t->n_states != 3u) && (t->n_states != 4u)) {
        return fail(bad_offset_bytes, OFF(n_states), MROBS_ERR_DIMENSIONS);
    }
    if (t->n_vertices != MROBS_N_VERTICES) {
        return fail(bad_offset_bytes, OFF(n_vertices), MROBS_ERR_DIMENSIONS);
    }
    if (mrobs_crc32(t, crc_off) != t->crc32) {
        return fail(bad_offset_bytes, crc_off, MROBS_ERR_CRC);
    }
    /* Every field between invalid_after_samples and crc32 is a binary32 (gain_table.h). */
    for (off = first_float; off < crc_off; off += 4u) {
        float f;
        (void)memcpy(&f, &bytes[off], sizeof f);
        if (!is_finite_f32(f)) {
            return fail(bad_offset_bytes, off, MROBS_ERR_NONFINITE);
        }
    }

    /* Ranges. */
    if ((t->invalid_after_samples < 1u) || (t->invalid_after_samples > MROBS_INVALID_AFTER_MAX)) {
        return fail(bad_offset_bytes, OFF(invalid_after_samples), MROBS_ERR_RANGE);
    }
    /* the fields with constant bounds */
    for (j = 0u; j < (sizeof k_range / sizeof k_range[0]); ++j) {
        float f;
        (void)memcpy(&f, &bytes[k_range[j].off], sizeof f);
        if (!in_range(f, k_range[j].lo, k_range[j].hi)) {
            return fail(bad_offset_bytes, k_range[j].off, MROBS_ERR_RANGE);
        }
    }
    /* eq. 4 and eq. 3: c0(i) and alpha(i) non-negative over the whole current range. */
    if (!in_range(t->c0b_Ns_per_mA, -MROBS_PARAM_MAX, MROBS_PARAM_MAX) ||
        !(t->c0a_Ns_per_m + t->c0b_Ns_per_mA * t->current_max_A >= 0.0f)) {
        return fail(bad_offset_bytes, OFF(c0b_Ns_per_mA), MROBS_ERR_RANGE);
    }
    if (!in_range(t->alpha_b_N_per_mA, -MROBS_PARAM_MAX, MROBS_PARAM_MAX) ||
        !(t->alpha_a_N_per_m + t->alpha_b_N_per_mA * t->current_max_A >= 0.0f)) {
        return fail(bad_offset_bytes, OFF(alpha_b_N_per_mA), MROBS_ERR_RANGE);
    }
    /* eq. 2: gamma >= |beta| keeps z bounded and J2 <= 0 (implicit-Euler denominator >= 1). */
    if (!in_range(t->beta_per_m2, -t->gamma_per_m2, t->gamma_per_m2)) {
        return fail(bad_offset_bytes, OFF(beta_per_m2), MROBS_ERR_RANGE);
    }
    /* eq. 5 discretised: 0 < 1 - exp(-eta Ts) <= 1. */
    if (!(t->current_lag > 0.0f) || !(t->current_lag <= 1.0f)) {
        return fail(bad_offset_bytes, OFF(current_lag), MROBS_ERR_RANGE);
    }
    if (!(t->accel_limit_mps2 > 0.0f) || !(t->accel_limit_mps2 <= MROBS_ACCEL_LIMIT_MAX)) {
        return fail(bad_offset_bytes, OFF(accel_limit_mps2), MROBS_ERR_RANGE);
    }
    for (j = 0u; j < MROBS_N_PREMISES; ++j) {
        const float lo = t->premise_min[j];
        const float hi = t->premise_max[j];
        if (!in_range(lo, -MROBS_PREMISE_BOUND_MAX, MROBS_PREMISE_BOUND_MAX)) {
            return fail(bad_offset_bytes, OFF(premise_min) + 4u * j, MROBS_ERR_RANGE);
        }
        if (!in_range(hi, -MROBS_PREMISE_BOUND_MAX, MROBS_PREMISE_BOUND_MAX) || !(hi > lo)) {
            return fail(bad_offset_bytes, OFF(premise_max) + 4u * j, MROBS_ERR_RANGE);
        }
    }
    ns = t->n_states;
    for (s = 0u; s < MROBS_MAX_STATES; ++s) {
        const float lo = t->state_min[s];
        const float hi = t->state_max[s];
        if (s < ns) {
            /* the (re)initial state 0 must lie inside the box */
            if (!in_range(lo, -MROBS_STATE_BOUND_MAX, 0.0f)) {
                return fail(bad_offset_bytes, OFF(state_min) + 4u * s, MROBS_ERR_RANGE);
            }
            if (!in_range(hi, 0.0f, MROBS_STATE_BOUND_MAX) || !(hi > lo)) {
                return fail(bad_offset_bytes, OFF(state_max) + 4u * s, MROBS_ERR_RANGE);
            }
        } else {
            /* unused rows are 0: catches a table written for another n_states */
            if (!is_zero_f32(lo)) {
                return fail(bad_offset_bytes, OFF(state_min) + 4u * s, MROBS_ERR_RANGE);
            }
            if (!is_zero_f32(hi)) {
                return fail(bad_offset_bytes, OFF(state_max) + 4u * s, MROBS_ERR_RANGE);
            }
        }
    }
    if (t->acq_samples > MROBS_INVALID_AFTER_MAX) {
        return fail(bad_offset_bytes, OFF(acq_samples), MROBS_ERR_RANGE);
    }
    if ((t->sprung_fill_max_samples < t->invalid_after_samples) ||
        (t->sprung_fill_max_samples > MROBS_INVALID_AFTER_MAX)) {
        return fail(bad_offset_bytes, OFF(sprung_fill_max_samples), MROBS_ERR_RANGE);
    }
    /* acquisition-phase gains: same rules as gain; all 0 when the phase is off */
    off = gains_check(t->gain_acq, (t->acq_samples > 0u) ? ns : 0u, OFF(gain_acq));
    if (off == 0u) {
        off = gains_check(t->gain, ns, OFF(gain));
    }
    if (off != 0u) {
        return fail(bad_offset_bytes, off, MROBS_ERR_RANGE);
    }
    return MROBS_OK;
}

/* ---- init / state handling ------------------------------------------------------------- */

/* Gap closure (gain_table.h): replace the held unsprung samples of the gap just ended by the line
 * from the last trusted sample to this one, d_mps2 = this - held. Only the previous step's v, x1
 * and relative acceleration change; n >= 1 (the caller checks). */
static void close_unsprung_gap(mrobs_observer_t *obs, float d_mps2)
{
    const float n = (float)obs->unsprung_gap_samples; /* <= invalid_after_samples (1e6): exact */
    const float ts = obs->table->Ts_s;
    const float n1 = n + 1.0f;
    obs->x[MROBS_X_V] -= ts * d_mps2 * n * n / (2.0f * n1);
    obs->x[MROBS_X_X1] -= ts * ts * d_mps2 * ((n * n1 * (2.0f * n + 1.0f) / 3.0f) - (n * n)) / (4.0f * n1);
    obs->am_prev_mps2 -= d_mps2 * n / n1;
}

/* Gap slopes (gain_table.h): two steps after an unsprung gap closure, replace the line by the
 * cubic Hermite fill with the end slopes, weighted by w^2 lambda (w: the persistent share of the
 * increments; lambda: the noise shrinkage). b1 = T s1 - d from this sample (a_{+2}) and the one two
 * before it. Only the previous step's v and x1 change (every gap sample is fully integrated by now;
 * am_{k-1} is a trusted sample). All operands are finite: trusted samples, n <= 64, e1 > 0 and
 * ab2 > noise2 > 0 where divided. */
static void slope_correct_unsprung_gap(mrobs_observer_t *obs, float b1_mps2)
{
    const float sn2 = MROBS_ACQ_NOISE_MPS2 * MROBS_ACQ_NOISE_MPS2;
    const float e1 = obs->q_unsprung_m2ps4 - 2.0f * sn2;
    const float n = (float)obs->slope_gap_samples; /* 1 .. MROBS_GAP_SLOPE_MAX_SAMPLES: exact */
    const float n1 = n + 1.0f;
    const float ab = obs->slope_a0_mps2 - b1_mps2; /* (n + 1) / 2 x the slope difference D */
    const float ab2 = ab * ab;
    const float noise2 = sn2 * n1 * n1; /* (n + 1)^2 / 4 x D's noise variance 4 sn^2 */
    float qw = 0.5f * (obs->q2_unsprung_m2ps4 - 6.0f * sn2);
    if (!(qw > 0.0f)) {
        qw = 0.0f;
    }
    if ((e1 > 0.0f) && (qw < e1) && (ab2 > noise2)) {
        /* gain_table.h: why w squared, and the noise shrinkage lambda */
        const float w1 = 1.0f - qw / e1; /* in (0, 1] */
        const float w = w1 * w1 * (1.0f - noise2 / ab2);
        const float ts = obs->table->Ts_s;
        const float inv = 1.0f / n1;
        const float nn = n * (n + n + 1.0f);
        /* power sums of u_j = j / (n + 1), j = 1..n */
        const float p1 = 0.5f * n;
        const float p2 = nn * (1.0f / 6.0f) * inv;
        const float p3 = 0.25f * n * n * inv;
        const float p4 = nn * (3.0f * n * n1 - 1.0f) * (1.0f / 30.0f) * inv * inv * inv;
        const float a0 = obs->slope_a0_mps2;
        const float sum_d = (p3 - 2.0f * p2 + p1) * a0 + (p3 - p2) * b1_mps2;  /* sum delta_j */
        const float sum_ud = (p4 - 2.0f * p3 + p2) * a0 + (p4 - p3) * b1_mps2; /* sum u_j delta_j */
        obs->x[MROBS_X_V] -= w * ts * sum_d;
        obs->x[MROBS_X_X1] -= w * ts * ts * ((n + 2.0f) * sum_d - n1 * sum_ud);
    }
    obs->slope_gap_samples = 0u;
}

/* ---- Kalman acquisition (observer.h; gain_table.h "Kalman acquisition") --------------------
 * A 3-state extended Kalman filter on (x1, v, z) of the core's own step, run for the first
 * acq_kf_samples after a (re)initialisation; b is a known constant then. Covariance stored as the
 * upper triangle P00 P01 P02 P11 P12 P22. Guard rails as in firmware/baselines' EKF: variances in
 * [ACQ_VAR_FLOOR, ACQ_VAR_CAP_FACTOR x initial], |P_ij| <= sqrt(P_ii P_jj). */
#define ACQ_VAR_FLOOR 1.0e-24f
#define ACQ_VAR_CAP_FACTOR 100.0f

/* initial variance of state s (0: x1, 1: v, 2: z): P0 = diag(sd^2), sd_z = z_max / 2 */
static float acq_p0_var(const mrobs_gain_table_t *t, uint32_t s)
{
    float sd = MROBS_ACQ_P0_X1_M;
    if (s == MROBS_X_V) {
        sd = MROBS_ACQ_P0_V_MPS;
    } else if (s == MROBS_X_Z) {
        sd = 0.5f * t->state_max[MROBS_X_Z];
        if (-t->state_min[MROBS_X_Z] > t->state_max[MROBS_X_Z]) {
            sd = -0.5f * t->state_min[MROBS_X_Z];
        }
    } else {
        /* x1 */
    }
    return sd * sd;
}

static void acq_reset(mrobs_observer_t *obs)
{
    obs->acq_P[0] = acq_p0_var(obs->table, MROBS_X_X1);
    obs->acq_P[1] = 0.0f;
    obs->acq_P[2] = 0.0f;
    obs->acq_P[3] = acq_p0_var(obs->table, MROBS_X_V);
    obs->acq_P[4] = 0.0f;
    obs->acq_P[5] = acq_p0_var(obs->table, MROBS_X_Z);
    obs->acq_active = 1u;
}

/* |P_ij| <= sqrt(P_ii P_jj) without a square root (if P_ij^2 > P_ii P_jj: P_ij -> P_ii P_jj / P_ij) */
static float acq_corr_limit(float pij, float pii, float pjj)
{
    const float lim = pii * pjj;
    if ((pij * pij) > lim) {
        return lim / pij;
    }
    return pij;
}

/* Guard rails on a covariance of (x1, v, z) (acq_P, gap_Pu or gap_Ps): variances in [ACQ_VAR_FLOOR,
 * ACQ_VAR_CAP_FACTOR x the acquisition's initial], |P_ij| <= sqrt(P_ii P_jj). Returns whether every
 * entry is finite afterwards. */
static bool cov3_guard(const mrobs_observer_t *obs, float P[6])
{
    static const uint8_t diag[3] = {0u, 3u, 5u};
    float fsum = 0.0f;
    uint32_t s;
    for (s = 0u; s < 3u; ++s) {
        const float cap = obs->cov_cap[s]; /* ACQ_VAR_CAP_FACTOR x acq_p0_var, set at init */
        float d = P[diag[s]];
        if (!(d >= ACQ_VAR_FLOOR)) {
            d = ACQ_VAR_FLOOR; /* also catches NaN; the step's finiteness sum sees the rest */
        }
        if (d > cap) {
            d = cap;
        }
        P[diag[s]] = d;
    }
    P[1] = acq_corr_limit(P[1], P[0], P[3]);
    P[2] = acq_corr_limit(P[2], P[0], P[5]);
    P[4] = acq_corr_limit(P[4], P[3], P[5]);
    for (s = 0u; s < 6u; ++s) {
        fsum = fsum + P[s];
    }
    return is_finite_f32(fsum);
}

/* Guard rails on acq_P, then its finiteness. A covariance that overflowed (only with extreme,
 * still valid, tables: |parameters| up to 1e9 and states up to 1e6 make P H' exceed the float
 * range) ends the acquisition of this (re)initialisation: P back to P0, acq_active = 0, and the
 * step runs the table's gains (whose range analysis, at the top of this file, keeps them finite).
 * Returns false then. */
static bool acq_guard(mrobs_observer_t *obs)
{
    if (!cov3_guard(obs, obs->acq_P)) {
        acq_reset(obs);
        obs->acq_active = 0u;
        return false;
    }
    return true;
}

/* P- = F P F' + var G G' for a covariance of (x1, v, z) (acq_P, gap_Pu, gap_Ps): F, G of acq_predict */
static void cov3_predict(const mrobs_observer_t *obs, float P[6], float dzdv, float dzdz, float var_fill)
{
    const float ts = obs->table->Ts_s;
    const float ht = obs->half_Ts_s;
    const float g0 = ht * ts;
    const float g1 = ts;
    const float g2 = dzdv * ht;
    const float a00 = P[0] + ts * P[1];
    const float a01 = P[1] + ts * P[3];
    const float a02 = P[2] + ts * P[4];
    const float a11 = P[3];
    const float a12 = P[4];
    const float a21 = dzdv * P[3] + dzdz * P[4];
    const float a22 = dzdv * P[4] + dzdz * P[5];
    P[0] = a00 + ts * a01 + var_fill * g0 * g0;
    P[1] = a01 + var_fill * g0 * g1;
    P[2] = dzdv * a01 + dzdz * a02 + var_fill * g0 * g2;
    P[3] = a11 + var_fill * g1 * g1;
    P[4] = dzdv * a11 + dzdz * a12 + var_fill * g1 * g2;
    P[5] = dzdv * a21 + dzdz * a22 + var_fill * g2 * g2;
}

/* P- = F P F' + Q for the step of gain_table.h step 2 with b constant:
 * F = [[1, Ts, 0], [0, 1, 0], [0, dzdv, dzdz]] (d vm / d v = 1), Q = 2 sn^2 G G' + q_z^2 e_z e_z'
 * with G = d(x-)/dw = [Ts^2/2, Ts, dzdv Ts/2] for an input noise w held over the step (both
 * accelerometers, sn = MROBS_ACQ_NOISE_MPS2 each) and q_z^2 = z_max^2 Ts (= 4 P0_zz Ts). */
static bool acq_predict(mrobs_observer_t *obs, float dzdv, float dzdz)
{
    cov3_predict(obs, obs->acq_P, dzdv, dzdz, 2.0f * MROBS_ACQ_NOISE_MPS2 * MROBS_ACQ_NOISE_MPS2);
    obs->acq_P[5] = obs->acq_P[5] + 4.0f * acq_p0_var(obs->table, MROBS_X_Z) * obs->table->Ts_s;
    return acq_guard(obs);
}

/* Kalman gain K [state unit per m/s^2] for the output y = H x (eq. 6 with eq. 1) and P+ = P- - K Pxy'.
 * The sprung sample of this step is both the measurement and part of the input a_k (noise
 * correlated with the prediction): S = cov(x- error, n_s) = -sn^2 Gk, Gk = d(x-)/d(a_k) =
 * [Ts^2/4, Ts/2, dzdv Ts/4]; Pxy = P- H' + S, Pyy = H P- H' + 2 H S + sn^2. Pyy not > 0 (only in
 * overflowed arithmetic) or a non-finite K or P ends the acquisition like acq_guard (K = 0,
 * returns false). */
static bool acq_update(mrobs_observer_t *obs, const float H[3], float dzdv, float K[3])
{
    float *P = obs->acq_P;
    const float ss2 = MROBS_ACQ_NOISE_MPS2 * MROBS_ACQ_NOISE_MPS2;
    const float ht = obs->half_Ts_s;
    const float gk0 = 0.5f * ht * obs->table->Ts_s;
    const float gk1 = ht;
    const float gk2 = dzdv * 0.5f * ht;
    const float pxy0 = P[0] * H[0] + P[1] * H[1] + P[2] * H[2] - ss2 * gk0;
    const float pxy1 = P[1] * H[0] + P[3] * H[1] + P[4] * H[2] - ss2 * gk1;
    const float pxy2 = P[2] * H[0] + P[4] * H[1] + P[5] * H[2] - ss2 * gk2;
    const float hs = -ss2 * (H[0] * gk0 + H[1] * gk1 + H[2] * gk2);
    const float pyy = H[0] * pxy0 + H[1] * pxy1 + H[2] * pxy2 + hs + ss2;
    K[0] = 0.0f;
    K[1] = 0.0f;
    K[2] = 0.0f;
    if (!(pyy > 0.0f) || !is_finite_f32(pyy)) {
        acq_reset(obs);
        obs->acq_active = 0u;
        return false;
    }
    {
        const float inv = 1.0f / pyy;
        K[0] = pxy0 * inv;
        K[1] = pxy1 * inv;
        K[2] = pxy2 * inv;
    }
    P[0] = P[0] - K[0] * pxy0;
    P[1] = P[1] - K[0] * pxy1;
    P[2] = P[2] - K[0] * pxy2;
    P[3] = P[3] - K[1] * pxy1;
    P[4] = P[4] - K[1] * pxy2;
    P[5] = P[5] - K[2] * pxy2;
    if (!is_finite_f32(K[0] + K[1] + K[2]) || !acq_guard(obs)) {
        K[0] = 0.0f;
        K[1] = 0.0f;
        K[2] = 0.0f;
        acq_reset(obs);
        obs->acq_active = 0u;
        return false;
    }
    return true;
}

/* ---- settling after a gap (observer.h, "Settling after a gap") ------------------------------
 * gap_Pu, gap_Ps: covariances of the error of (x1, v, z) that the unsprung and the sprung fill of a
 * gap left, propagated through the step's Jacobian F (cov3_predict, b constant) and shrunk by the
 * gain each step applied (gap_correct). Upper triangle P00 P01 P02 P11 P12 P22. */
/* Input-noise variance standing for the random-walk part of a fill's error at the m-th
 * consecutive sample of a gap (observer.h): m^2 (q - 2 sn^2), q less the white noise's share of
 * the increments, never below 0 (sum m^2 over the gap: the variance of the integrated walk). The
 * held sample's own noise is one constant error over the gap: (2m - 1) sn^2 (sum = n^2 sn^2). */
static float gap_walk_var(float m, float q, float sn2)
{
    float q_walk = q - 2.0f * sn2;
    if (!(q_walk > 0.0f)) {
        q_walk = 0.0f;
    }
    return m * m * q_walk;
}

/* The unsprung gap closure (gain_table.h) replaces the n held samples by the line to the sample
 * that ended the gap. The integrated error of a random walk's bridge has the variance
 * q n (n + 1) (n + 2) / 12 instead of the held walk's q n (n + 1) (2n + 1) / 6, a ratio
 * (n + 2) / (2 (2n + 1)) (1/2 for n = 1, towards 1/4 for long gaps), and the end samples' noise
 * averaged along the line n^2 sn^2 / 2 instead of the held sample's n^2 sn^2: 1/2 for both, exact
 * for the noise and for one-sample gaps, conservative for a long gap's walk.
 * The walk's intensity is the running q until the gap; the gap's own end-to-end change d (the
 * closing sample less the held one, E d^2 = (n + 1) q_walk + 2 sn^2 for a walk) is a second,
 * one-sample estimate of it, q_gap = (d^2 - 2 sn^2) / (n + 1). A smooth road's accelerations change
 * by less than the noise from one sample to the next, so q_walk is 0 there, yet over 20-45 samples
 * they kink (the damper force at a velocity reversal) by tenths of m/s^2, which the line does not
 * follow: the bridge then leaves 2-3x the error the running q predicts (tools/faults/README.md,
 * "Calibration"). So when q_gap > q_walk the unsprung part is rescaled to q_gap, the ratio of the
 * two input-variance sums of observer.h's model (walk sum m^2 = n (n + 1) (2n + 1) / 6, noise
 * n^2 sn^2), before the halving. d cannot tell a kink from a ramp (which the line removes exactly;
 * d less the pre-gap mean slope did no better: the slope of a 2-4 Hz road changes within the mean's
 * 0.1 s), so this errs on the safe side. Both sums are > 0 for n >= 1; d is the difference of two
 * trusted (finite, range-checked) samples. */
static void gap_close_unsprung(mrobs_observer_t *obs, float d_mps2)
{
    uint32_t s;
    const float sn2 = MROBS_ACQ_NOISE_MPS2 * MROBS_ACQ_NOISE_MPS2;
    const float n = (float)obs->unsprung_gap_samples;
    const float d2 = d_mps2 * d_mps2 - 2.0f * sn2; /* (n + 1) q_gap */
    float qn1 = obs->q_unsprung_m2ps4 - 2.0f * sn2;
    float f = 0.5f;
    if (!(qn1 > 0.0f)) {
        qn1 = 0.0f;
    }
    qn1 = qn1 * (n + 1.0f); /* (n + 1) q_walk */
    if (d2 > qn1) {
        /* (q_gap W + N) / (q_walk W + N), numerator and denominator divided by n: q W / n =
         * (n + 1) q t with t = (2n + 1) / 6, N / n = n sn^2 (one division, only on this path) */
        const float t = (n + n + 1.0f) * (1.0f / 6.0f);
        const float ns = n * sn2;
        f = 0.5f * (d2 * t + ns) / (qn1 * t + ns);
    }
    for (s = 0u; s < 6u; ++s) {
        obs->gap_Pu[s] = f * obs->gap_Pu[s];
    }
}

/* P+ = M P- M', M = I - K H: the error of a correction x+ = x- + K (y - H x-) with y exact (the
 * measurement noise belongs to the steady error, not to the gap's). Expanded with u = P- H' and
 * c = H u: P+_ij = P_ij - K_i u_j - u_i K_j + K_i K_j c (30 multiplications instead of 54). */
static void gap_correct(float P[6], const float K[3], const float H[3])
{
    const float u0 = P[0] * H[0] + P[1] * H[1] + P[2] * H[2];
    const float u1 = P[1] * H[0] + P[3] * H[1] + P[4] * H[2];
    const float u2 = P[2] * H[0] + P[4] * H[1] + P[5] * H[2];
    const float c = H[0] * u0 + H[1] * u1 + H[2] * u2;
    const float kc0 = K[0] * c;
    const float kc1 = K[1] * c;
    const float kc2 = K[2] * c;
    P[0] = P[0] - 2.0f * K[0] * u0 + K[0] * kc0;
    P[1] = P[1] - K[0] * u1 - u0 * K[1] + K[0] * kc1;
    P[2] = P[2] - K[0] * u2 - u0 * K[2] + K[0] * kc2;
    P[3] = P[3] - 2.0f * K[1] * u1 + K[1] * kc1;
    P[4] = P[4] - K[1] * u2 - u1 * K[2] + K[1] * kc2;
    P[5] = P[5] - 2.0f * K[2] * u2 + K[2] * kc2;
}

static void gap_end(mrobs_observer_t *obs)
{
    uint32_t s;
    for (s = 0u; s < 6u; ++s) {
        obs->gap_Pu[s] = 0.0f;
        obs->gap_Ps[s] = 0.0f;
    }
    obs->gap_track = 0u;
    obs->gap_settle_samples = 0u;
}

/* ---- start-up bias estimate (observer.h, "Start-up bias estimate") -------------------------- */
/* Window length: window_s in [0, MROBS_WARMUP_S] (checked by the callers), whole blocks */
static void bias_ls_window(mrobs_observer_t *obs, float window_s)
{
    const float blk_f = window_s / obs->table->Ts_s / (float)MROBS_BIAS_LS_BLOCKS + 0.5f; /* <= 2e4 */
    obs->bias_ls_block_samples = (uint32_t)blk_f;
}

/* Arm the window after a (re)initialisation that starts with b = 0 (no bias hold), else off. */
static void bias_ls_reset(mrobs_observer_t *obs)
{
    mrobs_bias_ls_t *ls = &obs->bias_ls;
    (void)memset(ls, 0, sizeof *ls);
    ls->S[MROBS_X_B] = 1.0f;
    if ((obs->bias_ls_block_samples > 0u) && (obs->bias_hold_samples == 0u) &&
        (obs->table->n_states == MROBS_MAX_STATES)) {
        ls->active = 1u;
    }
}

/* S- = F S through this step's prediction (trapezoid in a - b, the z step's Jacobian) */
static void bias_ls_predict(mrobs_observer_t *obs, float dzdv, float dzdz)
{
    float *S = obs->bias_ls.S;
    const float sv = S[MROBS_X_V] - obs->table->Ts_s * S[MROBS_X_B];
    const float svm = 0.5f * (S[MROBS_X_V] + sv);
    S[MROBS_X_X1] = S[MROBS_X_X1] + obs->table->Ts_s * svm;
    S[MROBS_X_Z] = dzdv * svm + dzdz * S[MROBS_X_Z];
    S[MROBS_X_V] = sv;
}

/* S = S- - K phi with the gain the step applied (kb: b's, 0 when b was not corrected); a clean
 * sample's innovation r enters the block's sums */
static void bias_ls_correct(mrobs_bias_ls_t *ls, const float H[3], const float K[3], float kb, float r,
                            bool clean)
{
    float *S = ls->S;
    const float phi = H[0] * S[MROBS_X_X1] + H[1] * S[MROBS_X_V] + H[2] * S[MROBS_X_Z];
    S[MROBS_X_X1] = S[MROBS_X_X1] - K[0] * phi;
    S[MROBS_X_V] = S[MROBS_X_V] - K[1] * phi;
    S[MROBS_X_Z] = S[MROBS_X_Z] - K[2] * phi;
    S[MROBS_X_B] = S[MROBS_X_B] - kb * phi;
    if (clean) {
        ls->blk[0] = ls->blk[0] + phi * r;
        ls->blk[1] = ls->blk[1] + phi * phi;
        sat_inc(&ls->clean);
    }
}

/* Before the step's state is bounded and written (xp: the new state; n: this step's sample count
 * since (re)init): a finished block enters the sums; at the window's end the fit is added to xp if
 * significant (the step's finite check and state bounds then apply to it). Returns
 * MROBS_F_BIAS_ESTIMATED or 0. */
static uint32_t bias_ls_block_end(mrobs_observer_t *obs, float xp[MROBS_MAX_STATES], uint32_t n)
{
    mrobs_bias_ls_t *ls = &obs->bias_ls;
    const uint32_t window = obs->bias_ls_block_samples * MROBS_BIAS_LS_BLOCKS;
    float *q = ls->sum;
    const float a = ls->blk[0];
    const float b = ls->blk[1];
    uint32_t s;
    float d;
    if ((n % obs->bias_ls_block_samples) != 0u) {
        return 0u;
    }
    q[0] = q[0] + a;
    q[1] = q[1] + b;
    q[2] = q[2] + a * a;
    q[3] = q[3] + a * b;
    q[4] = q[4] + b * b;
    ls->blk[0] = 0.0f;
    ls->blk[1] = 0.0f;
    if (n < window) {
        return 0u;
    }
    ls->active = 0u;
    if (!((2u * ls->clean >= window) && (q[1] > 0.0f))) {
        return 0u;
    }
    d = q[0] / q[1];
    /* cluster-robust variance of d: sum over the blocks of (A - d B)^2 / (sum B)^2, x M / (M - 1) */
    ls->delta_mps2 = d;
    ls->var_m2ps4 = ((q[2] - 2.0f * d * q[3] + d * d * q[4]) / (q[1] * q[1])) *
                    ((float)MROBS_BIAS_LS_BLOCKS / ((float)MROBS_BIAS_LS_BLOCKS - 1.0f));
    if (!(d * d > (MROBS_BIAS_LS_T * MROBS_BIAS_LS_T) * ls->var_m2ps4)) {
        return 0u; /* also when NaN */
    }
    for (s = 0u; s < MROBS_MAX_STATES; ++s) {
        xp[s] = xp[s] + ls->S[s] * d;
    }
    ls->applied = 1u;
    return MROBS_F_BIAS_ESTIMATED;
}

/* x = 0 and a new warm-up (observer.h). keep_bias (the re-initialisation after an input outage,
 * observer.h "Restart after an outage"): with a bias state, b keeps its value and is held for the
 * hold period; a 3-state table has no b, so nothing is held and the warm-up is the usual one. */
static void reset_estimate(mrobs_observer_t *obs, bool keep_bias)
{
    uint32_t s;
    const float b = obs->x[MROBS_X_B];
    for (s = 0u; s < MROBS_MAX_STATES; ++s) {
        obs->x[s] = 0.0f;
    }
    obs->bias_hold_samples = 0u;
    obs->warmup_now_samples = obs->warmup_samples;
    if (keep_bias && (obs->table->n_states == MROBS_MAX_STATES)) {
        obs->x[MROBS_X_B] = b;
        obs->bias_hold_samples = obs->restart_hold_samples;
        if (obs->restart_hold_samples > obs->warmup_now_samples) {
            obs->warmup_now_samples = obs->restart_hold_samples;
        }
    }
    obs->clean_since_init = 0u;
    obs->have_prev = 0u;
    obs->am_prev_mps2 = 0.0f;
    obs->sprung_residual_hold_mps2 = 0.0f;
    obs->unsprung_hold_mps2 = 0.0f;
    obs->unsprung_hold_ok = 0u;
    obs->unsprung_gap_samples = 0u;
    obs->unsprung_run = 0u;
    obs->slope_gap_samples = 0u;
    obs->sprung_gap_samples = 0u;
    obs->sprung_res_ok = 0u;
    obs->samples_since_init = 0u;
    acq_reset(obs);
    gap_end(obs);
    bias_ls_reset(obs);
}

int32_t mrobs_observer_init(mrobs_observer_t *obs, const mrobs_gain_table_t *table)
{
    int32_t err;
    if (obs == NULL) {
        return MROBS_ERR_NULL;
    }
    (void)memset(obs, 0, sizeof *obs);
    obs->table = NULL;
    err = mrobs_table_check(table, NULL);
    if (err != MROBS_OK) {
        return err; /* obs->table stays NULL: step reports INVALID */
    }
    obs->table = table;
    {
        uint32_t s;
        for (s = 0u; s < 3u; ++s) {
            obs->cov_cap[s] = ACQ_VAR_CAP_FACTOR * acq_p0_var(table, s); /* cov3_guard's, once */
        }
    }
    obs->i_A = 0.0f;
    obs->u_hold_A = 0.0f;
    obs->invalid = 0u;
    obs->half_Ts_s = 0.5f * table->Ts_s;
    /* Ts in [1e-5, 0.1] s (validated): 10 .. 100000 samples */
    {
        const float warmup_f = MROBS_WARMUP_S / table->Ts_s + 0.5f; /* MISRA 10.8: cast a plain value */
        obs->warmup_samples = (uint32_t)warmup_f;
    }
    if (table->acq_samples > obs->warmup_samples) {
        obs->warmup_samples = table->acq_samples; /* DEGRADED for the whole acquisition phase */
    }
    {
        const float hold_f = MROBS_RESTART_HOLD_S / table->Ts_s + 0.5f; /* 50 .. 500000 samples */
        obs->restart_hold_samples = (uint32_t)hold_f;
    }
    {
        const float acq_f = MROBS_ACQ_S / table->Ts_s + 0.5f; /* 4 .. 40000 samples */
        obs->acq_kf_samples = (uint32_t)acq_f;
    }
    if (obs->acq_kf_samples > obs->warmup_samples) {
        obs->warmup_samples = obs->acq_kf_samples; /* never VALID while acquiring */
    }
    obs->q_alpha = table->Ts_s / MROBS_GAP_Q_TAU_S; /* Ts in [1e-5, 0.1] s: in (0, 1] */
    {
        const float settle_f = MROBS_GAP_SETTLE_MAX_S / table->Ts_s + 0.5f; /* 100 .. 1000000 samples */
        obs->gap_settle_max_samples = (uint32_t)settle_f;
    }
    bias_ls_window(obs, MROBS_BIAS_LS_S);
    reset_estimate(obs, false);
    obs->k_total_N_per_m = table->k_s_N_per_m + table->k0_N_per_m;
    return MROBS_OK;
}

int32_t mrobs_observer_recheck(mrobs_observer_t *obs)
{
    int32_t err;
    if (obs == NULL) {
        return MROBS_ERR_NULL;
    }
    err = mrobs_table_check(obs->table, NULL);
    if (err != MROBS_OK) {
        obs->table = NULL;
    }
    return err;
}

int32_t mrobs_observer_warm_start(mrobs_observer_t *obs, float bias_mps2)
{
    const mrobs_gain_table_t *t;
    if ((obs == NULL) || (obs->table == NULL)) {
        return MROBS_ERR_NULL;
    }
    t = obs->table;
    if ((t->n_states != MROBS_MAX_STATES) || (obs->health.samples != 0u) ||
        !in_range(bias_mps2, t->state_min[MROBS_X_B], t->state_max[MROBS_X_B])) {
        return MROBS_ERR_RANGE;
    }
    obs->x[MROBS_X_B] = bias_mps2;
    reset_estimate(obs, true);
    return MROBS_OK;
}

/* The start options' common contract: an initialised obs, no step run yet, value_s in [0, MROBS_WARMUP_S] */
static int32_t start_option_check(const mrobs_observer_t *obs, float value_s)
{
    if ((obs == NULL) || (obs->table == NULL)) {
        return MROBS_ERR_NULL;
    }
    if ((obs->health.samples != 0u) || !in_range(value_s, 0.0f, MROBS_WARMUP_S)) {
        return MROBS_ERR_RANGE;
    }
    return MROBS_OK;
}

int32_t mrobs_observer_set_acquisition(mrobs_observer_t *obs, float acq_s)
{
    const int32_t err = start_option_check(obs, acq_s);
    if (err == MROBS_OK) {
        const float acq_f = acq_s / obs->table->Ts_s + 0.5f; /* <= 2e5 samples (Ts >= 1e-5 s) */
        obs->acq_kf_samples = (uint32_t)acq_f;
    }
    return err; /* the warm-up (>= MROBS_WARMUP_S) still covers it */
}

int32_t mrobs_observer_set_bias_estimate(mrobs_observer_t *obs, float window_s)
{
    const int32_t err = start_option_check(obs, window_s);
    if (err == MROBS_OK) {
        bias_ls_window(obs, window_s);
        bias_ls_reset(obs); /* off after a warm start (b held) as after an outage restart */
    }
    return err;
}

const mrobs_health_t *mrobs_observer_health(const mrobs_observer_t *obs)
{
    return (obs == NULL) ? NULL : &obs->health;
}

const char *mrobs_error_name(int32_t err)
{
    switch (err) {
    case MROBS_OK:
        return "MROBS_OK";
    case MROBS_ERR_NULL:
        return "MROBS_ERR_NULL";
    case MROBS_ERR_SCHEMA:
        return "MROBS_ERR_SCHEMA";
    case MROBS_ERR_FORM:
        return "MROBS_ERR_FORM";
    case MROBS_ERR_DIMENSIONS:
        return "MROBS_ERR_DIMENSIONS";
    case MROBS_ERR_CRC:
        return "MROBS_ERR_CRC";
    case MROBS_ERR_NONFINITE:
        return "MROBS_ERR_NONFINITE";
    case MROBS_ERR_RANGE:
        return "MROBS_ERR_RANGE";
    default:
        return "unknown";
    }
}

/* ---- the step ------------------------------------------------------------------------- */

/* Output of a step that produced no estimate (INVALID). */
static uint32_t write_invalid(mrobs_output_t *out, float current_A, uint32_t flags, uint32_t since)
{
    if (out != NULL) {
        (void)memset(out, 0, sizeof *out);
        out->current_A = current_A;
        out->status = MROBS_STATUS_INVALID;
        out->flags = flags;
        out->samples_since_init = since;
    }
    return MROBS_STATUS_INVALID;
}

uint32_t mrobs_observer_step(mrobs_observer_t *obs, const mrobs_input_t *in, mrobs_output_t *out)
{
    const mrobs_gain_table_t *t;
    mrobs_health_t *hl;
    uint32_t flags = 0u;
    uint32_t clamped;
    bool required_rejected;
    bool as_ok, au_ok, cmd_ok, meas_ok;
    uint32_t status;
    uint32_t ns, s, j;
    float as, au, u, i_k, c0, alpha, am, b, a_prev, a_k, v, v_p, x1_p, v_m, z, z_p, g, j2_m;
    float p[MROBS_N_PREMISES], w_lo[MROBS_N_PREMISES], w_hi[MROBS_N_PREMISES];
    float h[MROBS_N_VERTICES];
    float xp[MROBS_MAX_STATES];
    float r = 0.0f;
    float gap_sd = 0.0f;
    bool in_acq;
    float acq_dzdv = 0.0f;

    if ((obs == NULL) || (obs->table == NULL) || (in == NULL)) {
        return write_invalid(out, 0.0f, 0u, 0u);
    }
    t = obs->table;
    hl = &obs->health;
    ns = t->n_states;
    sat_inc(&hl->samples);

    /* ---- input acceptance ---- */
    as = in->accel_sprung_mps2;
    au = in->accel_unsprung_mps2;
    as_ok = ((in->valid_flags & MROBS_IN_SPRUNG_OK) != 0u) && is_finite_f32(as) &&
            (fabsf(as) <= t->accel_limit_mps2);
    au_ok = ((in->valid_flags & MROBS_IN_UNSPRUNG_OK) != 0u) && is_finite_f32(au) &&
            (fabsf(au) <= t->accel_limit_mps2);
    cmd_ok = ((in->valid_flags & MROBS_IN_CMD_OK) != 0u) && is_finite_f32(in->current_cmd_A);
    meas_ok = false;
    if ((in->valid_flags & MROBS_IN_MEAS_OK) != 0u) {
        meas_ok = in_range(in->current_meas_A, -0.5f * t->current_max_A, 1.5f * t->current_max_A);
        if (!meas_ok) {
            flags |= MROBS_F_REJ_MEAS;
            sat_inc(&hl->rejected_meas);
        }
    }
    if (!as_ok) {
        flags |= MROBS_F_REJ_SPRUNG;
        sat_inc(&hl->rejected_sprung);
    }
    if (!au_ok) {
        flags |= MROBS_F_REJ_UNSPRUNG;
        sat_inc(&hl->rejected_unsprung);
    }

    /* ---- step 1: coil current, eq. 5 discretised exactly ---- */
    if (cmd_ok) {
        clamped = 0u;
        obs->u_hold_A = clampf(in->current_cmd_A, 0.0f, t->current_max_A, &clamped);
        if (clamped != 0u) {
            flags |= MROBS_F_CMD_CLAMPED;
            sat_inc(&hl->cmd_clamped);
        }
    } else {
        flags |= MROBS_F_REJ_CMD;
        sat_inc(&hl->rejected_cmd);
    }
    u = obs->u_hold_A;
    i_k = obs->i_A + t->current_lag * (u - obs->i_A);
    if (meas_ok) {
        clamped = 0u;
        i_k = clampf(in->current_meas_A, 0.0f, t->current_max_A, &clamped);
    }
    obs->i_A = i_k;

    /* ---- consecutive rejections, INVALID and clean re-initialisation ---- */
    required_rejected = (!as_ok) || (!au_ok) || (!cmd_ok);
    if (required_rejected) {
        sat_inc(&hl->consecutive_rejected);
    } else {
        hl->consecutive_rejected = 0u;
    }
    /* gain_table.h, outage limits: a sprung-only gap runs on the model fill up to its own limit */
    if ((!au_ok) || (!cmd_ok)) {
        sat_inc(&hl->consecutive_rejected_unsprung_cmd);
    } else {
        hl->consecutive_rejected_unsprung_cmd = 0u;
    }
    if (obs->invalid != 0u) {
        if (required_rejected) {
            sat_inc(&hl->invalid_samples);
            return write_invalid(out, i_k, flags, 0u);
        }
        /* data is back: start again from x = 0 with the learnt bias held (observer.h) */
        obs->invalid = 0u;
        reset_estimate(obs, obs->hold_on_return != 0u);
        flags |= MROBS_F_REINIT;
        sat_inc(&hl->reinits);
    } else if ((hl->consecutive_rejected_unsprung_cmd >= t->invalid_after_samples) ||
               (hl->consecutive_rejected >= t->sprung_fill_max_samples)) {
        obs->invalid = 1u;
        /* an outage of a running estimate, or of a hold (outage restart, warm start); not the
         * wait for the first data after init */
        obs->hold_on_return = 0u;
        if ((obs->clean_since_init != 0u) || (obs->bias_hold_samples != 0u)) {
            obs->hold_on_return = 1u;
        }
        reset_estimate(obs, obs->hold_on_return != 0u);
        sat_inc(&hl->invalid_samples);
        return write_invalid(out, i_k, flags, 0u);
    } else {
        /* valid and not yet INVALID: go on */
    }

    if (!required_rejected) {
        obs->clean_since_init = 1u;
    }

    /* eq. 4 and eq. 3 at this step's current: the gap fill (step 2) and the output (step 4) */
    c0 = t->c0a_Ns_per_m + t->c0b_Ns_per_mA * i_k;
    alpha = t->alpha_a_N_per_m + t->alpha_b_N_per_mA * i_k;

    /* ---- step 2: prediction (trapezoid in the measured relative acceleration) ---- */
    /* Gap fill (gain_table.h, clarifications): a rejected sprung sample is replaced by the model's
     * sprung acceleration (eq. 6 with eq. 1, 3, 4) at the previous estimate and this step's
     * current, plus the model residual of the last trusted sprung sample (so the fill starts
     * where the sensor left off and then follows the model's dynamics instead of staying flat);
     * a rejected unsprung sample by the last trusted one. Both rejected: both fills. When the
     * unsprung sample is back after a gap, the gap's held samples are first replaced by the line
     * to this one (gain_table.h, "Gap closure"). */
    if (au_ok && (obs->unsprung_gap_samples > 0u) && (obs->unsprung_hold_ok != 0u)) {
        const float d = au - obs->unsprung_hold_mps2;
        close_unsprung_gap(obs, d);
        gap_close_unsprung(obs, d);
        /* gain_table.h "Gap slopes": pending until two more trusted samples give the end slope */
        obs->slope_gap_samples = 0u;
        if ((obs->unsprung_run >= 3u) && (obs->unsprung_gap_samples <= MROBS_GAP_SLOPE_MAX_SAMPLES)) {
            obs->slope_gap_samples = obs->unsprung_gap_samples;
            obs->slope_d_mps2 = d;
            obs->slope_a0_mps2 = 0.5f * ((float)obs->unsprung_gap_samples + 1.0f) *
                                     (obs->unsprung_hold_mps2 - obs->unsprung_prev_mps2[1]) -
                                 d;
        }
    } else if (au_ok && (obs->slope_gap_samples > 0u) && (obs->unsprung_gap_samples == 0u) &&
               (obs->unsprung_run == 2u)) {
        slope_correct_unsprung_gap(obs, 0.5f * ((float)obs->slope_gap_samples + 1.0f) *
                                                (au - obs->unsprung_prev_mps2[0]) -
                                            obs->slope_d_mps2);
    } else {
        /* no closure, no pending slope correction this step */
    }
    {
        const float y_prev = -(obs->k_total_N_per_m * obs->x[MROBS_X_X1] + c0 * obs->x[MROBS_X_V] +
                               alpha * obs->x[MROBS_X_Z]) /
                             t->m_s_kg;
        float as_used = y_prev + obs->sprung_residual_hold_mps2;
        float au_used = obs->unsprung_hold_mps2;
        if (as_ok) {
            const float res = as - y_prev;
            if ((obs->sprung_res_ok != 0u) && (obs->sprung_gap_samples == 0u)) {
                const float d = res - obs->sprung_residual_hold_mps2;
                obs->q_sprung_m2ps4 = obs->q_sprung_m2ps4 + obs->q_alpha * (d * d - obs->q_sprung_m2ps4);
            }
            obs->sprung_residual_hold_mps2 = res;
            obs->sprung_res_ok = 1u;
            obs->sprung_gap_samples = 0u;
            as_used = as;
        } else {
            sat_inc(&obs->sprung_gap_samples);
        }
        if (au_ok) {
            if ((obs->unsprung_hold_ok != 0u) && (obs->unsprung_gap_samples == 0u)) {
                const float d = au - obs->unsprung_hold_mps2;
                obs->q_unsprung_m2ps4 =
                    obs->q_unsprung_m2ps4 + obs->q_alpha * (d * d - obs->q_unsprung_m2ps4);
                if (obs->unsprung_run >= 2u) {
                    const float d2 = d - (obs->unsprung_hold_mps2 - obs->unsprung_prev_mps2[0]);
                    obs->q2_unsprung_m2ps4 =
                        obs->q2_unsprung_m2ps4 + obs->q_alpha * (d2 * d2 - obs->q2_unsprung_m2ps4);
                }
                obs->unsprung_prev_mps2[1] = obs->unsprung_prev_mps2[0];
                obs->unsprung_prev_mps2[0] = obs->unsprung_hold_mps2;
                if (obs->unsprung_run < 3u) {
                    obs->unsprung_run += 1u;
                }
            } else {
                obs->unsprung_run = 1u; /* the first trusted sample since (re)init or a gap */
            }
            obs->unsprung_gap_samples = 0u;
            obs->unsprung_hold_ok = 1u;
            obs->unsprung_hold_mps2 = au;
            au_used = au;
        } else {
            sat_inc(&obs->unsprung_gap_samples);
            obs->slope_gap_samples = 0u; /* a new gap before the end slope: the line stays */
        }
        am = as_used - au_used;
    }
    if (obs->have_prev == 0u) {
        obs->am_prev_mps2 = am;
        obs->have_prev = 1u;
    }
    b = (ns == 4u) ? obs->x[MROBS_X_B] : 0.0f;
    a_prev = obs->am_prev_mps2 - b;
    a_k = am - b;
    obs->am_prev_mps2 = am;

    v = obs->x[MROBS_X_V];
    z = obs->x[MROBS_X_Z];
    v_p = v + obs->half_Ts_s * (a_prev + a_k);
    x1_p = obs->x[MROBS_X_X1] + obs->half_Ts_s * (v + v_p);
    v_m = 0.5f * (v + v_p);
    /* eq. 2 with n = 2: g = A v - gamma |v| z|z| - beta v z^2; J2 = dg/dz */
    g = t->A * v_m - t->gamma_per_m2 * fabsf(v_m) * z * fabsf(z) - t->beta_per_m2 * v_m * z * z;
    j2_m = -2.0f * t->gamma_per_m2 * fabsf(v_m) * fabsf(z) - 2.0f * t->beta_per_m2 * v_m * z;
    if (t->form == MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z) {
        z_p = implicit_z_step(t, v_m, z);
    } else {
        /* linearly implicit Euler; denominator >= 1 since gamma >= |beta| (validated) */
        z_p = z + t->Ts_s * g / (1.0f - t->Ts_s * j2_m);
    }
    xp[MROBS_X_X1] = x1_p;
    xp[MROBS_X_V] = v_p;
    xp[MROBS_X_Z] = z_p;
    xp[MROBS_X_B] = b;

    /* ---- Kalman acquisition (observer.h): covariance prediction through the Jacobian of this
     *      step's z update, d z- / d vm and d z- / d z ---- */
    in_acq = (obs->acq_active != 0u) && (obs->samples_since_init < obs->acq_kf_samples);
    if ((!as_ok) || (!au_ok)) {
        if (obs->gap_track == 0u) {
            gap_end(obs); /* P = 0 at the gap's start */
            obs->gap_track = 1u;
        }
        obs->gap_settle_samples = 0u;
    }
    if (in_acq || (obs->gap_track != 0u) || (obs->bias_ls.active != 0u)) {
        float dzdz;
        if (t->form == MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z) {
            /* z- = z + Ts g(vm, z-): implicit function theorem at (vm, z-); J1, J2 factored as
             * the premises below (no inf - inf) */
            const float sv = sign_f(v_m);
            const float sz = sign_f(z_p);
            const float a1 = t->gamma_per_m2 * sv + t->beta_per_m2 * sz;
            const float a2 = t->gamma_per_m2 + t->beta_per_m2 * (sv * sz);
            const float j1_p = t->A - (a1 * fabsf(z_p)) * z_p;
            const float den = 1.0f + 2.0f * t->Ts_s * (a2 * (fabsf(v_m) * fabsf(z_p))); /* 1 - Ts J2 >= 1 */
            dzdz = 1.0f / den;
            acq_dzdv = t->Ts_s * j1_p / den;
        } else {
            /* z- = z + Ts g / (1 - Ts J2) at (vm, z), differentiated through g and J2 */
            const float den = 1.0f - t->Ts_s * j2_m;
            const float j1_m = t->A - t->gamma_per_m2 * sign_f(v_m) * z * fabsf(z) - t->beta_per_m2 * z * z;
            const float dj2dz =
                -2.0f * t->gamma_per_m2 * fabsf(v_m) * sign_f(z) - 2.0f * t->beta_per_m2 * v_m;
            const float dj2dv = -2.0f * t->gamma_per_m2 * sign_f(v_m) * fabsf(z) - 2.0f * t->beta_per_m2 * z;
            dzdz = 1.0f + t->Ts_s * j2_m / den + t->Ts_s * t->Ts_s * g * dj2dz / (den * den);
            acq_dzdv = t->Ts_s * j1_m / den + t->Ts_s * t->Ts_s * g * dj2dv / (den * den);
        }
        if (in_acq) {
            in_acq = acq_predict(obs, acq_dzdv, dzdz);
        }
        if (obs->bias_ls.active != 0u) {
            bias_ls_predict(obs, acq_dzdv, dzdz);
        }
        if (obs->gap_track != 0u) {
            /* the fills' errors as input noise at the m-th sample of a gap (observer.h) */
            const float sn2 = MROBS_ACQ_NOISE_MPS2 * MROBS_ACQ_NOISE_MPS2;
            float var_u = 0.0f;
            float var_s = 0.0f;
            if (!au_ok) {
                const float m = (float)obs->unsprung_gap_samples;
                var_u = gap_walk_var(m, obs->q_unsprung_m2ps4, sn2) + (2.0f * m - 1.0f) * sn2;
            }
            if (!as_ok) {
                const float m = (float)obs->sprung_gap_samples;
                var_s = gap_walk_var(m, obs->q_sprung_m2ps4, sn2) + (2.0f * m - 1.0f) * sn2;
            }
            cov3_predict(obs, obs->gap_Pu, acq_dzdv, dzdz, var_u);
            cov3_predict(obs, obs->gap_Ps, acq_dzdv, dzdz, var_s);
        }
    }

    /* ---- step 3: premises at the prediction, memberships, vertex weights ---- */
    p[MROBS_P_CURRENT] = i_k;
    /* J1 = A - (gamma sign(v) + beta sign(z)) z|z|, J2 = -2 (gamma + beta sign(v) sign(z)) |v||z|:
     * the same values as the expanded forms, factored so that a huge prediction can only give an
     * infinite premise (then clamped to its sector bound), never inf - inf = NaN (gamma = -beta
     * with a z prediction far outside z_max; found by fuzz_gain_table) */
    {
        const float sv = sign_f(v_p);
        const float sz = sign_f(z_p);
        const float a1 = t->gamma_per_m2 * sv + t->beta_per_m2 * sz;
        const float a2 = t->gamma_per_m2 + t->beta_per_m2 * (sv * sz);
        p[MROBS_P_J1] = t->A - (a1 * fabsf(z_p)) * z_p;
        p[MROBS_P_J2] = -2.0f * a2 * (fabsf(v_p) * fabsf(z_p));
    }
    clamped = 0u;
    for (j = 0u; j < MROBS_N_PREMISES; ++j) {
        p[j] = clampf(p[j], t->premise_min[j], t->premise_max[j], &clamped);
        w_lo[j] = (t->premise_max[j] - p[j]) / (t->premise_max[j] - t->premise_min[j]);
        w_hi[j] = 1.0f - w_lo[j];
    }
    if (clamped != 0u) {
        flags |= MROBS_F_PREMISE_CLAMPED;
        sat_inc(&hl->premise_clamped);
    }
    {
        /* h_j = m0 m1 m2, bit0 -> premise 0 hi, bit1 -> premise 1 hi, bit2 -> premise 2 hi */
        const float m01[4] = {w_lo[0] * w_lo[1], w_hi[0] * w_lo[1], w_lo[0] * w_hi[1], w_hi[0] * w_hi[1]};
        for (j = 0u; j < 4u; ++j) {
            h[j] = m01[j] * w_lo[2];
            h[j + 4u] = m01[j] * w_hi[2];
        }
    }

    /* ---- step 4: correction with the sprung-mass acceleration, eq. 6 with eq. 1, 3, 4 ---- */
    if (as_ok) {
        const float y = -(obs->k_total_N_per_m * x1_p + c0 * v_p + alpha * z_p) / t->m_s_kg;
        float H[3] = {0.0f, 0.0f, 0.0f};
        float k_applied[3] = {0.0f, 0.0f, 0.0f}; /* the gain of x1, v, z this step used */
        float kb_applied = 0.0f;                 /* ... and of b */
        r = as - y;
        if (in_acq || (obs->gap_track != 0u) || (obs->bias_ls.active != 0u)) {
            /* output row, eq. 6 with eq. 1: for the Kalman gain and the gap's covariance only */
            H[0] = -obs->k_total_N_per_m / t->m_s_kg;
            H[1] = -c0 / t->m_s_kg;
            H[2] = -alpha / t->m_s_kg;
        }
        if (in_acq) {
            /* Kalman acquisition: x1, v, z corrected with the Kalman gain, b not corrected */
            float K[3];
            in_acq = acq_update(obs, H, acq_dzdv, K); /* false: ended, this step runs the table's gains */
            xp[0] = xp[0] + K[0] * r;
            xp[1] = xp[1] + K[1] * r;
            xp[2] = xp[2] + K[2] * r;
            k_applied[0] = K[0];
            k_applied[1] = K[1];
            k_applied[2] = K[2];
            if (in_acq && (obs->samples_since_init < obs->bias_hold_samples)) {
                flags |= MROBS_F_BIAS_HELD;
            }
        }
        if (!in_acq) {
            /* blended gain K(h) = sum_j h_j K_j over all four columns: unused columns are 0
             * (validated), so b stays exactly 0 with a 3-state table; summed in vertex order.
             * Acquisition phase (gain_table.h step 4): gain_acq for the first acq_samples steps. */
            const float(*gk)[MROBS_MAX_STATES] =
                (obs->samples_since_init < t->acq_samples) ? t->gain_acq : t->gain;
            float k0 = h[0] * gk[0][0];
            float k1 = h[0] * gk[0][1];
            float k2 = h[0] * gk[0][2];
            float k3 = h[0] * gk[0][3];
            for (j = 1u; j < MROBS_N_VERTICES; ++j) {
                const float hj = h[j];
                k0 = k0 + hj * gk[j][0];
                k1 = k1 + hj * gk[j][1];
                k2 = k2 + hj * gk[j][2];
                k3 = k3 + hj * gk[j][3];
            }
            xp[0] = xp[0] + k0 * r;
            xp[1] = xp[1] + k1 * r;
            xp[2] = xp[2] + k2 * r;
            k_applied[0] = k0;
            k_applied[1] = k1;
            k_applied[2] = k2;
            /* restart after an outage: b held while the pull-in of x1, v, z lasts (observer.h) */
            if (obs->samples_since_init >= obs->bias_hold_samples) {
                xp[3] = xp[3] + k3 * r;
                kb_applied = k3;
            } else {
                flags |= MROBS_F_BIAS_HELD;
            }
        }
        if (obs->gap_track != 0u) {
            gap_correct(obs->gap_Pu, k_applied, H);
            gap_correct(obs->gap_Ps, k_applied, H);
        }
        if (obs->bias_ls.active != 0u) {
            bias_ls_correct(&obs->bias_ls, H, k_applied, kb_applied, r, !required_rejected);
        }
    }

    /* ---- settling after a gap (observer.h): the gap's error reported, flagged above the bar ---- */
    if (obs->gap_track != 0u) {
        const float bar = MROBS_GAP_SETTLED_V_MPS * MROBS_GAP_SETTLED_V_MPS;
        float pvv = 0.0f;
        if (!cov3_guard(obs, obs->gap_Pu) || !cov3_guard(obs, obs->gap_Ps)) {
            gap_end(obs); /* overflowed (extreme tables only): nothing left to track */
        } else {
            pvv = obs->gap_Pu[3] + obs->gap_Ps[3];
            gap_sd = sqrtf(pvv);
            if (pvv > bar) {
                flags |= MROBS_F_GAP_SETTLING;
            }
        }
        if (as_ok && au_ok && (obs->gap_track != 0u)) {
            sat_inc(&obs->gap_settle_samples);
            if ((pvv <= bar) || (obs->gap_settle_samples >= obs->gap_settle_max_samples)) {
                gap_end(obs);
            }
        }
    }

    /* ---- start-up bias estimate (observer.h): the window's end, applied to xp before its bounds ---- */
    if (obs->bias_ls.active != 0u) {
        flags |= bias_ls_block_end(obs, xp, obs->samples_since_init + 1u);
    }

    /* ---- bounds. A non-finite value cannot arise with a validated table, but if the table
     *      memory were corrupted after init it must still never reach the outputs: any NaN or
     *      Inf among the new states, the innovation or the memberships makes this sum
     *      non-finite (with validated ranges every term is < 1e30, so it cannot overflow). ---- */
    {
        float fsum = xp[0] + xp[1] + xp[2] + xp[3] + r;
        for (j = 0u; j < MROBS_N_VERTICES; ++j) {
            fsum = fsum + h[j];
        }
        if (in_acq) {
            flags |= MROBS_F_ACQUIRING;
        }
        if (!is_finite_f32(fsum)) {
            flags |= MROBS_F_NUMERIC_FAULT;
        }
    }
    clamped = 0u;
    if ((flags & MROBS_F_NUMERIC_FAULT) != 0u) {
        sat_inc(&hl->numeric_faults);
        reset_estimate(obs, false); /* nothing of a non-finite state is kept */
        r = 0.0f;
        for (j = 0u; j < MROBS_N_VERTICES; ++j) {
            h[j] = is_finite_f32(h[j]) ? h[j] : 0.0f;
        }
        for (j = 0u; j < MROBS_N_PREMISES; ++j) {
            p[j] = is_finite_f32(p[j]) ? p[j] : 0.0f;
        }
    } else {
        /* unused rows have bounds [0, 0] (validated) */
        for (s = 0u; s < MROBS_MAX_STATES; ++s) {
            obs->x[s] = clampf(xp[s], t->state_min[s], t->state_max[s], &clamped);
        }
    }
    if (clamped != 0u) {
        flags |= MROBS_F_STATE_CLAMPED;
        sat_inc(&hl->state_clamped);
    }
    sat_inc(&obs->samples_since_init);
    if (obs->samples_since_init <= obs->warmup_now_samples) {
        flags |= MROBS_F_WARMUP;
    }

    status = MROBS_STATUS_VALID;
    if (required_rejected || ((flags & (MROBS_F_REJ_MEAS | MROBS_F_NUMERIC_FAULT | MROBS_F_WARMUP)) != 0u)) {
        status = MROBS_STATUS_DEGRADED;
        sat_inc(&hl->degraded_samples);
    }

    if (out != NULL) {
        for (s = 0u; s < MROBS_MAX_STATES; ++s) {
            out->x[s] = obs->x[s];
        }
        out->v_rel_mps = obs->x[MROBS_X_V];
        out->current_A = i_k;
        for (j = 0u; j < MROBS_N_PREMISES; ++j) {
            out->premise[j] = p[j];
        }
        for (j = 0u; j < MROBS_N_VERTICES; ++j) {
            out->h[j] = h[j];
        }
        out->innovation_mps2 = r;
        out->gap_error_sd_mps = gap_sd;
        out->status = status;
        out->flags = flags;
        out->samples_since_init = obs->samples_since_init;
    }
    return status;
}
