/*
 * mrobs observer core — public API.
 *
 * The Takagi-Sugeno observer with unmeasured premise variables of Jeong et al. (KATECH), in the
 * form the gain table declares (gain_table.h: MROBS_FORM_DMVT_BLENDED, the per-step algorithm is
 * written out there). One call of mrobs_observer_step() per sample at the table's fixed step Ts_s.
 *
 * Properties every function keeps:
 *   - caller-owned state (mrobs_observer_t), no heap, no recursion, no file-scope mutable state,
 *     bounded loops, float arithmetic only, no libm calls (fabsf is the compiler builtin:
 *     vabs.f32 on the Cortex-M4F, andps on x86-64; `arm.core.undefined_symbols` checks `nm`);
 *   - a gain table is validated before use (schema, form, dimensions, CRC-32, finite entries,
 *     ranges); an observer whose init failed never runs: its step reports MROBS_STATUS_INVALID
 *     with zero outputs;
 *   - no output is ever NaN or Inf, for any input bit pattern (inputs are checked, states and
 *     premises are clamped, and a non-finite intermediate resets the state and is counted).
 */
#ifndef MROBS_OBSERVER_H
#define MROBS_OBSERVER_H

#include <stdint.h>

#include "mrobs/gain_table.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- error codes of mrobs_table_check() / mrobs_observer_init() ---------------------------- */
#define MROBS_OK 0
#define MROBS_ERR_NULL (-1)       /* a pointer argument is NULL */
#define MROBS_ERR_SCHEMA (-2)     /* schema_version != MROBS_GAIN_SCHEMA_VERSION */
#define MROBS_ERR_FORM (-3)       /* form not implemented by this core */
#define MROBS_ERR_DIMENSIONS (-4) /* n_states not 3 or 4, or n_vertices != MROBS_N_VERTICES */
#define MROBS_ERR_CRC (-5)        /* crc32 does not match the bytes before it */
#define MROBS_ERR_NONFINITE (-6)  /* a float entry is NaN or Inf */
#define MROBS_ERR_RANGE (-7)      /* an entry is outside its sane range (see observer.c) */

/* ---- per-sample validity flags (mrobs_input_t.valid_flags), set by the caller -------------- */
#define MROBS_IN_SPRUNG_OK ((uint32_t)1u << 0)   /* accel_sprung_mps2 is a fresh, healthy sensor value */
#define MROBS_IN_UNSPRUNG_OK ((uint32_t)1u << 1) /* accel_unsprung_mps2 likewise */
#define MROBS_IN_CMD_OK ((uint32_t)1u << 2)      /* current_cmd_A likewise */
#define MROBS_IN_MEAS_OK ((uint32_t)1u << 3)     /* current_meas_A is present and healthy (optional) */
#define MROBS_IN_REQUIRED (MROBS_IN_SPRUNG_OK | MROBS_IN_UNSPRUNG_OK | MROBS_IN_CMD_OK)

/* ---- status ---------------------------------------------------------------------------------- */
/* VALID: every required input of this sample was accepted and the warm-up is over.
 * DEGRADED: some input was rejected (prediction with what is trusted), or the estimate is still
 *   converging after (re)initialisation (MROBS_F_WARMUP).
 * INVALID: no usable estimate (not initialised, bad table, table.invalid_after_samples
 *   consecutive samples with accel_unsprung or the command rejected, or
 *   table.sprung_fill_max_samples consecutive samples with any required input rejected: a gap of
 *   accel_sprung alone runs on the model fill that long, gain_table.h "Outage limits");
 *   outputs are 0. */
#define MROBS_STATUS_VALID 0u
#define MROBS_STATUS_DEGRADED 1u
#define MROBS_STATUS_INVALID 2u

/* ---- per-step event flags (mrobs_output_t.flags) --------------------------------------------- */
/* (uint32_t) casts: MISRA C 2012 rule 12.2 measures a shift against the essential type of 1u. */
#define MROBS_F_REJ_SPRUNG ((uint32_t)1u << 0)      /* accel_sprung rejected (flag, NaN/Inf, |a| > limit) */
#define MROBS_F_REJ_UNSPRUNG ((uint32_t)1u << 1)    /* accel_unsprung rejected */
#define MROBS_F_REJ_CMD ((uint32_t)1u << 2)         /* current command rejected (flag off, NaN/Inf): held */
#define MROBS_F_REJ_MEAS ((uint32_t)1u << 3)        /* measured current flagged OK but NaN/Inf/implausible */
#define MROBS_F_CMD_CLAMPED ((uint32_t)1u << 4)     /* finite command outside [0, current_max_A], clamped */
#define MROBS_F_PREMISE_CLAMPED ((uint32_t)1u << 5) /* a premise hit its sector bound */
#define MROBS_F_STATE_CLAMPED ((uint32_t)1u << 6)   /* a state hit its physical bound */
#define MROBS_F_NUMERIC_FAULT ((uint32_t)1u << 7)   /* non-finite intermediate: state reset (not expected) */
#define MROBS_F_REINIT ((uint32_t)1u << 8)          /* state (re)initialised on this sample */
#define MROBS_F_WARMUP ((uint32_t)1u << 9)          /* within the warm-up after (re)init: DEGRADED */
#define MROBS_F_BIAS_HELD ((uint32_t)1u << 10)      /* bias state held after an outage re-init (see below) */
#define MROBS_F_ACQUIRING ((uint32_t)1u << 11)      /* Kalman acquisition gain used (see below) */
#define MROBS_F_GAP_SETTLING ((uint32_t)1u << 12)   /* error left by an input gap above the bar (see below) */
#define MROBS_F_BIAS_ESTIMATED                                                                               \
    ((uint32_t)1u << 13) /* start-up bias estimate applied on this sample (see below) */

/* Warm-up after init and after every re-initialisation: the estimate starts from x = 0 and is
 * reported DEGRADED for max(round(MROBS_WARMUP_S / Ts), table acq_samples) samples, i.e. at least
 * as long as the table's acquisition phase (gain_table.h step 4). Measured with the schema-1
 * default gains (CRC 0x7C18B34D) on the golden 2 Hz / 1 A trace after a 100 ms accelerometer
 * dropout, RMS error of v against the time since the re-init: 97 mm/s at 0-0.2 s, 37 mm/s at
 * 0.2-0.5 s, 5.1 mm/s at 0.5-1 s, 4.0 mm/s at 1-2 s (2.1 % of RMS v), 0.55 mm/s after 2 s. */
#define MROBS_WARMUP_S 2.0f

/* Restart after an outage: the re-initialisation when data returns after INVALID starts again
 * from x = 0 but keeps the bias state b (a sensor property: an outage does not change it) and
 * holds it, i.e. skips b's correction, for MROBS_RESTART_HOLD_S; the warm-up then lasts
 * max(its usual length, MROBS_RESTART_HOLD_S) (tables with the bias state; a 3-state table has
 * no b, and its re-initialisation is as after init). Only for an outage of a running estimate: an
 * INVALID reached before any sample with all required inputs accepted since init (the wait for
 * the first frames after power-up) ends like an init, b = 0 and no hold. Why: the car is moving, so x = 0 is
 * off by the car's motion (0.1-0.2 m/s), and an updated b absorbs part of that pull-in transient and gives it
 * back at its own ~0.1 /s rate: without the hold b reached 0.02 m/s^2 with no sensor bias and left
 * 11-19 mm/s of error 12 s later; with b held for 2, 3 and 5 s the largest error after the hold
 * was 21-38, 8-16 and 1.7-2.9 mm/s (tools/synth/README.md, "Restart in the middle of a drive",
 * gains/default, paper 2 Hz run, four start phases). The hold is certified: with b's gain 0 the
 * error dynamics are block-triangular and synth certifies the (x1, v, z) block of the steady
 * gains (design.json bias_hold, tools/synth). Init and a numeric-fault reset start with b = 0 and
 * no hold: a power-up is normally at rest, where b must learn the sensor bias at once; a reset in
 * the middle of a drive can start like an outage with mrobs_observer_warm_start(). An INVALID that
 * interrupts a hold (before its first clean sample too) keeps b and the hold for the return. */
#define MROBS_RESTART_HOLD_S 5.0f

/* Kalman acquisition after every (re)initialisation (init, outage restart, warm start, numeric
 * reset): for the first round(MROBS_ACQ_S / Ts) samples step 4's gain is not the table's but the
 * Kalman gain of the same step linearised at the estimate (gain_table.h, "Kalman acquisition"),
 * for x1, v and z; b is not corrected then (it stays at its start value: 0, or the bias kept by
 * an outage restart or a warm start). After that the table's gains run on (the certified T-S
 * observer: its certificate holds from any bounded state, and the acquisition ends in one).
 * Why: x = 0 is off by the car's motion (0.1-0.2 m/s) after an outage or a reset while driving,
 * and the steady T-S gains, tuned for noise and bias rejection, take 2-4 s to pull that in
 * (97 mm/s RMS error 0-0.2 s after a re-init, 5 mm/s at 0.5-1 s); a Kalman gain started from
 * a wide covariance weights the first samples by what they can tell, and on the bouc-wen plant
 * brings the error below 1 mm/s within 0.06-0.28 s of a start in motion, depending on the phase
 * of the motion (tools/synth/README.md, "Kalman acquisition"). Tuning (why these values: same
 * file): sensor noise MROBS_ACQ_NOISE_MPS2 per accelerometer (the worst case), initial
 * standard deviations MROBS_ACQ_P0_X1_M, MROBS_ACQ_P0_V_MPS (the relative velocity of a car in
 * motion reaches 0.3 m/s; a prior narrower than the true offset slowed the start) and half the
 * table's z bound, a random walk of z of z_max sqrt(Ts) per step. Cost: a few hundred extra
 * instructions per step during the acquisition only. */
#define MROBS_ACQ_S 0.4f
#define MROBS_ACQ_NOISE_MPS2 0.03f
#define MROBS_ACQ_P0_X1_M 0.01f
#define MROBS_ACQ_P0_V_MPS 0.3f

/* Settling after a gap (an uncertainty report; the estimate and the status are unchanged). While
 * an accelerometer sample is rejected the core predicts on its fills (gain_table.h, "Gap fill"),
 * and when the samples are back, VALID again, the error those fills left decays only at the rate
 * of the gains: on rough roads a 5-20 ms gap leaves tens of mm/s for seconds (tools/mrobs
 * outage-study --after-blackout). The core tracks the covariance of that gap-induced error of
 * (x1, v, z) from the first rejected sample on and reports its velocity standard deviation in
 * mrobs_output_t.gap_error_sd_mps, with MROBS_F_GAP_SETTLING while it exceeds
 * MROBS_GAP_SETTLED_V_MPS, so that a consumer can weigh a VALID estimate after a gap (the status
 * stays a statement about the inputs: how long a controller may go without a VALID velocity after
 * a 5 ms gap is a product decision, tools/faults/README.md). The model:
 *   - P = 0 at the gap's start; P- = F P F' + var Gw Gw' through each step (F, Gw: the step's
 *     Jacobian and input direction, as in the Kalman acquisition, b constant), with, at the m-th
 *     consecutive rejected sample of a channel, var = m^2 (q - 2 sn^2) for the fill signal's random
 *     walk (q: exponentially weighted mean square, time constant MROBS_GAP_Q_TAU_S, of the
 *     increments of accel_unsprung, or of the sprung residual of "Gap fill", over trusted samples;
 *     q - 2 sn^2 removes the white noise's share, never below 0; sum m^2 = the integrated walk's
 *     variance) plus (2m - 1) sn^2 for the held sample's own noise (sum = n^2 sn^2),
 *     sn = MROBS_ACQ_NOISE_MPS2;
 *   - at the unsprung gap closure the unsprung part is halved: the bridge of the line to the
 *     closing sample leaves 1/2 of the held sample's noise variance and (n + 2)/(2 (2n + 1)) <= 1/2
 *     of the walk's (observer.c, gap_close_unsprung; conservative for a long gap's walk); before
 *     that, if the gap's own end-to-end change d (closing sample - held sample) implies a larger
 *     walk, q_gap = (d^2 - 2 sn^2) / (n + 1) > q - 2 sn^2, the unsprung part is scaled by
 *     (q_gap W + N) / ((q - 2 sn^2) W + N), W = n (n + 1) (2n + 1) / 6, N = n^2 sn^2 (the input sums
 *     above): a smooth signal that kinks over the gap (the damper force at a velocity reversal)
 *     shows in d, not in its 1 ms increments; d cannot tell a kink from a ramp, which the line
 *     removes exactly, so this errs on the safe side (tools/faults/README.md, "Calibration");
 *   - P+ = (I - K H) P- (I - K H)' with the gain K of x1, v, z the step applied (blended table
 *     gain or Kalman acquisition gain; the measurement noise belongs to the steady error);
 *   - the tracking ends (P = 0, gap_error_sd_mps = 0) at the first step with both accelerations
 *     trusted and sqrt(P_vv) <= MROBS_GAP_SETTLED_V_MPS, or MROBS_GAP_SETTLE_MAX_S after the last
 *     rejected sample; an INVALID outage or any re-initialisation ends it too.
 * Cost: two 3x3 covariance updates per step while tracking, none otherwise. */
#define MROBS_GAP_Q_TAU_S 0.1f
#define MROBS_GAP_SETTLED_V_MPS 2.0e-3f
#define MROBS_GAP_SETTLE_MAX_S 10.0f
/* Longest unsprung gap whose fill gets the slope correction (gain_table.h, "Gap slopes") [samples]:
 * beyond it the slopes at the ends say nothing about the middle; also keeps n^4 small. */
#define MROBS_GAP_SLOPE_MAX_SAMPLES 64u

/* Start-up bias estimate (tables with the bias state; after init and after a reset that starts
 * with b = 0, never after an outage restart or a warm start, whose b is kept). A bias present from
 * power-up is learnt by the certified gains only at their ~0.1 /s rate (harsh sensor set of the
 * benchmark: 27-33 % NRMSE on the perfect model, tools/synth/README.md "Known limit (harsh sensor
 * set)"). Over the first MROBS_BIAS_LS_S the core runs, beside the estimate, the sensitivity
 * S = d x / d b0 of its state to its initial bias estimate, through the same linearised step as the
 * Kalman acquisition and with the gain each step applied (S- = F S with S-_v -= Ts S_b, S = S- - K phi,
 * phi = H S-), and fits the bias error to the sprung innovations by least squares over the clean
 * samples (all required inputs accepted): d = sum(phi r) / sum(phi^2), as if the run had started
 * from b0 + d. The fit is applied, x += S d (then clamped to the state bounds), only when it is
 * significant: |d| > MROBS_BIAS_LS_T sd(d), sd(d) the cluster-robust standard error over
 * MROBS_BIAS_LS_BLOCKS consecutive blocks of the window (the score of each block, sum over it of
 * phi (r - phi d), taken as independent between blocks and not within: model error and road
 * response are correlated over milliseconds, a white-noise standard error would call them
 * significant), with at least half of the window's samples clean. MROBS_BIAS_LS_T = 4.78 is the
 * two-sided 0.1 % point of Student's t with MROBS_BIAS_LS_BLOCKS - 1 = 9 degrees of freedom. The
 * sample where it is applied carries MROBS_F_BIAS_ESTIMATED (inside the warm-up, so DEGRADED);
 * mrobs_observer_set_bias_estimate() turns it off (the plain T-S observer) or changes the window.
 * The fit reads as a bias whatever start error the Kalman acquisition has not removed: with the
 * acquisition off (mrobs_observer_set_acquisition(obs, 0)), a start in motion leaves one (a 0.3 m/s
 * error after a start at 3 s into the 2 Hz run, tools/synth tests), so turn both off together.
 * The certificate is not touched: the correction is one bounded change of the state inside the
 * warm-up, after which the certified gains run on from it. Cost: about 60 instructions per step
 * during the window, none after. Known limit, a start at rest (the car still, flat road): the
 * estimate's own response to the bias then crosses the Bouc-Wen pre-yield/yield transition, which
 * the linearised S does not follow, and d comes out high: 0.0108 / 0.0727 / 0.120 / 0.215 m/s^2 for
 * a true 0.01 / 0.05 / 0.1 / 0.2 (gains/default, noise-free, `mrobs-sim bump` with the bias on
 * the unsprung channel through --params, `mrobs-bench-run --estimator ts`, its stderr line). A
 * second look after the correction (tried in the synth's float64 mirror, 2026-12-25) does not
 * converge: 0.121, then -0.039 (0.5 s looks: 0.177, then -0.153). At rest the bias is simply the
 * mean of a_s - a_u, which needs a standstill signal this core does not have; a bias stored from
 * the previous drive (mrobs_observer_warm_start) needs none (tools/mrobs warm-start-study). */
#define MROBS_BIAS_LS_S 1.0f
#define MROBS_BIAS_LS_BLOCKS 10u
#define MROBS_BIAS_LS_T 4.78f

/* One sample of input. Accelerations: vertical, gravity removed, positive up, [m/s^2]; a value is
 * accepted only with its flag set, finite, and |a| <= table.accel_limit_mps2. current_cmd_A: the
 * damper driver's command [A] IN EFFECT OVER THE SAMPLE INTERVAL THAT ENDS AT THIS SAMPLE, i.e. the
 * last command sent before these accelerations were sampled (what an ECU has when it runs the
 * observer before its controller). A log whose row k holds the command issued at t_k (held over
 * [t_k, t_k+1): host_sim CSVs, typical ECU logs) is passed shifted by one row (tools/replay does
 * it); passing the command issued at t_k itself makes the modelled current lead the damper by one
 * sample (a 6 mm/s error spike after a 1 A step on the golden 2 Hz trace, 1.4 mm/s when aligned).
 * NaN/Inf or flag off -> rejected and the last accepted command held;
 * finite values outside [0, current_max_A] are clamped (MROBS_F_CMD_CLAMPED). current_meas_A:
 * optional measured coil current [A], used only with MROBS_IN_MEAS_OK; accepted when finite and
 * within [-0.5, 1.5] * current_max_A (beyond that it is a sensor fault, not a driver overshoot),
 * then clamped to [0, current_max_A]; otherwise rejected and the driver-lag model is used. */
typedef struct mrobs_input {
    float accel_sprung_mps2;
    float accel_unsprung_mps2;
    float current_cmd_A;
    float current_meas_A;
    uint32_t valid_flags; /* MROBS_IN_* */
} mrobs_input_t;

/* Health counters. Every counter saturates at UINT32_MAX (never wraps). */
typedef struct mrobs_health {
    uint32_t samples;                           /* steps run since init */
    uint32_t rejected_sprung;                   /* samples with accel_sprung rejected */
    uint32_t rejected_unsprung;                 /* samples with accel_unsprung rejected */
    uint32_t rejected_cmd;                      /* samples with the current command rejected */
    uint32_t rejected_meas;                     /* samples with a flagged measured current rejected */
    uint32_t cmd_clamped;                       /* samples with the command clamped to its range */
    uint32_t premise_clamped;                   /* samples with a premise clamped to its sector */
    uint32_t state_clamped;                     /* samples with a state clamped to its bound */
    uint32_t numeric_faults;                    /* non-finite intermediates (state reset) */
    uint32_t degraded_samples;                  /* samples reported DEGRADED */
    uint32_t invalid_samples;                   /* samples reported INVALID */
    uint32_t reinits;                           /* re-initialisations after INVALID */
    uint32_t consecutive_rejected;              /* current run of samples with a required input rejected */
    uint32_t consecutive_rejected_unsprung_cmd; /* current run of samples with accel_unsprung or
                                                   the command rejected (the sprung fill cannot
                                                   bridge those) */
} mrobs_health_t;

/* Outputs of one step. All values finite. While INVALID: v_rel_mps and x are 0. */
typedef struct mrobs_output {
    float v_rel_mps;                 /* estimated dz_s/dt - dz_u/dt [m/s] (= x[MROBS_X_V]) */
    float x[MROBS_MAX_STATES];       /* x1 [m], v [m/s], z [m], b [m/s^2] (b = 0 if 3 states) */
    float current_A;                 /* modelled (or measured) coil current i_k [A] */
    float premise[MROBS_N_PREMISES]; /* clamped premises: i [A], J1 [-], J2 [1/s] */
    float h[MROBS_N_VERTICES];       /* rule memberships, each in [0, 1], sum 1 */
    float innovation_mps2;           /* r = accel_sprung - y(x-) [m/s^2]; 0 if not updated */
    float gap_error_sd_mps;          /* predicted standard deviation of the velocity error the last
                                        input gap left [m/s], >= 0; 0 when none is tracked
                                        ("Settling after a gap") */
    uint32_t status;                 /* MROBS_STATUS_* */
    uint32_t flags;                  /* MROBS_F_* events of this step */
    uint32_t samples_since_init;     /* steps since the last (re)initialisation, saturating;
                                        lets the application apply its own warm-up */
} mrobs_output_t;

/* The start-up bias estimate's window ("Start-up bias estimate"); zeroed at every (re)initialisation. */
typedef struct mrobs_bias_ls {
    float S[MROBS_MAX_STATES]; /* d x / d b0 of x1, v, z, b [s^2, s, s^2, 1] */
    float blk[2];              /* this block's A = sum(phi r) [m/s^2], B = sum(phi^2) [1] (phi = H S-) */
    float sum[5];              /* over the finished blocks: sum A, sum B, sum A^2, sum A B, sum B^2 */
    float delta_mps2;          /* the window's estimate d [m/s^2], applied or not (0: none yet) */
    float var_m2ps4;           /* its cluster-robust variance [(m/s^2)^2] (0: none yet) */
    uint32_t clean;            /* clean samples accumulated */
    uint32_t active;           /* 1 while the window runs */
    uint32_t applied;          /* 1 once d was applied */
} mrobs_bias_ls_t;

/* Observer state, owned by the caller (static or stack). Treat as opaque. */
typedef struct mrobs_observer {
    const mrobs_gain_table_t *table; /* validated table, NULL if init failed */
    float x[MROBS_MAX_STATES];       /* state estimate */
    float i_A;                       /* modelled coil current */
    float u_hold_A;                  /* last accepted (clamped) current command */
    float am_prev_mps2;              /* relative acceleration of the previous step (measured or gap fill) */
    float sprung_residual_hold_mps2; /* accel_sprung - model at the last trusted sprung sample */
    float unsprung_hold_mps2;        /* last trusted accel_unsprung */
    float half_Ts_s;                 /* Ts/2 */
    float k_total_N_per_m;           /* k_s + k0 */
    uint32_t have_prev;              /* am_prev_mps2 holds a sample since (re)init */
    uint32_t unsprung_hold_ok;       /* unsprung_hold_mps2 is a trusted sample since (re)init */
    uint32_t unsprung_gap_samples;   /* rejected unsprung samples since the last trusted one */
    uint32_t invalid;                /* 1 while in INVALID after consecutive rejections */
    uint32_t samples_since_init;
    uint32_t warmup_samples;         /* max(round(MROBS_WARMUP_S / Ts), table acq_samples) */
    uint32_t restart_hold_samples;   /* round(MROBS_RESTART_HOLD_S / Ts) */
    uint32_t warmup_now_samples;     /* this (re)initialisation's warm-up: warmup_samples, or
                                        max(warmup_samples, restart_hold_samples) after an outage */
    uint32_t bias_hold_samples;      /* b held while samples_since_init is below this (0: no hold) */
    uint32_t clean_since_init;       /* a sample with all required inputs accepted since (re)init */
    uint32_t hold_on_return;         /* the current INVALID interrupted a running estimate */
    uint32_t acq_kf_samples;         /* round(MROBS_ACQ_S / Ts): Kalman acquisition length */
    uint32_t acq_active;             /* 1 until the acquisition of this (re)initialisation ends early
                                        (a covariance overflow, only with extreme tables) */
    uint32_t gap_track;              /* 1 while the gap-induced error is tracked (settling after a gap) */
    uint32_t gap_settle_samples;     /* steps since the last rejected accelerometer sample while tracking */
    uint32_t gap_settle_max_samples; /* round(MROBS_GAP_SETTLE_MAX_S / Ts) */
    uint32_t sprung_gap_samples;     /* rejected sprung samples since the last trusted one */
    uint32_t sprung_res_ok;          /* sprung_residual_hold_mps2 is a trusted residual since (re)init */
    float q_unsprung_m2ps4;          /* mean square increment of accel_unsprung [(m/s^2)^2] */
    float q_sprung_m2ps4;            /* mean square increment of the sprung fill residual [(m/s^2)^2] */
    float q_alpha;                   /* Ts / MROBS_GAP_Q_TAU_S, in (0, 1] */
    float q2_unsprung_m2ps4;         /* mean square second difference of accel_unsprung [(m/s^2)^2] */
    float unsprung_prev_mps2[2];     /* the trusted accel_unsprung samples one and two before
                                        unsprung_hold_mps2, as far as unsprung_run says [m/s^2] */
    float slope_a0_mps2;             /* pending slope correction (gain_table.h "Gap slopes"):
                                        (n + 1) Ts (s0 - d / ((n + 1) Ts)) [m/s^2] */
    float slope_d_mps2;              /* ... the gap's end-to-end change d [m/s^2] */
    uint32_t slope_gap_samples;      /* ... its gap length n (0: none pending) */
    uint32_t unsprung_run;           /* consecutive trusted unsprung samples ending with the hold,
                                        saturating at 3 */
    float gap_Pu[6];                 /* gap-induced error covariance of (x1, v, z), upper triangle
                                        P00 P01 P02 P11 P12 P22 (units as acq_P): unsprung fill */
    float gap_Ps[6];                 /* the same: sprung fill */
    float acq_P[6];                  /* acquisition covariance of (x1, v, z), upper triangle
                                        P00 P01 P02 P11 P12 P22 [m^2, m^2/s, m^2, m^2/s^2, m^2/s, m^2] */
    float cov_cap[3];                /* caps of the x1, v, z variances of acq_P, gap_Pu, gap_Ps (100 x
                                        the acquisition's initial ones), from the table at init */
    uint32_t bias_ls_block_samples;  /* start-up bias estimate: samples per block (0: off) */
    mrobs_bias_ls_t bias_ls;         /* ... its window (observer.h, "Start-up bias estimate") */
    mrobs_health_t health;
} mrobs_observer_t;

/* CRC-32/ISO-HDLC (zlib.crc32) of len bytes. data may be NULL only when len == 0. */
uint32_t mrobs_crc32(const void *data, uint32_t len);

/* Validate a gain table. Returns MROBS_OK or the first failing MROBS_ERR_* in the order
 * NULL, SCHEMA, FORM, DIMENSIONS, CRC, NONFINITE, RANGE. If bad_offset_bytes is not NULL it
 * receives the byte offset (offsetof) of the offending field (0 for NULL/OK). */
int32_t mrobs_table_check(const mrobs_gain_table_t *table, uint32_t *bad_offset_bytes);

/* Initialise obs from table (kept by pointer: the table must outlive obs; tables are const data
 * in flash). Validates the table first; on error obs is left unusable (its step reports INVALID)
 * and the error code is returned. obs == NULL -> MROBS_ERR_NULL. */
int32_t mrobs_observer_init(mrobs_observer_t *obs, const mrobs_gain_table_t *table);

/* Run one sample (call once per table.Ts_s). Writes *out (if out != NULL) and returns its status.
 * obs == NULL, an uninitialised obs or in == NULL -> MROBS_STATUS_INVALID with zero outputs. */
uint32_t mrobs_observer_step(mrobs_observer_t *obs, const mrobs_input_t *in, mrobs_output_t *out);

/* Health counters since init (NULL if obs is NULL). */
const mrobs_health_t *mrobs_observer_health(const mrobs_observer_t *obs);

/* Re-run the table check on the table obs uses (e.g. a periodic flash-integrity diagnostic); on
 * failure obs becomes unusable like a failed init. Returns MROBS_OK or the MROBS_ERR_* code. */
int32_t mrobs_observer_recheck(mrobs_observer_t *obs);

/* Warm start after a reset in the middle of a drive (a watchdog or process restart), with the bias
 * estimate b [m/s^2] the caller kept from before it (retained RAM, or out.x[MROBS_X_B] of a
 * recent step stored by the application): call after a successful mrobs_observer_init and before
 * the first step. The observer then starts as after an outage ("Restart after an outage"): x1, v,
 * z = 0, b = bias_mps2 held for MROBS_RESTART_HOLD_S, warm-up max(MROBS_WARMUP_S, that).
 * Returns MROBS_OK, or leaves obs unchanged (a cold start) and returns MROBS_ERR_NULL (obs NULL
 * or not initialised) or MROBS_ERR_RANGE (no bias state in the table, a step already run, or
 * bias_mps2 not finite or outside the table's [state_min, state_max] of b). */
int32_t mrobs_observer_warm_start(mrobs_observer_t *obs, float bias_mps2);

/* Length of the Kalman acquisition (observer.h, "Kalman acquisition") [s], for this obs: call
 * after a successful mrobs_observer_init and before the first step (a warm start may come before
 * or after it). acq_s in [0, MROBS_WARMUP_S], rounded to whole samples; 0 turns the acquisition
 * off: the table's gains from the first sample on, the plain T-S observer (to check its step
 * against an analytic or an LMI reference, or to run it as the paper has it). Init sets
 * MROBS_ACQ_S. Returns MROBS_OK, or leaves obs unchanged and returns MROBS_ERR_NULL (obs NULL or
 * not initialised) or MROBS_ERR_RANGE (a step already run, acq_s not finite or out of range). */
int32_t mrobs_observer_set_acquisition(mrobs_observer_t *obs, float acq_s);

/* Start-up bias estimate (observer.h, "Start-up bias estimate") window [s] for this obs: call after
 * a successful mrobs_observer_init and before the first step. window_s in [0, MROBS_WARMUP_S],
 * rounded to whole blocks of MROBS_BIAS_LS_BLOCKS; 0 turns the estimate off (the plain T-S
 * observer, and what a reference without it compares against). Init sets MROBS_BIAS_LS_S.
 * Returns MROBS_OK, or leaves obs unchanged and returns MROBS_ERR_NULL (obs NULL or not
 * initialised) or MROBS_ERR_RANGE (a step already run, window_s not finite or out of range). */
int32_t mrobs_observer_set_bias_estimate(mrobs_observer_t *obs, float window_s);

/* Short constant name of an error code ("MROBS_ERR_CRC", ...; "unknown" otherwise). */
const char *mrobs_error_name(int32_t err);

#ifdef __cplusplus
}
#endif

#endif /* MROBS_OBSERVER_H */
