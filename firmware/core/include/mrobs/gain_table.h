/*
 * mrobs — gain table contract between `tools/mrobs synth` (writer) and the
 * firmware observer core (reader).
 *
 * The table is generated offline (gains/<name>/gains.c, never typed by hand)
 * and validated by mrobs_observer_init() before the observer runs on it.
 *
 * Observer forms MROBS_FORM_DMVT_BLENDED and _IMPLICIT_Z (schema 1)
 * ---------------------------------------------------------------
 * Reduced-order realization of the paper's quarter car (eqs. 1-7) without
 * absolute velocities (see shared notes, "Observability", gap 1):
 *   state    x = [x1, v, z, b]     x1 = z_s - z_u [m], v = dz_s/dt - dz_u/dt [m/s],
 *                                  z = Bouc-Wen hysteretic variable [m] (eq. 2, n = 2),
 *                                  b = bias of the measured relative accel [m/s^2]
 *                                  (present only when n_states == 4)
 *   input    a_rel = accel_sprung - accel_unsprung [m/s^2]   (measured)
 *   output   y = accel_sprung [m/s^2] = -((k_s + k0) x1 + c0(i) v + alpha(i) z) / m_s   (eq. 6 with eq. 1)
 *   current  i [A] from the command through the first-order driver lag (eq. 5),
 *            discretised exactly: i += current_lag * (u - i), current_lag = 1 - exp(-eta Ts).
 *
 * One step k (Ts_s), exactly as the core runs it and as synth linearises it:
 *   1. i_k   = i_{k-1} + current_lag (u_k - i_{k-1})         (u clamped to [0, current_max_A])
 *   2. a_k   = accel_sprung_k - accel_unsprung_k - b_{k-1}
 *      v-   = v_{k-1} + Ts (a_{k-1} + a_k) / 2              (trapezoid in the measured input)
 *      x1-  = x1_{k-1} + Ts (v_{k-1} + v-) / 2
 *      vm   = (v_{k-1} + v-) / 2
 *      z-   = form MROBS_FORM_DMVT_BLENDED (1): linearly implicit Euler of eq. 2,
 *               z_{k-1} + Ts g(vm, z_{k-1}) / (1 - Ts J2(vm, z_{k-1})),
 *             form MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z (2): implicit Euler of eq. 2 solved exactly,
 *               z- = z_{k-1} + Ts g(vm, z-): with s = sign(vm), tau = Ts |vm|, c = s z_{k-1} + tau A,
 *               K = gamma + beta if c >= 0 else beta - gamma (so K c >= 0),
 *               z- = s 2 c / (1 + sqrt(1 + 4 tau K c)), and z- = z_{k-1} when vm = 0
 *               (the one root of u + tau K(u) u^2 = c; its Jacobian d z-/d z = 1/(1 - Ts J2) is
 *               in (0, 1] for ANY stiffness and any gamma >= |beta|, which form 1's is not when
 *               gamma > beta),
 *             g(v,z) = A v - gamma |v| z|z| - beta v z^2
 *      b-   = b_{k-1}
 *   3. premises at the prediction, each clamped to [premise_min, premise_max]:
 *        p0 = i_k                                   [A]
 *        p1 = J1 = dg/dv = A - gamma sign(v) z|z| - beta z^2      [-]
 *        p2 = J2 = dg/dz = -2 gamma |v| |z| - 2 beta v z          [1/s]
 *      memberships w_lo(p) = (p_max - p) / (p_max - p_min), w_hi = 1 - w_lo;
 *      vertex j (0..7): bit0 selects p0 hi, bit1 p1 hi, bit2 p2 hi; h_j = product of the three.
 *   4. innovation r = accel_sprung_k - y(x-, i_k)
 *      x+ = x- + (sum_j h_j G[j]) r, then each state clamped to [state_min, state_max], where
 *      G = gain_acq for the first acq_samples steps after (re)initialisation (acquisition phase:
 *      gains synthesised for a fast bias/state pull-in from x = 0) and G = gain afterwards
 *      (steady phase). Each set has its own certificate (design.json); the one switch between
 *      them bounds the Lyapunov jump by the ratio of the two P matrices. The warm-up (DEGRADED)
 *      lasts at least as long as the acquisition phase.
 *
 * Clarifications (core, 2026-12-14; the core implements exactly these):
 *   - Step 2's a_{k-1} is the PREVIOUS sample's measured relative acceleration corrected with
 *     the CURRENT bias estimate: a_{k-1} = accel_sprung_{k-1} - accel_unsprung_{k-1} - b_{k-1}.
 *     So v- = v_{k-1} + Ts ((am_{k-1} + am_k) / 2 - b_{k-1}) with am = accel_sprung - accel_unsprung:
 *     the prediction is Markov in x (d v-/d b = -Ts, d x1-/d b = -Ts^2/2 for the linearisation).
 *     On the first sample after (re)initialisation am_{k-1} = am_k.
 *   - Step 1's u_k is the command in effect over (t_{k-1}, t_k] (zero-order hold: the last command
 *     sent before sample k), so i_k is exactly eq. 5's current at t_k. A command issued at t_k
 *     acts from sample k+1 on (see current_cmd_A in observer.h).
 *   - sign(0) = 0 in J1 (the subgradient midpoint; only reached with v exactly 0).
 *   - Validation requires gamma >= |beta| (the bounded/passive Bouc-Wen class, Ikhouane &
 *     Rodellar): then J2 <= 0 everywhere and the implicit-Euler denominator 1 - Ts J2 >= 1.
 *   - Initial (and re-initialised) state x = 0, i = 0; state_min <= 0 <= state_max is required.
 *     Exception (2026-12-21): the re-initialisation after an outage of a running estimate keeps
 *     b and skips its step-4 correction for MROBS_RESTART_HOLD_S (observer.h, "Restart after an
 *     outage"; with b's gain 0 the error dynamics are block-triangular, and synth certifies the
 *     (x1, v, z) block of the steady gains).
 *   - A valid measured current, when the caller supplies one, replaces step 1's model value:
 *     i_k = measured current clamped to [0, current_max_A] (the lag model continues from it).
 *   - While accel_sprung is rejected, step 4 is skipped (x+ = x-).
 *   - Gap fill (2026-12-20): am_k = as_k' - au_k' where, with y_prev_k = -((k_s + k0) x1_{k-1}
 *     + c0(i_k) v_{k-1} + alpha(i_k) z_{k-1}) / m_s (eq. 6 at the previous estimate):
 *     as_k' = accel_sprung_k if trusted, else y_prev_k + (accel_sprung_j - y_prev_j) with j the
 *     last trusted sprung sample since (re)initialisation (residual 0 if none);
 *     au_k' = accel_unsprung_k if trusted, else the last trusted one (0 if none). The sprung
 *     fill follows the model's dynamics over the gap (error = change of the model residual,
 *     not the change of the acceleration); the unsprung one is a zero-order hold (its force
 *     balance needs the unknown road).
 *   - Gap closure (2026-12-21): when accel_unsprung is trusted again after n >= 1 rejected samples
 *     that followed a trusted one h (since (re)initialisation), the held samples are replaced, in
 *     the state, by the linear interpolation between h and this sample a (d = a - h), before step 2:
 *       v_{k-1}  -= Ts d n^2 / (2 (n + 1))
 *       x1_{k-1} -= Ts^2 d (n (n + 1) (2 n + 1) / 3 - n^2) / (4 (n + 1))
 *       am_{k-1} -= d n / (n + 1)
 *     i.e. exactly what the trapezoids of step 2 would have integrated from the interpolated values
 *     (the corrections of step 4 made during the gap are kept). A road-driven unsprung
 *     acceleration is close to a random walk at 1 kHz, whose best estimate between two known
 *     samples is that straight line (Brownian bridge): the integrated hold error is halved in
 *     expectation, and removed for a signal that is linear over the gap.
 *   - Gap slopes (2026-12-21): the line above ignores the signal's slope at the gap's two ends.
 *     Two samples after the closure, if the two trusted samples before the held one and the two
 *     after the closing one are consecutive and n <= MROBS_GAP_SLOPE_MAX_SAMPLES, the line is
 *     replaced by the cubic Hermite interpolant with the central-difference slopes
 *     s0 = (h - h_{-2}) / (2 Ts) and s1 = (a_{+2} - a) / (2 Ts), weighted by w^2 lambda (w, lambda
 *     in [0, 1] below). With T = (n + 1) Ts, u_j = j / (n + 1), A0 = T s0 - d, B1 = T s1 - d, the
 *     fill changes by delta_j = h10(u_j) A0 + h11(u_j) B1 (h10 = u^3 - 2u^2 + u, h11 = u^3 - u^2:
 *     the Hermite basis; equal slopes d / T give the line), so, for the state two steps after the
 *     closure (every gap sample fully integrated by then):
 *       v_{k-1}  -= w^2 lambda Ts (S10 A0 + S11 B1)
 *       x1_{k-1} -= w^2 lambda Ts^2 ((n + 2) (S10 A0 + S11 B1) - (n + 1) (U10 A0 + U11 B1))
 *     with S = sum_j h(u_j), U = sum_j u_j h(u_j) in closed form (power sums of u_j).
 *     w is the share of the increments' energy that persists from one sample to the next: with
 *     e1 = q - 2 sn^2 (mean square increment less noise) and q_w = (q2 - 6 sn^2) / 2 >= 0 (q2: the
 *     mean square second difference, same time constant; a random walk has q2 = 2 q, a smooth
 *     signal only the noise's 6 sn^2), w = 1 - q_w / e1 clamped to [0, 1] (0 if e1 <= 0). A
 *     smooth road's accelerations get the curve (w = 1 on the paper roads, 0.7-1 with the harsh
 *     sensors), a rough road's, close to a random walk, keep the bridge (w = 0-0.16 on ISO B/C:
 *     the slopes of a walk do not predict its gap). Squared because w itself cost up to 12 % more
 *     error after 45-sample gaps on the Spencer plant's ISO B road, where w reaches 0.1-0.2; with
 *     w^2 every rough-road figure stays within 1 % (tools/faults/README.md, "Gap slopes").
 *     lambda shrinks the correction by the sensor noise in it: S11 = -S10, so the v correction is
 *     S10 (A0 - B1) = S10 (n + 1) D / 2 with D = (h - h_{-2}) - (a_{+2} - a), whose noise
 *     variance is 4 sn^2; lambda = 1 - 4 sn^2 / D^2 when D^2 > 4 sn^2, else 0 (the positive-part
 *     shrinkage of one noisy observation: corrections of the order of their own noise made
 *     single phases worse). A line is filled exactly (the correction is 0). The central
 *     differences are the slopes one sample inside the gap's ends, so a parabola's are f'' Ts
 *     off: with w^2 lambda = 1 its fill keeps -2 / (n + 1) of the line's error (an end-point
 *     formula exact for parabolas, (3h - 4h_{-1} + h_{-2}) / (2 Ts), has 3.6x the noise). The
 *     gap's error covariance is not reduced for it (conservative).
 *   - Outage limits (schema 3, 2026-12-21): the core goes INVALID (and re-initialises when data
 *     returns) after invalid_after_samples consecutive samples with accel_unsprung or the command
 *     rejected, or after sprung_fill_max_samples consecutive samples with any of the three
 *     rejected. A gap of accel_sprung alone runs on the model fill above, whose error grows far
 *     more slowly than the unsprung hold's, so its limit may be longer; equal limits give the
 *     schema-2 behaviour (one count over all three inputs).
 *   - Kalman acquisition (2026-12-21, core constants, not table fields: observer.h "Kalman
 *     acquisition"): for the first round(MROBS_ACQ_S / Ts) steps after every (re)initialisation,
 *     step 4 uses, instead of the blended table gain, the Kalman gain K of an extended Kalman
 *     filter on (x1, v, z) of step 2 with b constant, and b is not corrected:
 *       F = d(x1-, v-, z-)/d(x1, v, z) = [[1, Ts, 0], [0, 1, 0], [0, dz-/dvm, dz-/dz]]
 *         (form 1: differentiated through g and J2 at (vm, z); form 2: implicit function theorem,
 *         dz-/dz = 1/(1 - Ts J2), dz-/dvm = Ts J1/(1 - Ts J2), J1, J2 at (vm, z-)),
 *       P- = F P F' + 2 sn^2 G G' + z_max^2 Ts e_z e_z',  G = [Ts^2/2, Ts, dz-/dvm Ts/2],
 *       H = [-(k_s + k0), -c0(i_k), -alpha(i_k)] / m_s,  S = -sn^2 G/2 (the sprung sample is in the
 *         input and the output), Pxy = P- H' + S, Pyy = H Pxy + H S + sn^2, K = Pxy / Pyy,
 *       P+ = P- - K Pxy' (P = P- when accel_sprung is rejected), then variances clamped to
 *         [1e-24, 100 P0] and |P_ij| <= sqrt(P_ii P_jj);
 *     P0 = diag(MROBS_ACQ_P0_X1_M^2, MROBS_ACQ_P0_V_MPS^2, (z_max/2)^2), sn = MROBS_ACQ_NOISE_MPS2,
 *     z_max = max(state_max[z], -state_min[z]). It precedes the table's own acquisition phase
 *     (acq_samples, gain_acq), which counts from the same (re)initialisation. The certificate of
 *     the steady gains holds from any bounded state; the acquisition ends in one (states clamped).
 *
 * Byte layout: every field is 32 bits (uint32_t or IEEE-754 binary32), no padding; the uint32_t
 * fields come first, every field from Ts_s up to crc32 is a binary32;
 * little-endian targets only (x86-64 host, Cortex-M4F). crc32 is CRC-32/ISO-HDLC
 * (zlib.crc32: reflected poly 0xEDB88320, init and xorout 0xFFFFFFFF) over all
 * bytes of the struct that precede the crc32 field.
 */
#ifndef MROBS_GAIN_TABLE_H
#define MROBS_GAIN_TABLE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MROBS_GAIN_SCHEMA_VERSION                                                                            \
    3u                      /* 2: acquisition-phase gains (acq_samples, gain_acq);                           \
                               3: sprung_fill_max_samples */
#define MROBS_MAX_STATES 4u /* x1, v, z, b */
#define MROBS_N_PREMISES 3u /* current_A, J1, J2 */
#define MROBS_N_VERTICES 8u /* 2^MROBS_N_PREMISES */

/* Observer forms (they differ only in step 2's z update). The core refuses any other form. */
#define MROBS_FORM_DMVT_BLENDED 1u            /* linearly implicit Euler z step */
#define MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z 2u /* exact implicit Euler z step (one sqrtf) */

/* State indices into state_min/state_max/gain rows and the core's estimate. */
#define MROBS_X_X1 0u /* z_s - z_u [m] */
#define MROBS_X_V 1u  /* relative velocity [m/s] */
#define MROBS_X_Z 2u  /* Bouc-Wen z [m] */
#define MROBS_X_B 3u  /* relative-accel bias [m/s^2] */

/* Premise indices into premise_min/premise_max. */
#define MROBS_P_CURRENT 0u /* [A] */
#define MROBS_P_J1 1u      /* dg/dv [-] */
#define MROBS_P_J2 2u      /* dg/dz [1/s] */

typedef struct mrobs_gain_table {
    uint32_t schema_version;          /* == MROBS_GAIN_SCHEMA_VERSION */
    uint32_t form;                    /* MROBS_FORM_* */
    uint32_t n_states;                /* 3 (x1, v, z) or 4 (+ b) */
    uint32_t n_vertices;              /* == MROBS_N_VERTICES */
    uint32_t invalid_after_samples;   /* consecutive samples with accel_unsprung or the command
                                         rejected before status INVALID */
    uint32_t acq_samples;             /* samples after (re)initialisation that use gain_acq (0: none) */
    uint32_t sprung_fill_max_samples; /* consecutive samples with any required input rejected before
                                         status INVALID: a gap of accel_sprung alone is bridged by
                                         the model fill (step 2) this long; in
                                         [invalid_after_samples, 1e6] */
    float Ts_s;                       /* observer step [s] (0.001) */
    float m_s_kg;                     /* quarter-car sprung mass [kg] */
    float k_s_N_per_m;                /* suspension spring [N/m] */
    float c0a_Ns_per_m;               /* eq. 4 */
    float c0b_Ns_per_mA;              /* eq. 4, per ampere */
    float k0_N_per_m;                 /* eq. 1 */
    float alpha_a_N_per_m;            /* eq. 3 */
    float alpha_b_N_per_mA;           /* eq. 3, per ampere */
    float A;                          /* eq. 2 [-] */
    float beta_per_m2;                /* eq. 2, n = 2 [1/m^2] */
    float gamma_per_m2;               /* eq. 2, n = 2 [1/m^2] */
    float current_lag;                /* 1 - exp(-eta Ts) [-], eq. 5 discretised */
    float current_max_A;              /* command/measured current range [0, max] */
    float accel_limit_mps2;           /* |accel| above this is rejected as out of sensor range */
    float premise_min[MROBS_N_PREMISES];
    float premise_max[MROBS_N_PREMISES];
    float state_min[MROBS_MAX_STATES]; /* physical/sector clamps; unused rows 0 */
    float state_max[MROBS_MAX_STATES];
    float gain[MROBS_N_VERTICES][MROBS_MAX_STATES];     /* K_j [state unit per m/s^2]; unused cols 0 */
    float gain_acq[MROBS_N_VERTICES][MROBS_MAX_STATES]; /* acquisition-phase K_j, same layout;
                                                            all 0 when acq_samples == 0 */
    uint32_t crc32;
} mrobs_gain_table_t;

#ifdef __cplusplus
}
#endif

#endif /* MROBS_GAIN_TABLE_H */
