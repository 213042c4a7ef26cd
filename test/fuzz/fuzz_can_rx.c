/*
 * libFuzzer target `can_rx`: the ECU application's receive path — mrobs_app_rx_frame() (CAN id ->
 * channel, E2E check: length, CRC-8 with the DataID, alive counter; cantools-generated unpack) and
 * mrobs_app_step() (timeouts, sample validity, the core, ObserverOutput/ObserverDiag) — driven by
 * arbitrary frame sequences on a free-running microsecond clock (start time from the input, so
 * 2^32 wraps are exercised).
 *
 * Input: 16 bytes of mrobs_app_config_t (taken as is: out-of-range fields must fall back to the
 * defaults), a start time, a flags byte (bit 0: pass cfg NULL; bit 1: a gain table with one
 * flipped byte -> CONFIG_FAULT), then ops, each a byte `op`:
 *   op & 3 == 0  raw frame: id (one of the DBC ids, 0, 0x7FF or 16 arbitrary bits), length (a raw
 *                byte 0..255 or, with op bit 2, an FD DLC code's length), payload bytes, time step;
 *   op & 3 == 1  a sensor-style frame for channel (byte % 3) with the right CRC and the next alive
 *                counter, mutated by op bits: 2 sent on another channel's id, 3 wrong length,
 *                4 explicit counter (0..15), 5 CRC flipped; value and SensorStatus from the input;
 *   op & 3 == 2  one step after a time step;
 *   op & 3 == 3  (op >> 2) + 1 clean cycles: the three inputs then a step 1 ms later.
 *
 * Every call is checked against an independent model written from can_e2e.h, app.h and the DBC
 * (CRC-8 SAE J1850 bit by bit, the receiver state machine, the timeout supervision, the sample
 * numbers and the sample timeline, raw-to-physical decoding): acceptance, decoded value, sensor
 * status, sample number, freshness and E2E error flags per channel after every frame; after every
 * step the number of core steps, the validity flags given to the last one, the timeline counters,
 * the core's output bit for bit against a second core that the model re-runs from the last final
 * state every tick (the app re-runs only when a late frame needs it: an error in its snapshot or
 * incremental bookkeeping shows as a different estimate), and the output frame byte by byte (id, length, FD/BRS, CRC, alive counter, status, the
 * eight input flags, SampleCounter, GapErrorClass (from the core's gap_error_sd_mps in double), RelVelocity within half an LSB of the clipped estimate); the
 * diag frame's period, CRC and error counters; every core output finite. Each raw frame also
 * goes through the generated unpack/pack of its message on its own, at its own length (see
 * codec_check), and through the FD length <-> DLC table. */
#include <math.h>

#include "fuzz_common.h"
#include "mrobs/app.h"
#include "mrobs/can_msgs.h"
#include "mrobs_gains_default.h"

#define STEPS_AFTER_WARMUP 3000u /* steps allowed per input beyond the core's warm-up */

typedef struct ref_ch {
    /* E2E receiver (can_e2e.h table) */
    uint32_t last_accept_us;
    uint8_t synced, ref, timed_out;
    uint32_t crc_err, len_err, repeated, wrong_seq, lost, timeouts;
    /* the app's channel (app.h) */
    uint8_t fresh, e2e_error, have_value, sensor_status, counter;
    float value;
    int16_t last_raw; /* stuck monitor (app.h): the latest accepted raw value ... */
    uint32_t run;     /* ... and how many accepted frames in a row carried it */
    uint32_t rx_time_us;
    uint8_t tx_counter; /* the harness's sensor: next alive counter it sends */
    /* sample numbers (app.h "Sample numbers") */
    uint32_t last_seq;
    uint32_t stale_run;
    uint8_t seq_broken; /* a WRONG_SEQUENCE since the last accepted frame */
    uint8_t anchor_pending;
    uint32_t anchor_seq;
} ref_ch_t;

/* A received sample, kept by seq mod REF_SLOTS (more than the app's 16: the model never
 * overwrites one it could still need, so a too-small app ring would show). */
#define REF_SLOTS 64u
#define REF_W_MAX 8u     /* MROBS_APP_LATE_WINDOW_MAX as app.h documents it */
#define REF_MAX_STEPS 16 /* MROBS_APP_MAX_STEPS_PER_TICK */
typedef struct ref_sample {
    uint32_t seq;
    float value;
    uint8_t status, counter, present;
} ref_sample_t;

typedef struct ref_app {
    ref_ch_t ch[3];
    float cmd_eff;
    uint32_t cmd_eff_ok;
    uint32_t steps, rx_frames, rx_ignored;
    uint8_t out_counter, diag_counter;
    int config_fault;
    mrobs_app_config_t cfg;
    /* the sample timeline (app.h): final below C, run up to R, complete head run to Hd */
    uint32_t C, R, Hd;
    int rerun;
    float scmd[REF_W_MAX + 1u];
    uint32_t scmd_ok[REF_W_MAX + 1u];
    uint32_t late, stale, resyncs, core_steps, replayed;
    uint32_t prev_flags, prev_counter;
    ref_sample_t slot[2][REF_SLOTS];
    mrobs_observer_t core; /* a second core: stepped from the final state every tick */
} ref_app_t;

static int32_t sdiff(uint32_t a, uint32_t b)
{
    return (int32_t)(a - b);
}

/* app.h "Sample numbers", for an accepted accelerometer frame (before ch->counter moves on). */
static void ref_store(ref_app_t *m, int c, uint8_t counter, float value, uint8_t status)
{
    ref_ch_t *ch = &m->ch[c];
    uint32_t seq = m->R;
    int resync = 1;
    if (ch->have_value && !ch->seq_broken) {
        const uint32_t delta = (counter + 15u - ch->counter) % 15u;
        if (sdiff(m->R, ch->last_seq) <= (int32_t)REF_W_MAX + 1 && delta != 0u) {
            const uint32_t s = ch->last_seq + delta;
            if (sdiff(s, m->C) < 0) {
                m->stale++;
                if (ch->stale_run < REF_W_MAX) { /* stale: dropped */
                    ch->stale_run++;
                    ch->last_seq = s;
                    return;
                }
            } else if (sdiff(s, m->C) < 16) {
                seq = s;
                resync = 0;
            }
        }
    }
    ch->stale_run = 0u;
    ch->seq_broken = 0u;
    if (resync) {
        m->resyncs++;
        ch->anchor_pending = 1u;
        ch->anchor_seq = seq;
        for (uint32_t k = 0; k < REF_SLOTS; ++k) {
            if (m->slot[c][k].present && sdiff(m->slot[c][k].seq, seq) >= 0) {
                m->slot[c][k].present = 0u;
            }
        }
    }
    m->slot[c][seq % REF_SLOTS] = (ref_sample_t){seq, value, status, counter, 1u};
    ch->last_seq = seq;
    if (sdiff(seq, m->C) >= 0 && sdiff(seq, m->R) < 0) {
        m->rerun = 1;
        m->late++;
    }
}

static const uint32_t k_id[3] = {MROBS_CAN_ACCEL_SPRUNG_FRAME_ID, MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID,
                                 MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID};
static const uint16_t k_data_id[3] = {MROBS_CAN_ACCEL_SPRUNG_E2E_DATA_ID,
                                      MROBS_CAN_ACCEL_UNSPRUNG_E2E_DATA_ID,
                                      MROBS_CAN_DAMPER_CURRENT_CMD_E2E_DATA_ID};
static const uint32_t k_timeout_us[3] = {MROBS_CAN_ACCEL_SPRUNG_RX_TIMEOUT_MS * 1000u,
                                         MROBS_CAN_ACCEL_UNSPRUNG_RX_TIMEOUT_MS * 1000u,
                                         MROBS_CAN_DAMPER_CURRENT_CMD_RX_TIMEOUT_MS * 1000u};
static const uint32_t k_max_delta[3] = {MROBS_CAN_ACCEL_SPRUNG_E2E_MAX_DELTA_COUNTER,
                                        MROBS_CAN_ACCEL_UNSPRUNG_E2E_MAX_DELTA_COUNTER,
                                        MROBS_CAN_DAMPER_CURRENT_CMD_E2E_MAX_DELTA_COUNTER};
#define INPUT_LEN 4u /* DBC: AccelSprung, AccelUnsprung, DamperCurrentCmd are 4 bytes */

static mrobs_gain_table_t bad_table;

static int ref_channel(uint32_t id)
{
    for (int c = 0; c < 3; ++c) {
        if (id == k_id[c]) {
            return c;
        }
    }
    return -1;
}

static uint32_t dt_us(uint8_t d)
{
    return (d < 200u) ? (uint32_t)d * 10u : (uint32_t)(d - 199u) * 1000u; /* 0..1.99 ms, 1..56 ms */
}

/* The model's reaction to one frame (can_e2e.h receiver table, app.h decode). */
static void ref_rx(ref_app_t *m, const mrobs_can_frame_t *f, uint32_t now)
{
    m->rx_frames++;
    const int c = ref_channel(f->id);
    if (c < 0) {
        m->rx_ignored++;
        return;
    }
    ref_ch_t *ch = &m->ch[c];
    if (f->len != INPUT_LEN) {
        ch->len_err++;
        ch->e2e_error = 1u;
        return;
    }
    if (f->data[0] != fuzz_e2e_crc_ref(k_data_id[c], f->data, INPUT_LEN)) {
        ch->crc_err++;
        ch->e2e_error = 1u;
        return;
    }
    const uint8_t counter = f->data[1] & 0x0Fu;
    if (counter == 15u) {
        ch->len_err++;
        ch->e2e_error = 1u;
        return;
    }
    if (!ch->synced) {
        ch->synced = 1u;
        ch->timed_out = 0u;
    } else {
        const uint32_t delta = (counter + 15u - ch->ref) % 15u;
        if (delta == 0u) {
            ch->repeated++;
            ch->e2e_error = 1u;
            ch->seq_broken = 1u;
            return;
        }
        if (delta > k_max_delta[c]) {
            ch->ref = counter;
            ch->wrong_seq++;
            ch->e2e_error = 1u;
            ch->seq_broken = 1u;
            return;
        }
        ch->lost += delta - 1u;
    }
    ch->ref = counter;
    ch->last_accept_us = now;
    /* accepted: decode per the DBC (little-endian signals from bit 16, SensorStatus bits 12..13) */
    const uint16_t raw = (uint16_t)(f->data[2] | (f->data[3] << 8));
    if (c == 2) {
        ch->value = (float)((double)raw * 0.0001);
        ch->sensor_status = 0u;
    } else {
        const int16_t s = (int16_t)raw;
        ch->value = (float)((double)s * (c == 0 ? 0.002 : 0.01));
        ch->sensor_status = (s == INT16_MIN || s == INT16_MAX) ? 1u : (uint8_t)((f->data[1] >> 4) & 3u);
        /* stuck monitor on the raw field: equal raw values decode to equal floats and back */
        ch->run = (ch->have_value && s == ch->last_raw) ? ch->run + 1u : 1u;
        ch->last_raw = s;
        if (m->cfg.stuck_after_samples != 0u && ch->run >= m->cfg.stuck_after_samples && ch->sensor_status == 0u) {
            ch->sensor_status = MROBS_APP_SENSOR_STUCK;
        }
        ref_store(m, c, counter, ch->value, ch->sensor_status);
    }
    ch->counter = counter;
    ch->rx_time_us = now;
    ch->fresh = 1u;
    ch->have_value = 1u;
}

static void rx_and_check(mrobs_app_t *app, ref_app_t *m, const mrobs_can_frame_t *f, uint32_t now)
{
    mrobs_app_rx_frame(app, f, now);
    ref_rx(m, f, now);
    FUZZ_REQUIRE(app->stats.rx_frames == m->rx_frames && app->stats.rx_ignored == m->rx_ignored,
                 "rx_frames %u/%u ignored %u/%u", (unsigned)app->stats.rx_frames, (unsigned)m->rx_frames,
                 (unsigned)app->stats.rx_ignored, (unsigned)m->rx_ignored);
    for (int c = 0; c < 3; ++c) {
        const mrobs_app_channel_t *a = &app->ch[c];
        const ref_ch_t *r = &m->ch[c];
        FUZZ_REQUIRE(a->fresh == r->fresh && a->e2e_error == r->e2e_error && a->have_value == r->have_value,
                     "ch %d after id 0x%x len %u: fresh %u/%u e2e_error %u/%u", c, (unsigned)f->id, f->len,
                     a->fresh, r->fresh, a->e2e_error, r->e2e_error);
        if (r->have_value && c < 2) {
            FUZZ_REQUIRE(a->last_seq == r->last_seq, "ch %d sample number %u, want %u", c,
                         (unsigned)a->last_seq, (unsigned)r->last_seq);
        }
        if (r->have_value) {
            FUZZ_REQUIRE(fuzz_bits_of_f32(a->value) == fuzz_bits_of_f32(r->value) &&
                             a->sensor_status == r->sensor_status && a->counter == r->counter &&
                             a->rx_time_us == r->rx_time_us,
                         "ch %d decoded %a status %u counter %u, want %a %u %u", c, (double)a->value,
                         a->sensor_status, a->counter, (double)r->value, r->sensor_status, r->counter);
        }
        FUZZ_REQUIRE(a->e2e.crc_errors == r->crc_err && a->e2e.length_errors == r->len_err &&
                         a->e2e.repeated == r->repeated && a->e2e.wrong_sequence == r->wrong_seq &&
                         a->e2e.lost == r->lost,
                     "ch %d E2E counters crc %u/%u len %u/%u rep %u/%u seq %u/%u lost %u/%u", c,
                     (unsigned)a->e2e.crc_errors, (unsigned)r->crc_err, (unsigned)a->e2e.length_errors,
                     (unsigned)r->len_err, (unsigned)a->e2e.repeated, (unsigned)r->repeated,
                     (unsigned)a->e2e.wrong_sequence, (unsigned)r->wrong_seq, (unsigned)a->e2e.lost,
                     (unsigned)r->lost);
    }
}

static void require_core_finite(const mrobs_output_t *o)
{
    FUZZ_REQUIRE(o->status <= MROBS_STATUS_INVALID, "core status %u", (unsigned)o->status);
    FUZZ_REQUIRE(fuzz_finite_f32(o->v_rel_mps) && fuzz_finite_f32(o->current_A) &&
                     fuzz_finite_f32(o->innovation_mps2),
                 "non-finite core output");
    for (unsigned s = 0; s < MROBS_MAX_STATES; ++s) {
        FUZZ_REQUIRE(fuzz_finite_f32(o->x[s]), "x[%u] non-finite", s);
    }
    for (unsigned j = 0; j < MROBS_N_VERTICES; ++j) {
        FUZZ_REQUIRE(fuzz_finite_f32(o->h[j]), "h[%u] non-finite", j);
    }
    for (unsigned j = 0; j < MROBS_N_PREMISES; ++j) {
        FUZZ_REQUIRE(fuzz_finite_f32(o->premise[j]), "premise[%u] non-finite", j);
    }
}

static uint16_t le16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static void step_and_check(mrobs_app_t *app, ref_app_t *m, uint32_t now)
{
    mrobs_can_frame_t out, diag;
    memset(&out, 0xEE, sizeof out);
    memset(&diag, 0xEE, sizeof diag);

    /* model: timeouts, then the sample rules (app.h) */
    uint32_t to[3], flags = 0u, sample_counter = 15u;
    for (int c = 0; c < 3; ++c) {
        ref_ch_t *ch = &m->ch[c];
        if ((uint32_t)(now - ch->last_accept_us) > k_timeout_us[c]) {
            if (!ch->timed_out) {
                ch->timed_out = 1u;
                ch->timeouts++;
            }
            ch->synced = 0u;
            to[c] = 1u;
        } else {
            to[c] = ch->timed_out;
        }
    }
    const uint32_t cmd_ok_now = (m->ch[2].have_value && !to[2]) ? MROBS_IN_CMD_OK : 0u;
    const float cmd_tick = m->cmd_eff_ok ? m->cmd_eff : m->ch[2].value;
    const uint32_t cmd_tick_ok = m->cmd_eff_ok ? MROBS_IN_CMD_OK : cmd_ok_now;
    /* resynchronised channels are anchored: newest frame = R, the later-numbered ones move back */
    for (int c = 0; c < 2; ++c) {
        ref_ch_t *ch = &m->ch[c];
        const int32_t ahead = sdiff(ch->last_seq, m->R);
        if (ch->anchor_pending && ahead > 0) {
            ref_sample_t keep[REF_SLOTS];
            uint32_t n = 0;
            for (uint32_t k = 0; k < REF_SLOTS; ++k) {
                if (m->slot[c][k].present && sdiff(m->slot[c][k].seq, ch->anchor_seq) >= 0) {
                    keep[n] = m->slot[c][k];
                    keep[n++].seq -= (uint32_t)ahead;
                    m->slot[c][k].present = 0u;
                }
            }
            for (uint32_t i = 0; i < n; ++i) {
                if (sdiff(keep[i].seq, m->C) < 0) {
                    m->stale++;
                    continue;
                }
                if (sdiff(keep[i].seq, m->R) < 0) {
                    m->rerun = 1;
                    m->late++;
                }
                m->slot[c][keep[i].seq % REF_SLOTS] = keep[i];
            }
            ch->last_seq = m->R;
        }
        ch->anchor_pending = 0u;
    }
    /* the sample timeline (app.h mrobs_app_step): complete head, target, steps */
    int32_t head = INT32_MAX;
    for (int c = 0; c < 2; ++c) {
        const int32_t hc = m->ch[c].have_value ? sdiff(m->ch[c].last_seq, m->C) + 1 : 0;
        head = hc < head ? hc : head;
    }
    head = head > 0 ? head : 0;
    const int32_t run = sdiff(m->R, m->C), last_head = sdiff(m->Hd, m->C);
    int32_t target;
    int rerun = m->rerun;
    if (head > 0 && head > last_head) {
        target = head < REF_MAX_STEPS ? head : REF_MAX_STEPS;
        rerun |= target < run;
        m->Hd = m->C + (uint32_t)target;
    } else {
        target = run + 1;
    }
    const int32_t from = (run == 0 || !rerun) ? run : 0;
    /* the model's core starts from the final state every tick and runs every step up to target */
    mrobs_observer_t core = m->core;
    mrobs_output_t mo;
    uint32_t step_flags = 0u, last_valid = 0u, sc = 15u;
    memset(&mo, 0, sizeof mo);
    for (int32_t k = 0; k < target; ++k) {
        const uint32_t seq = m->C + (uint32_t)k;
        float cmd = cmd_tick;
        uint32_t cmd_ok = cmd_tick_ok;
        if (k < run) {
            cmd = m->scmd[k];
            cmd_ok = m->scmd_ok[k];
        } else if (k <= (int32_t)REF_W_MAX) {
            m->scmd[k] = cmd;
            m->scmd_ok[k] = cmd_ok;
        }
        mrobs_input_t in = {0.0f, 0.0f, cmd, 0.0f, cmd_ok};
        uint32_t fl = 0u, ssc = 15u;
        for (int c = 0; c < 2; ++c) {
            const ref_sample_t *sl = &m->slot[c][seq % REF_SLOTS];
            if (sl->present && sl->seq == seq) {
                if (c == 0) {
                    in.accel_sprung_mps2 = sl->value;
                    ssc = sl->counter;
                } else {
                    in.accel_unsprung_mps2 = sl->value;
                }
                if (sl->status == 0u) {
                    in.valid_flags |= (c == 0) ? MROBS_IN_SPRUNG_OK : MROBS_IN_UNSPRUNG_OK;
                } else {
                    fl |= MROBS_APP_IN_SENSOR_FAULT;
                }
            }
        }
        (void)mrobs_observer_step(&core, &in, &mo);
        if (!(in.valid_flags & MROBS_IN_SPRUNG_OK) || (mo.flags & MROBS_F_REJ_SPRUNG)) {
            fl |= MROBS_APP_IN_SPRUNG_INVALID;
        }
        if (!(in.valid_flags & MROBS_IN_UNSPRUNG_OK) || (mo.flags & MROBS_F_REJ_UNSPRUNG)) {
            fl |= MROBS_APP_IN_UNSPRUNG_INVALID;
        }
        if (mo.flags & MROBS_F_REJ_CMD) {
            fl |= MROBS_APP_IN_CURRENT_INVALID;
        }
        if (k >= run || k == target - 1) { /* new samples and the last one (app.h) */
            step_flags |= fl;
        }
        if (k >= from) {
            last_valid = in.valid_flags;
            sc = ssc;
        }
    }
    const uint32_t want_steps = (uint32_t)(target - from);
    if (want_steps == 0u) {
        step_flags = m->prev_flags & (MROBS_APP_IN_SPRUNG_INVALID | MROBS_APP_IN_UNSPRUNG_INVALID |
                                      MROBS_APP_IN_SENSOR_FAULT);
        sc = m->prev_counter;
    }
    flags |= step_flags;
    sample_counter = sc;
    m->R = m->C + (uint32_t)target;
    m->rerun = 0;
    if (head >= target || target > (int32_t)m->cfg.late_window_steps) {
        m->C = m->R;
        m->core = core;
    }
    m->core_steps += want_steps;
    m->replayed += (from < run) ? (uint32_t)(target < run ? target : run) : 0u;

    const uint32_t diag_ret = mrobs_app_step(app, now, &out, &diag);
    m->cmd_eff = m->ch[2].value;
    m->cmd_eff_ok = cmd_ok_now;
    m->steps++;

    const mrobs_output_t *o = &app->out;
    require_core_finite(o);
    FUZZ_REQUIRE(app->last.core_steps == want_steps, "core steps %u this tick, app.h rules say %u (head %d run %d)",
                 (unsigned)app->last.core_steps, (unsigned)want_steps, (int)head, (int)run);
    if (want_steps > 0u) {
        FUZZ_REQUIRE(app->last.valid_flags == last_valid, "valid flags to the core 0x%x, app.h rules say 0x%x",
                     (unsigned)app->last.valid_flags, (unsigned)last_valid);
    }
    FUZZ_REQUIRE(memcmp(o, &mo, sizeof mo) == 0,
                 "core output %.9g (status %u) differs from the model's core run from the final state: %.9g (%u)",
                 (double)o->v_rel_mps, (unsigned)o->status, (double)mo.v_rel_mps, (unsigned)mo.status);
    FUZZ_REQUIRE(app->commit_seq == m->C && app->run_seq == m->R && app->stats.late_samples == m->late &&
                     app->stats.stale_samples == m->stale && app->stats.resyncs == m->resyncs &&
                     app->stats.core_steps == m->core_steps && app->stats.replayed_steps == m->replayed,
                 "timeline: final %u/%u run %u/%u late %u/%u stale %u/%u resyncs %u/%u steps %u/%u replayed %u/%u",
                 (unsigned)app->commit_seq, (unsigned)m->C, (unsigned)app->run_seq, (unsigned)m->R,
                 (unsigned)app->stats.late_samples, (unsigned)m->late, (unsigned)app->stats.stale_samples,
                 (unsigned)m->stale, (unsigned)app->stats.resyncs, (unsigned)m->resyncs,
                 (unsigned)app->stats.core_steps, (unsigned)m->core_steps, (unsigned)app->stats.replayed_steps,
                 (unsigned)m->replayed);
    for (int c = 0; c < 3; ++c) {
        FUZZ_REQUIRE(app->ch[c].timed_out == to[c] && app->ch[c].e2e.timeouts == m->ch[c].timeouts,
                     "ch %d timeout %u/%u episodes %u/%u", c, app->ch[c].timed_out, (unsigned)to[c],
                     (unsigned)app->ch[c].e2e.timeouts, (unsigned)m->ch[c].timeouts);
    }
    if (!cmd_ok_now) {
        flags |= MROBS_APP_IN_CURRENT_INVALID;
    }
    flags |= m->ch[0].e2e_error ? MROBS_APP_IN_SPRUNG_E2E_ERROR : 0u;
    flags |= m->ch[1].e2e_error ? MROBS_APP_IN_UNSPRUNG_E2E_ERROR : 0u;
    flags |= m->ch[2].e2e_error ? MROBS_APP_IN_CURRENT_E2E_ERROR : 0u;
    /* clipping of the transmitted values (DBC ranges) */
    const double v = (double)o->v_rel_mps, x1 = (double)o->x[MROBS_X_X1];
    const int clipped = v < -3.2768 || v > 3.2767 || x1 < -0.32768 || x1 > 0.32767;
    flags |= clipped ? MROBS_APP_IN_OUTPUT_CLIPPED : 0u;
    m->prev_flags = flags;
    m->prev_counter = sample_counter;
    for (int c = 0; c < 3; ++c) {
        m->ch[c].fresh = 0u;
        m->ch[c].e2e_error = 0u;
    }

    /* the ObserverOutput frame, byte by byte */
    FUZZ_REQUIRE(out.id == MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID && out.len == 8u &&
                     out.flags == (MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS),
                 "output frame id 0x%x len %u flags 0x%x", (unsigned)out.id, out.len, out.flags);
    FUZZ_REQUIRE(out.data[0] == fuzz_e2e_crc_ref(MROBS_CAN_OBSERVER_OUTPUT_E2E_DATA_ID, out.data, 8u),
                 "output CRC 0x%02x", out.data[0]);
    FUZZ_REQUIRE((out.data[1] & 0x0Fu) == m->out_counter, "output alive counter %u, want %u",
                 out.data[1] & 0x0Fu, m->out_counter);
    m->out_counter = (uint8_t)((m->out_counter + 1u) % 15u);
    const uint32_t st = (uint32_t)(out.data[1] >> 4);
    FUZZ_REQUIRE(st == app->last.status && st <= MROBS_APP_STATUS_CONFIG_FAULT, "output status %u (last %u)",
                 (unsigned)st, (unsigned)app->last.status);
    if (m->config_fault) {
        FUZZ_REQUIRE(st == MROBS_APP_STATUS_CONFIG_FAULT, "status %u with a refused table", (unsigned)st);
        FUZZ_REQUIRE(o->v_rel_mps == 0.0f && o->status == MROBS_STATUS_INVALID,
                     "estimate with a refused table");
    } else {
        FUZZ_REQUIRE(st != MROBS_APP_STATUS_CONFIG_FAULT, "CONFIG_FAULT with a valid table");
        if (o->status == MROBS_STATUS_INVALID) {
            FUZZ_REQUIRE(st == MROBS_APP_STATUS_INVALID, "core INVALID sent as %u", (unsigned)st);
        }
        if (st == MROBS_APP_STATUS_VALID) {
            FUZZ_REQUIRE(o->status == MROBS_STATUS_VALID && (flags & 7u) == 0u,
                         "VALID sent with core status %u, input flags 0x%x", (unsigned)o->status,
                         (unsigned)flags);
        }
    }
    FUZZ_REQUIRE(out.data[6] == flags, "input flags byte 0x%02x, want 0x%02x", out.data[6], (unsigned)flags);
    FUZZ_REQUIRE((out.data[7] & 0x0Fu) == sample_counter, "SampleCounter %u, want %u", out.data[7] & 0x0Fu,
                 (unsigned)sample_counter);
    {
        /* GapErrorClass (DBC, app.h): log2 classes of the core's gap_error_sd_mps, in double here */
        const double sd = (double)mo.gap_error_sd_mps;
        unsigned want_class = 15u;
        for (unsigned c = 0u; c < 15u; ++c) {
            if (sd <= (double)MROBS_GAP_SETTLED_V_MPS * (double)(1u << c)) {
                want_class = c;
                break;
            }
        }
        FUZZ_REQUIRE((unsigned)(out.data[7] >> 4) == want_class, "GapErrorClass %u for a gap error of %.9g m/s, want %u",
                     (unsigned)(out.data[7] >> 4), sd, want_class);
    }
    const double v_clip = fmin(fmax(v, -3.2768), 3.2767);
    const double v_sent = (double)(int16_t)le16(&out.data[2]) * 0.0001;
    FUZZ_REQUIRE(fabs(v_sent - v_clip) <= 0.5e-4 + 1e-9, "RelVelocity %.6f for an estimate of %.6f", v_sent,
                 v);

    /* the ObserverDiag frame: period, E2E, the counters of the model */
    const uint32_t want_diag = (m->steps % m->cfg.diag_period_steps) == 0u;
    FUZZ_REQUIRE(diag_ret == want_diag && app->last.diag_sent == want_diag, "diag at step %u: %u, want %u",
                 (unsigned)m->steps, (unsigned)diag_ret, (unsigned)want_diag);
    if (want_diag) {
        FUZZ_REQUIRE(diag.id == MROBS_CAN_OBSERVER_DIAG_FRAME_ID && diag.len == 32u, "diag id 0x%x len %u",
                     (unsigned)diag.id, diag.len);
        FUZZ_REQUIRE(diag.data[0] == fuzz_e2e_crc_ref(MROBS_CAN_OBSERVER_DIAG_E2E_DATA_ID, diag.data, 32u),
                     "diag CRC");
        FUZZ_REQUIRE((diag.data[1] & 0x0Fu) == m->diag_counter, "diag counter");
        m->diag_counter = (uint8_t)((m->diag_counter + 1u) % 15u);
        for (int c = 0; c < 3; ++c) {
            const uint8_t *p = &diag.data[2 + 7 * c];
            const ref_ch_t *r = &m->ch[c];
            const uint32_t crc = r->crc_err + r->len_err, seq = r->repeated + r->wrong_seq;
            FUZZ_REQUIRE(le16(p) == (crc > 0xFFFFu ? 0xFFFFu : crc) &&
                             le16(p + 2) == (seq > 0xFFFFu ? 0xFFFFu : seq) &&
                             le16(p + 4) == (r->lost > 0xFFFFu ? 0xFFFFu : r->lost) &&
                             p[6] == (r->timeouts > 0xFFu ? 0xFFu : r->timeouts),
                         "diag counters of ch %d: %u %u %u %u", c, le16(p), le16(p + 2), le16(p + 4), p[6]);
        }
    }
}

static void build_frame(ref_app_t *m, int c, uint16_t raw, uint8_t sensor_status, mrobs_can_frame_t *f)
{
    memset(f, 0, sizeof *f);
    f->id = k_id[c];
    f->len = INPUT_LEN;
    f->flags = MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS;
    f->data[1] = (uint8_t)(m->ch[c].tx_counter | ((c == 2 ? 0u : (sensor_status & 3u)) << 4));
    f->data[2] = (uint8_t)(raw & 0xFFu);
    f->data[3] = (uint8_t)(raw >> 8);
    f->data[0] = fuzz_e2e_crc_ref(k_data_id[c], f->data, INPUT_LEN);
    m->ch[c].tx_counter = (uint8_t)((m->ch[c].tx_counter + 1u) % 15u);
}

/* The cantools-generated codec of every DBC message on its own, for any length (a heap copy of
 * exactly len bytes: ASan sees any read past the frame): unpack succeeds iff len >= the DBC
 * length; CRC and Counter are bytes 0 and 1[3:0]; pack(unpack(d)) reproduces d on exactly the
 * bits the signals cover (the mask is pack(unpack(all ones))), and unpacks to the same struct. */
#define CODEC_CHECK(msg, LEN, data, len)                                                                     \
    do {                                                                                                     \
        struct mrobs_can_##msg##_t m_, m2_;                                                                  \
        uint8_t ones_[64], mask_[64], re_[64];                                                               \
        uint8_t *copy_ = malloc((len) > 0u ? (len) : 1u);                                                    \
        if (copy_ == NULL) {                                                                                 \
            abort();                                                                                         \
        }                                                                                                    \
        memcpy(copy_, (data), (len));                                                                        \
        memset(&m_, 0, sizeof m_);                                                                           \
        const int rc_ = mrobs_can_##msg##_unpack(&m_, copy_, (len));                                         \
        FUZZ_REQUIRE((rc_ == 0) == ((len) >= (LEN)), #msg " unpack of %u bytes returned %d",                 \
                     (unsigned)(len), rc_);                                                                  \
        if (rc_ == 0) {                                                                                      \
            memset(ones_, 0xFF, sizeof ones_);                                                               \
            memset(&m2_, 0, sizeof m2_);                                                                     \
            (void)mrobs_can_##msg##_unpack(&m2_, ones_, sizeof ones_);                                       \
            FUZZ_REQUIRE(mrobs_can_##msg##_pack(mask_, &m2_, sizeof mask_) == (int)(LEN), #msg " pack");     \
            FUZZ_REQUIRE(m_.crc == copy_[0] && m_.counter == (copy_[1] & 0x0Fu),                             \
                         #msg " CRC/Counter fields");                                                        \
            FUZZ_REQUIRE(mrobs_can_##msg##_pack(re_, &m_, sizeof re_) == (int)(LEN), #msg " pack");          \
            for (uint32_t i_ = 0; i_ < (LEN); ++i_) {                                                        \
                FUZZ_REQUIRE(re_[i_] == (copy_[i_] & mask_[i_]),                                             \
                             #msg " round trip byte %u: 0x%02x vs 0x%02x", (unsigned)i_, re_[i_],            \
                             copy_[i_]);                                                                     \
            }                                                                                                \
            memset(&m2_, 0, sizeof m2_);                                                                     \
            FUZZ_REQUIRE(mrobs_can_##msg##_unpack(&m2_, re_, (LEN)) == 0 &&                                  \
                             memcmp(&m_, &m2_, sizeof m_) == 0,                                              \
                         #msg " unpack(pack(m)) != m");                                                      \
        }                                                                                                    \
        free(copy_);                                                                                         \
    } while (0)

static void codec_check(const mrobs_can_frame_t *f)
{
    const uint32_t len = (f->len < MROBS_CAN_MAX_DATA) ? f->len : MROBS_CAN_MAX_DATA;
    switch (f->id) {
    case MROBS_CAN_ACCEL_SPRUNG_FRAME_ID:
        CODEC_CHECK(accel_sprung, MROBS_CAN_ACCEL_SPRUNG_LENGTH, f->data, len);
        break;
    case MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID:
        CODEC_CHECK(accel_unsprung, MROBS_CAN_ACCEL_UNSPRUNG_LENGTH, f->data, len);
        break;
    case MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID:
        CODEC_CHECK(damper_current_cmd, MROBS_CAN_DAMPER_CURRENT_CMD_LENGTH, f->data, len);
        break;
    case MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID:
        CODEC_CHECK(observer_output, MROBS_CAN_OBSERVER_OUTPUT_LENGTH, f->data, len);
        break;
    case MROBS_CAN_OBSERVER_DIAG_FRAME_ID:
        CODEC_CHECK(observer_diag, MROBS_CAN_OBSERVER_DIAG_LENGTH, f->data, len);
        break;
    default:
        break;
    }
    /* FD length <-> DLC (ISO 11898-1 table): round trip, and the smallest DLC that holds len */
    const uint8_t dlc = mrobs_can_len_to_dlc(f->len);
    FUZZ_REQUIRE(mrobs_can_dlc_to_len(mrobs_can_len_to_dlc(mrobs_can_dlc_to_len(f->len & 0x0Fu))) ==
                     mrobs_can_dlc_to_len(f->len & 0x0Fu),
                 "DLC round trip of %u", f->len & 0x0Fu);
    if (f->len <= 64u) {
        FUZZ_REQUIRE(mrobs_can_dlc_to_len(dlc) >= f->len &&
                         (dlc == 0u || mrobs_can_dlc_to_len((uint8_t)(dlc - 1u)) < f->len),
                     "len_to_dlc(%u) = %u", f->len, dlc);
    } else {
        FUZZ_REQUIRE(dlc == 15u, "len_to_dlc(%u) = %u", f->len, dlc);
    }
}

static mrobs_app_t app; /* ~1 kB: static, cleared by init */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_reader_t r = {data, size, 0};
    ref_app_t m;
    mrobs_app_config_t cfg, def;
    memset(&m, 0, sizeof m);
    cfg.late_window_steps = fuzz_u32(&r) % 12u; /* mostly in range: the window is exercised */
    cfg.warmup_samples = fuzz_u32(&r);
    cfg.max_rx_per_step = fuzz_u32(&r);
    cfg.diag_period_steps = fuzz_u32(&r);
    uint32_t now = fuzz_u32(&r);
    cfg.stuck_after_samples = fuzz_u32(&r) % 64u; /* mostly small: the monitor fires in a short input */
    const uint8_t flags = fuzz_u8(&r);
    const mrobs_gain_table_t *table = &mrobs_gains_default;
    if (flags & 2u) {
        memcpy(&bad_table, &mrobs_gains_default, sizeof bad_table);
        ((uint8_t *)&bad_table)[fuzz_u8(&r) % sizeof bad_table] ^= 0x10u;
        table = &bad_table;
    }
    const int32_t err = mrobs_app_init(&app, table, (flags & 1u) ? NULL : &cfg, now);
    m.config_fault = (err != MROBS_OK);
    FUZZ_REQUIRE(m.config_fault == (table != &mrobs_gains_default), "init %d", (int)err);

    /* documented config handling: out-of-range fields fall back to their defaults */
    mrobs_app_default_config(&def);
    m.cfg = def;
    if (!(flags & 1u)) {
        if (cfg.late_window_steps <= REF_W_MAX) {
            m.cfg.late_window_steps = cfg.late_window_steps;
        }
        if (cfg.warmup_samples <= 1000000u) {
            m.cfg.warmup_samples = cfg.warmup_samples;
        }
        if (cfg.max_rx_per_step >= 1u && cfg.max_rx_per_step <= 256u) {
            m.cfg.max_rx_per_step = cfg.max_rx_per_step;
        }
        if (cfg.diag_period_steps >= 1u && cfg.diag_period_steps <= 65535u) {
            m.cfg.diag_period_steps = cfg.diag_period_steps;
        }
        if (cfg.stuck_after_samples == 0u || (cfg.stuck_after_samples >= 2u && cfg.stuck_after_samples <= 65535u)) {
            m.cfg.stuck_after_samples = cfg.stuck_after_samples;
        }
    }
    FUZZ_REQUIRE(memcmp(&app.cfg, &m.cfg, sizeof m.cfg) == 0, "config in effect %u %u %u %u",
                 (unsigned)app.cfg.late_window_steps, (unsigned)app.cfg.warmup_samples,
                 (unsigned)app.cfg.max_rx_per_step, (unsigned)app.cfg.diag_period_steps);
    for (int c = 0; c < 3; ++c) {
        m.ch[c].last_accept_us = now;
    }
    (void)mrobs_observer_init(&m.core, table); /* the model's own core, same table */
    /* long enough to pass the warm-up (2 s or the table's acquisition phase) and run VALID */
    const uint32_t max_steps = app.obs.warmup_samples + STEPS_AFTER_WARMUP;

    while (fuzz_left(&r) && m.steps < max_steps) {
        const uint8_t op = fuzz_u8(&r);
        mrobs_can_frame_t f;
        switch (op & 3u) {
        case 0: {
            static const uint32_t ids[7] = {MROBS_CAN_ACCEL_SPRUNG_FRAME_ID,
                                            MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID,
                                            MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID,
                                            MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID,
                                            MROBS_CAN_OBSERVER_DIAG_FRAME_ID,
                                            0u,
                                            0x7FFu};
            const uint8_t sel = fuzz_u8(&r);
            memset(&f, 0x5A, sizeof f); /* bytes >= len are undefined: not zero */
            f.id = (sel % 8u < 7u) ? ids[sel % 8u] : fuzz_u16(&r);
            const uint8_t len = fuzz_u8(&r);
            f.len = (op & 4u) ? mrobs_can_dlc_to_len(len) : len;
            f.flags = (uint8_t)(sel >> 5);
            for (uint32_t i = 0; i < f.len && i < MROBS_CAN_MAX_DATA; ++i) {
                f.data[i] = fuzz_u8(&r);
            }
            now += dt_us(fuzz_u8(&r));
            codec_check(&f);
            rx_and_check(&app, &m, &f, now);
            break;
        }
        case 1: {
            const int c = fuzz_u8(&r) % 3u;
            const uint16_t raw = fuzz_u16(&r);
            const uint8_t aux = fuzz_u8(&r);
            if (op & 0x10u) {
                m.ch[c].tx_counter = aux & 0x0Fu; /* 15 included: an invalid counter */
            }
            build_frame(&m, c, raw, (uint8_t)(aux >> 4), &f);
            if (op & 0x04u) {
                f.id = k_id[(c + 1 + ((aux >> 6) & 1u)) % 3]; /* right payload, wrong CAN id */
            }
            if (op & 0x08u) {
                static const uint8_t lens[4] = {3u, 5u, 8u, 0u};
                f.len = lens[(aux >> 6) & 3u];
            }
            if (op & 0x20u) {
                f.data[0] ^= (uint8_t)(1u << ((aux >> 1) & 7u));
            }
            now += dt_us(fuzz_u8(&r));
            rx_and_check(&app, &m, &f, now);
            break;
        }
        case 2:
            now += dt_us(fuzz_u8(&r));
            step_and_check(&app, &m, now);
            break;
        default: {
            const uint16_t raw_s = fuzz_u16(&r), raw_u = fuzz_u16(&r), raw_c = fuzz_u16(&r);
            for (uint32_t k = 0; k <= (uint32_t)(op >> 2) && m.steps < max_steps; ++k) {
                /* a slowly varying sample so the estimator does not sit at a fixed point */
                build_frame(&m, 0, (uint16_t)(raw_s + 37u * k), 0u, &f);
                rx_and_check(&app, &m, &f, now);
                build_frame(&m, 1, (uint16_t)(raw_u - 11u * k), 0u, &f);
                rx_and_check(&app, &m, &f, now);
                build_frame(&m, 2, raw_c, 0u, &f);
                rx_and_check(&app, &m, &f, now);
                now += 1000u;
                step_and_check(&app, &m, now);
            }
            break;
        }
        }
    }
    return 0;
}
