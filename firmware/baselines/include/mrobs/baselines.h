/*
 * mrobs baseline estimators — what the T-S observer core is benchmarked against
 * (tools/mrobs bench, issue 6). Same inputs, same 1 kHz step, same bad-input rules as the core.
 *
 *   ekf  extended Kalman filter on the core's damper model: 3 states [x1, v, z] (optionally a 4th,
 *        the relative-acceleration bias b as in the core: "ekf-b"), the measured
 *        relative acceleration a_s - a_u as its input, the sprung-mass acceleration a_s as its one
 *        output (eq. 6 with eq. 1), coil current from the command through eq. 5, the Bouc-Wen law
 *        (eq. 2, n = 2) stepped with the core's linearly implicit Euler (gain_table.h, step 2).
 *        Tuning (README.md next to this file): Q from the accelerometer noise entering through
 *        the input, R from the sprung accelerometer noise, their cross-covariance (a_s appears in
 *        both), a small random walk on z.
 *   hpf  the model-free production baseline: the relative acceleration through a DC blocker
 *        (high-pass, corner f_block_Hz) and a leaky integrator (corner f_leak_Hz), both Tustin.
 *
 * Both: caller-owned state, no heap, no recursion, no file-scope mutable state, bounded loops,
 * float arithmetic only, no libm calls. Inputs (mrobs_input_t, observer.h) are accepted exactly
 * like the core accepts them (flag set, finite, |a| <= accel_limit_mps2; command clamped to
 * [0, current_max_A]); rejections are flagged (MROBS_F_*) and counted (mrobs_health_t); after
 * invalid_after_samples consecutive samples with a required input rejected the estimator reports
 * MROBS_STATUS_INVALID with zero outputs and restarts from its initial state when data returns.
 * No output is ever NaN or Inf, for any input bit pattern.
 */
#ifndef MROBS_BASELINES_H
#define MROBS_BASELINES_H

#include <stdint.h>

#include "mrobs/gain_table.h"
#include "mrobs/observer.h"

#ifdef __cplusplus
extern "C" {
#endif

/* EKF state vector: x1 [m], v [m/s], z [m] and, with n_states == 4 ("ekf-b"), the bias b of the
 * measured relative acceleration [m/s^2] (indices MROBS_X_X1, MROBS_X_V, MROBS_X_Z, MROBS_X_B,
 * the same as the core's). */
#define MROBS_EKF_N 4u

/* ---- EKF ------------------------------------------------------------------------------------ */

/* EKF configuration: the model (same fields and units as mrobs_gain_table_t) and the noise. */
typedef struct mrobs_ekf_config {
    float Ts_s;             /* step [s], (1e-5, 0.1] */
    float m_s_kg;           /* sprung mass [kg], [1, 1e4] */
    float k_s_N_per_m;      /* suspension spring [N/m] */
    float c0a_Ns_per_m;     /* eq. 4 */
    float c0b_Ns_per_mA;    /* eq. 4, per ampere */
    float k0_N_per_m;       /* eq. 1 */
    float alpha_a_N_per_m;  /* eq. 3 */
    float alpha_b_N_per_mA; /* eq. 3, per ampere */
    float A;                /* eq. 2 [-] */
    float beta_per_m2;      /* eq. 2, n = 2; |beta| <= gamma required */
    float gamma_per_m2;     /* eq. 2, n = 2 */
    float current_lag;      /* 1 - exp(-eta Ts), (0, 1] */
    float current_max_A;    /* command range [0, max] */
    float accel_limit_mps2; /* |a| above this is rejected */
    uint32_t invalid_after_samples;
    uint32_t n_states;            /* 3 (x1, v, z) or 4 (+ bias b) */
    float state_min[MROBS_EKF_N]; /* clamps [m, m/s, m, m/s^2]; min <= 0 <= max (row 3: n = 4) */
    float state_max[MROBS_EKF_N];
    /* noise model (README.md, "EKF tuning") */
    float noise_sprung_mps2;   /* RMS white noise per sample of the sprung accelerometer, > 0 */
    float noise_unsprung_mps2; /* RMS white noise per sample of the unsprung accelerometer, >= 0 */
    float q_z_m;               /* random-walk standard deviation of z per step [m], >= 0 */
    float q_b_mps2;            /* random-walk standard deviation of b per step [m/s^2], >= 0 */
    float p0_sd[MROBS_EKF_N];  /* initial standard deviations [m, m/s, m, m/s^2], > 0 */
} mrobs_ekf_config_t;

/* EKF state, owned by the caller. Treat as opaque. */
typedef struct mrobs_ekf {
    mrobs_ekf_config_t cfg; /* validated copy */
    uint32_t ready;         /* 1 after a successful init */
    float x[MROBS_EKF_N];
    float P[10]; /* covariance, upper triangle: P00 P01 P02 P03 P11 P12 P13 P22 P23 P33
                    (row/column 3 stays 0 with n_states == 3) */
    float i_A;
    float u_hold_A;
    float am_prev_mps2;
    uint32_t have_prev;
    uint32_t invalid;
    uint32_t samples_since_init;
    mrobs_health_t health;
} mrobs_ekf_t;

typedef struct mrobs_ekf_output {
    float v_rel_mps;           /* estimated relative velocity [m/s] (= x[MROBS_X_V]) */
    float x[MROBS_EKF_N];      /* x1 [m], v [m/s], z [m], b [m/s^2] (0 with 3 states) */
    float current_A;           /* modelled coil current [A] */
    float gain[MROBS_EKF_N];   /* Kalman gain of this step [state unit per m/s^2]; 0 if no update */
    float p_diag[MROBS_EKF_N]; /* posterior variances P_ii [state unit^2] */
    float innovation_mps2;     /* a_s - y(x-) [m/s^2]; 0 if not updated */
    uint32_t status;           /* MROBS_STATUS_* */
    uint32_t flags;            /* MROBS_F_* (PREMISE_CLAMPED never set) */
    uint32_t samples_since_init;
} mrobs_ekf_output_t;

/* Fill cfg from a gain table (the model the core uses; the table is checked with
 * mrobs_table_check first) and the sensor noise RMS [m/s^2] per sample of each accelerometer.
 * n_states = 3 (set 4 afterwards for the bias state); q_z_m, q_b_mps2, p0_sd and the clamps get
 * the documented defaults (README.md). Returns MROBS_OK, the table's
 * MROBS_ERR_* code, MROBS_ERR_NULL, or MROBS_ERR_RANGE for a noise that is not finite and > 0
 * (sprung) / >= 0 (unsprung). cfg is fully written (zeros) on error. */
int32_t mrobs_ekf_config_from_table(mrobs_ekf_config_t *cfg, const mrobs_gain_table_t *table,
                                    float noise_sprung_mps2, float noise_unsprung_mps2);

/* Validate cfg (ranges as the core validates a table, see baselines.c) and initialise ekf with a
 * copy of it. Returns MROBS_OK, MROBS_ERR_NULL, MROBS_ERR_NONFINITE or MROBS_ERR_RANGE; on error
 * ekf is unusable and its step reports MROBS_STATUS_INVALID with zero outputs. */
int32_t mrobs_ekf_init(mrobs_ekf_t *ekf, const mrobs_ekf_config_t *cfg);

/* One sample (call once per cfg.Ts_s). Writes *out if out != NULL; returns the status.
 * NULL ekf/in or an uninitialised ekf -> MROBS_STATUS_INVALID with zero outputs. */
uint32_t mrobs_ekf_step(mrobs_ekf_t *ekf, const mrobs_input_t *in, mrobs_ekf_output_t *out);

/* ---- HPF ------------------------------------------------------------------------------------ */

typedef struct mrobs_hpf_config {
    float Ts_s;                     /* step [s], (1e-5, 0.1] */
    float f_block_Hz;               /* DC-blocker corner [Hz], (0, 0.25 / Ts) */
    float f_leak_Hz;                /* leaky-integrator corner [Hz], (0, 0.25 / Ts) */
    float accel_limit_mps2;         /* |a| above this is rejected, (0, 1e4] */
    uint32_t invalid_after_samples; /* [1, 1e6] */
} mrobs_hpf_config_t;

typedef struct mrobs_hpf {
    uint32_t ready;
    float Ts_s;
    float lam_b, g_b; /* DC blocker: y_k = lam_b y_{k-1} + g_b (a_k - a_{k-1}) */
    float lam_c, g_c; /* leaky integrator: v_k = lam_c v_{k-1} + g_c (y_k + y_{k-1}) */
    float accel_limit_mps2;
    uint32_t invalid_after_samples;
    float a_prev_mps2; /* last trusted relative acceleration */
    float y_prev_mps2; /* last DC-blocked acceleration */
    float v_mps;
    uint32_t have_prev;
    uint32_t invalid;
    uint32_t samples_since_init;
    mrobs_health_t health;
} mrobs_hpf_t;

typedef struct mrobs_hpf_output {
    float v_rel_mps; /* estimated relative velocity [m/s] */
    uint32_t status; /* MROBS_STATUS_* */
    uint32_t flags;  /* MROBS_F_REJ_SPRUNG / _UNSPRUNG / NUMERIC_FAULT / REINIT */
    uint32_t samples_since_init;
} mrobs_hpf_output_t;

/* Documented default corners (README.md, "HPF corner frequencies"). */
#define MROBS_HPF_DEFAULT_F_BLOCK_HZ 0.05f
#define MROBS_HPF_DEFAULT_F_LEAK_HZ 0.1f

/* Defaults with Ts, accel limit and invalid_after_samples taken from a gain table (checked with
 * mrobs_table_check). Returns MROBS_OK or the table's MROBS_ERR_*; cfg zeroed on error. */
int32_t mrobs_hpf_config_from_table(mrobs_hpf_config_t *cfg, const mrobs_gain_table_t *table);

/* Validate cfg and initialise. Returns MROBS_OK, MROBS_ERR_NULL, MROBS_ERR_NONFINITE or
 * MROBS_ERR_RANGE; on error hpf is unusable (step reports INVALID). */
int32_t mrobs_hpf_init(mrobs_hpf_t *hpf, const mrobs_hpf_config_t *cfg);

/* One sample. The current fields of *in are ignored (the HPF has no model): only the two
 * accelerations count as required inputs. The first accepted sample after (re)init primes the
 * DC blocker (a_{-1} = a_0), so a constant bias present from the start produces no transient. */
uint32_t mrobs_hpf_step(mrobs_hpf_t *hpf, const mrobs_input_t *in, mrobs_hpf_output_t *out);

#ifdef __cplusplus
}
#endif

#endif /* MROBS_BASELINES_H */
