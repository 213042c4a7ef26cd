/*
 * libFuzzer target `observer_step`: mrobs_observer_step() fed arbitrary float bit patterns.
 *
 * Input: byte 0 selects the table (gains/default, gains/robust, or a corrupted copy of the default
 * that init must refuse), then records, each a tag byte and either
 *   - raw (tag bit 0 = 0): 4 x 32-bit float bit patterns (accel_sprung, accel_unsprung,
 *     current_cmd, current_meas) + 32-bit valid_flags, exactly as they arrive in mrobs_input_t; or
 *   - scaled (tag bit 0 = 1): 4 x int16 mapped to 1.25 x the physical ranges (so most samples are
 *     accepted and the estimator dynamics, clamps and premises are explored) + a flags byte;
 * run (1 + (tag >> 2)) times in a row (long runs pass the 2 s warm-up and the INVALID threshold),
 * tag bit 1 also makes one call with in == NULL first. The step has no dt input: Ts is fixed by
 * the table (gain_table.h).
 *
 * Contract checked on every step (observer.h), against an independent model of the documented
 * rules rather than the core's own code:
 *   - every float output finite; status in {VALID, DEGRADED, INVALID} and equal to the return;
 *   - rejection flags exactly as the input rules say (flag off / non-finite / |a| > limit;
 *     command non-finite; measured current outside [-0.5, 1.5] i_max), CMD_CLAMPED likewise;
 *   - the status exactly as documented: INVALID after invalid_after_samples consecutive samples
 *     with the unsprung accel or the command rejected, or sprung_fill_max_samples with any (schema 3),
 *     with a rejected required input, REINIT on the first clean one, WARMUP for round(2 s / Ts)
 *     samples after init and max(that, round(5 s / Ts)) after an outage re-init (observer.h,
 *     "Restart after an outage"), DEGRADED on any rejection or warm-up, VALID otherwise;
 *   - BIAS_HELD exactly on the updated samples (sprung accel accepted) within round(5 s / Ts) of
 *     an outage re-init (an INVALID after a sample with every required input accepted, or within a hold),
 *     and then x[B] unchanged from the step before;
 *   - ACQUIRING only within round(MROBS_ACQ_S / Ts) steps of a (re)initialisation (observer.h,
 *     "Kalman acquisition"; it may end earlier, on a covariance overflow with an extreme table),
 *     and then x[B] unchanged from the step before (b is not corrected while acquiring);
 *   - gap_error_sd_mps finite and >= 0; > 0 on every non-INVALID step with an accelerometer sample
 *     rejected, and only within round(MROBS_GAP_SETTLE_MAX_S / Ts) steps of such a step since the
 *     last (re)initialisation; GAP_SETTLING exactly when it exceeds MROBS_GAP_SETTLED_V_MPS
 *     (observer.h, "Settling after a gap"; up to the rounding of the core's square root);
 *   - never NUMERIC_FAULT with a validated table (observer.h: "never expected");
 *   - INVALID: all estimates 0; otherwise states inside [state_min, state_max], premises inside
 *     their sectors, memberships in [0, 1] summing to 1, v_rel == x[V], innovation 0 without the
 *     sprung accelerometer, current in [0, i_max];
 *   - health counters equal the counts of the flags seen;
 *   - a failed init or in == NULL: INVALID with all-zero outputs.
 */
#include <math.h>

#include "fuzz_common.h"
#include "mrobs/observer.h"
#include "mrobs_gains_default.h"
#include "mrobs_gains_robust.h"

#define STEPS_AFTER_WARMUP 1500u /* steps allowed per input beyond the warm-up */

typedef struct model {
    uint32_t steps, rej_sprung, rej_unsprung, rej_cmd, rej_meas, cmd_clamped, invalid_samples, reinits;
    uint32_t outage_restart; /* the current (re)initialisation is an outage re-init (bias held) */
    uint32_t clean;          /* a sample with every required input accepted since (re)init */
    uint32_t hold_on_return; /* the current INVALID interrupted a running estimate */
    float b_prev;            /* x[B] of the previous output */
    uint32_t gap_seen;       /* an accelerometer sample rejected since (re)init */
    uint32_t since_gap;      /* steps since the last rejected accelerometer sample */
    uint32_t degraded, consecutive, consecutive_uc, since_init, invalid;
} model_t;

static void require_all_zero(const mrobs_output_t *o, const char *why)
{
    FUZZ_REQUIRE(o->status == MROBS_STATUS_INVALID, "%s: status %u", why, (unsigned)o->status);
    FUZZ_REQUIRE(fuzz_bits_of_f32(o->v_rel_mps) == 0u, "%s: v %g", why, (double)o->v_rel_mps);
    for (unsigned s = 0; s < MROBS_MAX_STATES; ++s) {
        FUZZ_REQUIRE(fuzz_bits_of_f32(o->x[s]) == 0u, "%s: x[%u] %g", why, s, (double)o->x[s]);
    }
    for (unsigned j = 0; j < MROBS_N_VERTICES; ++j) {
        FUZZ_REQUIRE(fuzz_bits_of_f32(o->h[j]) == 0u, "%s: h[%u]", why, j);
    }
    for (unsigned j = 0; j < MROBS_N_PREMISES; ++j) {
        FUZZ_REQUIRE(fuzz_bits_of_f32(o->premise[j]) == 0u, "%s: premise[%u]", why, j);
    }
    FUZZ_REQUIRE(fuzz_bits_of_f32(o->innovation_mps2) == 0u, "%s: innovation", why);
    FUZZ_REQUIRE(fuzz_bits_of_f32(o->gap_error_sd_mps) == 0u, "%s: gap_error_sd", why);
}

static void require_finite_outputs(const mrobs_output_t *o)
{
    FUZZ_REQUIRE(fuzz_finite_f32(o->v_rel_mps), "v_rel %g", (double)o->v_rel_mps);
    FUZZ_REQUIRE(fuzz_finite_f32(o->current_A), "current %g", (double)o->current_A);
    FUZZ_REQUIRE(fuzz_finite_f32(o->innovation_mps2), "innovation %g", (double)o->innovation_mps2);
    FUZZ_REQUIRE(fuzz_finite_f32(o->gap_error_sd_mps) && o->gap_error_sd_mps >= 0.0f, "gap_error_sd %g",
                 (double)o->gap_error_sd_mps);
    for (unsigned s = 0; s < MROBS_MAX_STATES; ++s) {
        FUZZ_REQUIRE(fuzz_finite_f32(o->x[s]), "x[%u] %g", s, (double)o->x[s]);
    }
    for (unsigned j = 0; j < MROBS_N_PREMISES; ++j) {
        FUZZ_REQUIRE(fuzz_finite_f32(o->premise[j]), "premise[%u] %g", j, (double)o->premise[j]);
    }
    for (unsigned j = 0; j < MROBS_N_VERTICES; ++j) {
        FUZZ_REQUIRE(fuzz_finite_f32(o->h[j]), "h[%u] %g", j, (double)o->h[j]);
    }
}

/* One step and the complete contract check. */
static void step_and_check(mrobs_observer_t *obs, const mrobs_gain_table_t *t, model_t *m,
                           const mrobs_input_t *in)
{
    mrobs_output_t o;
    memset(&o, 0xA5, sizeof o); /* every field must be written */
    const uint32_t ret = mrobs_observer_step(obs, in, &o);
    FUZZ_REQUIRE(ret == o.status, "return %u, out.status %u", (unsigned)ret, (unsigned)o.status);
    FUZZ_REQUIRE(o.status <= MROBS_STATUS_INVALID, "status %u", (unsigned)o.status);
    require_finite_outputs(&o);

    /* ---- independent model of the documented input rules ---- */
    const double lim = (double)t->accel_limit_mps2;
    const double imax = (double)t->current_max_A;
    const uint32_t fl = in->valid_flags;
    const int as_ok = (fl & MROBS_IN_SPRUNG_OK) && isfinite(in->accel_sprung_mps2) &&
                      fabs((double)in->accel_sprung_mps2) <= lim;
    const int au_ok = (fl & MROBS_IN_UNSPRUNG_OK) && isfinite(in->accel_unsprung_mps2) &&
                      fabs((double)in->accel_unsprung_mps2) <= lim;
    const int cmd_ok = (fl & MROBS_IN_CMD_OK) && isfinite(in->current_cmd_A);
    const int meas_flag = (fl & MROBS_IN_MEAS_OK) != 0u;
    const int meas_ok = meas_flag && isfinite(in->current_meas_A) &&
                        (double)in->current_meas_A >= -0.5 * imax && (double)in->current_meas_A <= 1.5 * imax;
    const int cmd_clamped = cmd_ok && ((double)in->current_cmd_A < 0.0 || (double)in->current_cmd_A > imax);
    const int rejected = !as_ok || !au_ok || !cmd_ok;

    FUZZ_REQUIRE(((o.flags & MROBS_F_REJ_SPRUNG) != 0u) == !as_ok, "REJ_SPRUNG flags 0x%x as %a", o.flags,
                 (double)in->accel_sprung_mps2);
    FUZZ_REQUIRE(((o.flags & MROBS_F_REJ_UNSPRUNG) != 0u) == !au_ok, "REJ_UNSPRUNG flags 0x%x au %a", o.flags,
                 (double)in->accel_unsprung_mps2);
    FUZZ_REQUIRE(((o.flags & MROBS_F_REJ_CMD) != 0u) == !cmd_ok, "REJ_CMD flags 0x%x", o.flags);
    FUZZ_REQUIRE(((o.flags & MROBS_F_REJ_MEAS) != 0u) == (meas_flag && !meas_ok),
                 "REJ_MEAS flags 0x%x meas %a", o.flags, (double)in->current_meas_A);
    FUZZ_REQUIRE(((o.flags & MROBS_F_CMD_CLAMPED) != 0u) == cmd_clamped, "CMD_CLAMPED flags 0x%x cmd %a",
                 o.flags, (double)in->current_cmd_A);
    FUZZ_REQUIRE((o.flags & MROBS_F_NUMERIC_FAULT) == 0u, "NUMERIC_FAULT with a validated table (flags 0x%x)",
                 o.flags);

    /* ---- status state machine (observer.h, gain_table.h clarifications) ---- */
    m->steps++;
    m->rej_sprung += !as_ok;
    m->rej_unsprung += !au_ok;
    m->rej_cmd += !cmd_ok;
    m->rej_meas += (meas_flag && !meas_ok);
    m->cmd_clamped += cmd_clamped;
    m->consecutive = rejected ? m->consecutive + 1u : 0u;
    m->consecutive_uc = (!au_ok || !cmd_ok) ? m->consecutive_uc + 1u : 0u; /* schema 3 outage limits */
    uint32_t want;
    int reinit = 0;
    if (m->invalid && rejected) {
        want = MROBS_STATUS_INVALID;
    } else if (!m->invalid && (m->consecutive_uc >= t->invalid_after_samples ||
                               m->consecutive >= t->sprung_fill_max_samples)) {
        m->invalid = 1u;
        m->since_init = 0u;
        /* observer.h: an outage of a running estimate or of a hold, not the wait for the first data */
        m->hold_on_return = (m->clean || m->outage_restart) ? 1u : 0u;
        m->clean = 0u;
        want = MROBS_STATUS_INVALID;
    } else {
        if (m->invalid) {
            m->invalid = 0u;
            m->since_init = 0u;
            m->reinits++;
            m->outage_restart = (m->hold_on_return && t->n_states == 4u) ? 1u : 0u; /* b only with 4 states */
            reinit = 1;
        }
        if (!rejected) {
            m->clean = 1u;
        }
        m->since_init++;
        uint32_t warm = (uint32_t)(2.0 / (double)t->Ts_s + 0.5); /* round(MROBS_WARMUP_S / Ts) */
#if MROBS_GAIN_SCHEMA_VERSION >= 2
        /* schema 2: the warm-up lasts at least the acquisition phase (observer.h) */
        warm = (t->acq_samples > warm) ? t->acq_samples : warm;
#endif
        const uint32_t hold = (uint32_t)(5.0 / (double)t->Ts_s + 0.5); /* round(MROBS_RESTART_HOLD_S / Ts) */
        if (m->outage_restart) {
            warm = (hold > warm) ? hold : warm;
        }
        const int held = m->outage_restart && as_ok && (m->since_init <= hold);
        FUZZ_REQUIRE(((o.flags & MROBS_F_BIAS_HELD) != 0u) == held, "BIAS_HELD flags 0x%x since %u", o.flags,
                     (unsigned)m->since_init);
        {
            const uint32_t acq_n = (uint32_t)((double)MROBS_ACQ_S / (double)t->Ts_s + 0.5);
            const int acquiring = (o.flags & MROBS_F_ACQUIRING) != 0u;
            FUZZ_REQUIRE(!acquiring || (m->since_init <= acq_n), "ACQUIRING flags 0x%x since %u (acquisition %u)",
                         o.flags, (unsigned)m->since_init, (unsigned)acq_n);
            FUZZ_REQUIRE(!acquiring || (o.x[3] == m->b_prev) || reinit || (m->since_init == 1u),
                         "b moved while acquiring: %a -> %a", (double)m->b_prev, (double)o.x[3]);
        }
        FUZZ_REQUIRE(!held || (o.x[3] == m->b_prev) || reinit, "b moved while held: %a -> %a", (double)m->b_prev,
                     (double)o.x[3]);
        const int warmup = m->since_init <= warm;
        FUZZ_REQUIRE(((o.flags & MROBS_F_WARMUP) != 0u) == warmup, "WARMUP flags 0x%x since %u", o.flags,
                     (unsigned)m->since_init);
        want = (rejected || (meas_flag && !meas_ok) || warmup) ? MROBS_STATUS_DEGRADED : MROBS_STATUS_VALID;
        /* settling after a gap (observer.h): the tracked error of the last gap */
        if (reinit) {
            m->gap_seen = 0u;
        }
        if (!as_ok || !au_ok) {
            m->gap_seen = 1u;
            m->since_gap = 0u;
        } else {
            m->since_gap++;
        }
        {
            const double sd = (double)o.gap_error_sd_mps;
            const double bar = (double)MROBS_GAP_SETTLED_V_MPS;
            const uint32_t settle_n = (uint32_t)((double)MROBS_GAP_SETTLE_MAX_S / (double)t->Ts_s + 0.5);
            const int settling = (o.flags & MROBS_F_GAP_SETTLING) != 0u;
            FUZZ_REQUIRE((as_ok && au_ok) || (sd > 0.0), "accelerometer rejected, gap_error_sd %a", sd);
            FUZZ_REQUIRE(sd == 0.0 || (m->gap_seen && m->since_gap <= settle_n),
                         "gap_error_sd %a without a gap (seen %u, %u steps since)", sd, (unsigned)m->gap_seen,
                         (unsigned)m->since_gap);
            FUZZ_REQUIRE(!settling || (sd >= bar * (1.0 - 1e-6)), "GAP_SETTLING with gap_error_sd %a", sd);
            FUZZ_REQUIRE(settling || (sd <= bar * (1.0 + 1e-6)), "no GAP_SETTLING with gap_error_sd %a", sd);
        }
    }
    if (want == MROBS_STATUS_INVALID) {
        m->gap_seen = 0u; /* an outage ends the tracking (the re-initialisation starts afresh) */
    }
    if (want == MROBS_STATUS_INVALID) {
        m->invalid_samples++;
    } else if (want == MROBS_STATUS_DEGRADED) {
        m->degraded++;
    }
    FUZZ_REQUIRE(o.status == want, "status %u, documented %u (consecutive %u, flags 0x%x)",
                 (unsigned)o.status, (unsigned)want, (unsigned)m->consecutive, o.flags);
    FUZZ_REQUIRE(((o.flags & MROBS_F_REINIT) != 0u) == reinit, "REINIT flags 0x%x", o.flags);
    FUZZ_REQUIRE(o.samples_since_init == m->since_init, "samples_since_init %u, want %u",
                 (unsigned)o.samples_since_init, (unsigned)m->since_init);

    /* ---- bounds of the outputs ---- */
    const double itol = 1e-6 * imax;
    FUZZ_REQUIRE((double)o.current_A >= -itol && (double)o.current_A <= imax + itol, "current %a",
                 (double)o.current_A);
    if (meas_ok) {
        const double want_i = fmin(fmax((double)in->current_meas_A, 0.0), imax);
        FUZZ_REQUIRE((double)o.current_A == want_i, "measured current %a used as %a", want_i,
                     (double)o.current_A);
    }
    if (o.status == MROBS_STATUS_INVALID) {
        require_all_zero(&o, "INVALID step");
    } else {
        FUZZ_REQUIRE(fuzz_bits_of_f32(o.v_rel_mps) == fuzz_bits_of_f32(o.x[MROBS_X_V]), "v_rel != x[V]");
        for (unsigned s = 0; s < MROBS_MAX_STATES; ++s) {
            FUZZ_REQUIRE(o.x[s] >= t->state_min[s] && o.x[s] <= t->state_max[s],
                         "x[%u] = %a outside [%a, %a]", s, (double)o.x[s], (double)t->state_min[s],
                         (double)t->state_max[s]);
        }
        for (unsigned j = 0; j < MROBS_N_PREMISES; ++j) {
            FUZZ_REQUIRE(o.premise[j] >= t->premise_min[j] && o.premise[j] <= t->premise_max[j],
                         "premise[%u] = %a outside its sector", j, (double)o.premise[j]);
        }
        /* compared as values: the core's clamp keeps a -0 current (-0 == +0) */
        FUZZ_REQUIRE(o.premise[MROBS_P_CURRENT] ==
                         fmaxf(t->premise_min[0], fminf(o.current_A, t->premise_max[0])),
                     "premise i %a vs current %a", (double)o.premise[0], (double)o.current_A);
        double hsum = 0.0;
        for (unsigned j = 0; j < MROBS_N_VERTICES; ++j) {
            FUZZ_REQUIRE(o.h[j] >= 0.0f && o.h[j] <= 1.0f, "h[%u] = %a", j, (double)o.h[j]);
            hsum += (double)o.h[j];
        }
        FUZZ_REQUIRE(fabs(hsum - 1.0) <= 1e-5, "sum h = %.9g", hsum);
        if (!as_ok) {
            FUZZ_REQUIRE(fuzz_bits_of_f32(o.innovation_mps2) == 0u, "innovation %a without sprung accel",
                         (double)o.innovation_mps2);
        }
    }

    /* ---- health counters ---- */
    const mrobs_health_t *h = mrobs_observer_health(obs);
    FUZZ_REQUIRE(h != NULL, "health NULL");
    FUZZ_REQUIRE(h->samples == m->steps, "samples %u want %u", (unsigned)h->samples, (unsigned)m->steps);
    FUZZ_REQUIRE(h->rejected_sprung == m->rej_sprung && h->rejected_unsprung == m->rej_unsprung &&
                     h->rejected_cmd == m->rej_cmd && h->rejected_meas == m->rej_meas &&
                     h->cmd_clamped == m->cmd_clamped,
                 "rejection counters %u %u %u %u %u", (unsigned)h->rejected_sprung,
                 (unsigned)h->rejected_unsprung, (unsigned)h->rejected_cmd, (unsigned)h->rejected_meas,
                 (unsigned)h->cmd_clamped);
    FUZZ_REQUIRE(h->invalid_samples == m->invalid_samples && h->degraded_samples == m->degraded &&
                     h->reinits == m->reinits && h->consecutive_rejected == m->consecutive &&
                     h->consecutive_rejected_unsprung_cmd == m->consecutive_uc,
                 "status counters invalid %u degraded %u reinits %u consecutive %u unsprung/cmd %u",
                 (unsigned)h->invalid_samples, (unsigned)h->degraded_samples, (unsigned)h->reinits,
                 (unsigned)h->consecutive_rejected, (unsigned)h->consecutive_rejected_unsprung_cmd);
    FUZZ_REQUIRE(h->numeric_faults == 0u, "numeric_faults %u", (unsigned)h->numeric_faults);
    m->b_prev = o.x[3];
}

static mrobs_gain_table_t corrupted;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_reader_t r = {data, size, 0};
    mrobs_observer_t obs;
    model_t m;
    const uint8_t sel = fuzz_u8(&r);
    const mrobs_gain_table_t *t = ((sel & 3u) == 3u) ? &mrobs_gains_robust : &mrobs_gains_default;
    memset(&m, 0, sizeof m);

    if ((sel & 0x1Cu) == 0x1Cu) {
        /* a table corrupted in one byte (chosen by the input): init refuses it, every step is INVALID */
        const uint8_t where = fuzz_u8(&r);
        memcpy(&corrupted, &mrobs_gains_default, sizeof corrupted);
        ((uint8_t *)&corrupted)[where % sizeof corrupted] ^= (uint8_t)(fuzz_u8(&r) | 1u);
        const int32_t err = mrobs_observer_init(&obs, &corrupted);
        FUZZ_REQUIRE(err != MROBS_OK, "a table with a flipped byte was accepted");
        for (int k = 0; k < 3 && fuzz_left(&r); ++k) {
            mrobs_input_t in;
            mrobs_output_t o;
            in.accel_sprung_mps2 = fuzz_f32_from_bits(fuzz_u32(&r));
            in.accel_unsprung_mps2 = fuzz_f32_from_bits(fuzz_u32(&r));
            in.current_cmd_A = fuzz_f32_from_bits(fuzz_u32(&r));
            in.current_meas_A = fuzz_f32_from_bits(fuzz_u32(&r));
            in.valid_flags = fuzz_u32(&r);
            memset(&o, 0xA5, sizeof o);
            FUZZ_REQUIRE(mrobs_observer_step(&obs, &in, &o) == MROBS_STATUS_INVALID,
                         "step after failed init");
            require_all_zero(&o, "after a failed init");
            FUZZ_REQUIRE(o.flags == 0u && o.samples_since_init == 0u && fuzz_bits_of_f32(o.current_A) == 0u,
                         "after a failed init: flags 0x%x", o.flags);
        }
        return 0;
    }

    FUZZ_REQUIRE(mrobs_observer_init(&obs, t) == MROBS_OK, "certified table refused");
    /* long enough to pass the warm-up (2 s or the table's acquisition phase) and run VALID */
    uint32_t max_steps = (uint32_t)(2.0 / (double)t->Ts_s + 0.5) + STEPS_AFTER_WARMUP;
#if MROBS_GAIN_SCHEMA_VERSION >= 2
    max_steps += t->acq_samples;
#endif
    uint32_t steps = 0;
    while (fuzz_left(&r) && steps < max_steps) {
        const uint8_t tag = fuzz_u8(&r);
        mrobs_input_t in;
        if ((tag & 1u) == 0u) {
            in.accel_sprung_mps2 = fuzz_f32_from_bits(fuzz_u32(&r));
            in.accel_unsprung_mps2 = fuzz_f32_from_bits(fuzz_u32(&r));
            in.current_cmd_A = fuzz_f32_from_bits(fuzz_u32(&r));
            in.current_meas_A = fuzz_f32_from_bits(fuzz_u32(&r));
            in.valid_flags = fuzz_u32(&r);
        } else {
            const float lim = 1.25f * t->accel_limit_mps2 / 32768.0f;
            const float imax = 1.25f * t->current_max_A / 32768.0f;
            in.accel_sprung_mps2 = (float)(int16_t)fuzz_u16(&r) * lim;
            in.accel_unsprung_mps2 = (float)(int16_t)fuzz_u16(&r) * lim;
            in.current_cmd_A = (float)(int16_t)fuzz_u16(&r) * imax;
            in.current_meas_A = (float)(int16_t)fuzz_u16(&r) * imax;
            in.valid_flags = (uint32_t)fuzz_u8(&r) ^ MROBS_IN_REQUIRED; /* 0 = all required present */
        }
        if ((tag & 2u) != 0u) {
            mrobs_output_t o;
            memset(&o, 0xA5, sizeof o);
            FUZZ_REQUIRE(mrobs_observer_step(&obs, NULL, &o) == MROBS_STATUS_INVALID, "in == NULL");
            require_all_zero(&o, "in == NULL");
        }
        const uint32_t repeat = 1u + (uint32_t)(tag >> 2);
        for (uint32_t k = 0; k < repeat && steps < max_steps; ++k, ++steps) {
            step_and_check(&obs, t, &m, &in);
        }
    }
    return 0;
}
