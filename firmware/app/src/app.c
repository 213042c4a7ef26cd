/* mrobs ECU application: the 1 kHz observer task. See mrobs/app.h. */
#include "mrobs/app.h"

#include <stddef.h>
#include <string.h>

#include "mrobs/can_msgs.h"

#define DEFAULT_LATE_WINDOW_STEPS MROBS_APP_LATE_WINDOW_MAX
#define DEFAULT_WARMUP_SAMPLES 0u /* the core's own warm-up (MROBS_F_WARMUP) applies */
#define DEFAULT_MAX_RX_PER_STEP 16u
#define DEFAULT_DIAG_PERIOD_STEPS                                                                            \
    (MROBS_CAN_OBSERVER_DIAG_CYCLE_TIME_MS / MROBS_CAN_OBSERVER_OUTPUT_CYCLE_TIME_MS)
#define DEFAULT_STUCK_AFTER_SAMPLES 20u

/* Physical ranges of the output signals (DBC: raw int16 times the factor). Values are clipped
 * to these before encoding: a cast of an out-of-range double to int16 would be undefined. */
#define REL_VELOCITY_MIN_MPS (-3.2768f)
#define REL_VELOCITY_MAX_MPS (3.2767f)
#define REL_DISPLACEMENT_MIN_M (-0.32768f)
#define REL_DISPLACEMENT_MAX_M (0.32767f)

#define SAMPLE_COUNTER_NONE 15u

static const mrobs_e2e_config_t *channel_cfg(uint32_t ch)
{
    switch (ch) {
    case MROBS_APP_CH_SPRUNG:
        return &mrobs_can_e2e_accel_sprung;
    case MROBS_APP_CH_UNSPRUNG:
        return &mrobs_can_e2e_accel_unsprung;
    default:
        return &mrobs_can_e2e_damper_current_cmd;
    }
}

static uint32_t sat_add_u32(uint32_t a, uint32_t b)
{
    return (a > (UINT32_MAX - b)) ? UINT32_MAX : (a + b);
}

static uint16_t sat_u16(uint32_t v)
{
    return (v > 0xFFFFu) ? (uint16_t)0xFFFFu : (uint16_t)v;
}

static uint8_t sat_u8(uint32_t v)
{
    return (v > 0xFFu) ? (uint8_t)0xFFu : (uint8_t)v;
}

/* 1 when any bit of mask is set in word, else 0: a DBC one-bit signal (MISRA 10.5: no cast of a
 * boolean to an integer type). */
static uint8_t bit_u8(uint32_t word, uint32_t mask)
{
    return ((word & mask) != 0u) ? 1u : 0u;
}

/* Clip to [lo, hi]; NaN (never produced by the core, but cheap to guard) becomes 0. */
static float clip(float v, float lo, float hi, uint32_t *clipped)
{
    uint32_t bits;
    (void)memcpy(&bits, &v, sizeof(bits));
    if ((bits & 0x7F800000u) == 0x7F800000u) { /* NaN or Inf */
        *clipped = 1u;
        return 0.0f;
    }
    if (v < lo) {
        *clipped = 1u;
        return lo;
    }
    if (v > hi) {
        *clipped = 1u;
        return hi;
    }
    return v;
}

void mrobs_app_default_config(mrobs_app_config_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    cfg->late_window_steps = DEFAULT_LATE_WINDOW_STEPS;
    cfg->warmup_samples = DEFAULT_WARMUP_SAMPLES;
    cfg->max_rx_per_step = DEFAULT_MAX_RX_PER_STEP;
    cfg->diag_period_steps = DEFAULT_DIAG_PERIOD_STEPS;
    cfg->stuck_after_samples = DEFAULT_STUCK_AFTER_SAMPLES;
}

int32_t mrobs_app_init(mrobs_app_t *app, const mrobs_gain_table_t *table, const mrobs_app_config_t *cfg,
                       uint32_t now_us)
{
    mrobs_app_config_t def;
    if (app == NULL) {
        return MROBS_ERR_NULL;
    }
    (void)memset(app, 0, sizeof(*app));
    mrobs_app_default_config(&def);
    app->cfg = def;
    if (cfg != NULL) {
        if (cfg->late_window_steps <= MROBS_APP_LATE_WINDOW_MAX) {
            app->cfg.late_window_steps = cfg->late_window_steps;
        }
        if (cfg->warmup_samples <= 1000000u) {
            app->cfg.warmup_samples = cfg->warmup_samples;
        }
        if ((cfg->max_rx_per_step >= 1u) && (cfg->max_rx_per_step <= 256u)) {
            app->cfg.max_rx_per_step = cfg->max_rx_per_step;
        }
        if ((cfg->diag_period_steps >= 1u) && (cfg->diag_period_steps <= 65535u)) {
            app->cfg.diag_period_steps = cfg->diag_period_steps;
        }
        if ((cfg->stuck_after_samples == 0u) ||
            ((cfg->stuck_after_samples >= 2u) && (cfg->stuck_after_samples <= 65535u))) {
            app->cfg.stuck_after_samples = cfg->stuck_after_samples;
        }
    }
    for (uint32_t c = 0u; c < MROBS_APP_N_CH; ++c) {
        mrobs_e2e_rx_init(&app->ch[c].e2e, now_us);
    }
    app->start_us = now_us;
    app->init_error = mrobs_observer_init(&app->obs, table);
    return app->init_error;
}

static int32_t channel_of_id(uint32_t id)
{
    switch (id) {
    case MROBS_CAN_ACCEL_SPRUNG_FRAME_ID:
        return (int32_t)MROBS_APP_CH_SPRUNG;
    case MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID:
        return (int32_t)MROBS_APP_CH_UNSPRUNG;
    case MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID:
        return (int32_t)MROBS_APP_CH_CURRENT;
    default:
        return -1;
    }
}

/* Decode an E2E-accepted frame of channel ch into (value, sensor status). 0 on success. */
static int32_t decode(uint32_t ch, const uint8_t *data, uint32_t len, float *value, uint8_t *status)
{
    if (ch == MROBS_APP_CH_SPRUNG) {
        struct mrobs_can_accel_sprung_t m;
        if (mrobs_can_accel_sprung_unpack(&m, data, len) != 0) {
            return -1;
        }
        *value = (float)mrobs_can_accel_sprung_accel_decode(m.accel);
        /* A raw value at either end of the field is the sensor's saturation code. */
        *status = ((m.accel == INT16_MIN) || (m.accel == INT16_MAX))
                      ? (uint8_t)MROBS_CAN_ACCEL_SPRUNG_SENSOR_STATUS_SATURATED_CHOICE
                      : m.sensor_status;
        return 0;
    }
    if (ch == MROBS_APP_CH_UNSPRUNG) {
        struct mrobs_can_accel_unsprung_t m;
        if (mrobs_can_accel_unsprung_unpack(&m, data, len) != 0) {
            return -1;
        }
        *value = (float)mrobs_can_accel_unsprung_accel_decode(m.accel);
        *status = ((m.accel == INT16_MIN) || (m.accel == INT16_MAX))
                      ? (uint8_t)MROBS_CAN_ACCEL_UNSPRUNG_SENSOR_STATUS_SATURATED_CHOICE
                      : m.sensor_status;
        return 0;
    }
    {
        struct mrobs_can_damper_current_cmd_t m;
        if (mrobs_can_damper_current_cmd_unpack(&m, data, len) != 0) {
            return -1;
        }
        *value = (float)mrobs_can_damper_current_cmd_current_decode(m.current);
        *status = 0u;
        return 0;
    }
}

/* Signed distance a - b of two sample numbers (wrap-safe for |a - b| < 2^31). */
static int32_t seq_diff(uint32_t a, uint32_t b)
{
    const uint32_t d = a - b;
    const uint32_t back = (~d) + 1u; /* b - a when a is behind */
    if (d <= (uint32_t)INT32_MAX) {
        return (int32_t)d;
    }
    return (back >= 0x80000000u) ? INT32_MIN : -(int32_t)back;
}

/* Give an accepted accelerometer frame its sample number and slot (app.h, "Sample numbers").
 * Called before the channel's counter/have_value are updated to this frame. A stale frame (its
 * sample already final) is dropped: its period ran gap-filled, and using it as a newer sample
 * would run the core ahead of the sensor; after MROBS_APP_LATE_WINDOW_MAX stale frames in a
 * row the channel is late for good and is resynchronised (its frames relabelled as current). */
static void store_sample(mrobs_app_t *app, uint32_t ch, uint8_t counter, float value, uint8_t status)
{
    mrobs_app_channel_t *c = &app->ch[ch];
    uint32_t seq = app->run_seq;
    uint32_t resync = 1u;
    if ((c->have_value != 0u) && (c->seq_broken == 0u)) {
        const uint32_t delta =
            ((uint32_t)counter + MROBS_E2E_COUNTER_MODULO - (uint32_t)c->counter) % MROBS_E2E_COUNTER_MODULO;
        const int32_t behind = seq_diff(app->run_seq, c->last_seq);
        /* within the window + 1 the 4-bit counter cannot alias (a frame is never 5 or more
         * samples ahead of the core, so the true step stays below 15) */
        if ((behind <= ((int32_t)MROBS_APP_LATE_WINDOW_MAX + 1)) && (delta != 0u)) {
            const uint32_t s = c->last_seq + delta;
            const int32_t from_commit = seq_diff(s, app->commit_seq);
            if (from_commit < 0) {
                app->stats.stale_samples = sat_add_u32(app->stats.stale_samples, 1u);
                if (c->stale_run < MROBS_APP_LATE_WINDOW_MAX) {
                    c->stale_run = (uint8_t)(c->stale_run + 1u);
                    c->last_seq = s;
                    return;
                }
            } else if (from_commit >= (int32_t)MROBS_APP_SLOTS) {
                /* too far ahead of the core to keep: taken as the newest sample */
            } else {
                seq = s;
                resync = 0u;
            }
        }
    }
    c->stale_run = 0u;
    c->seq_broken = 0u;
    if (resync != 0u) {
        /* the next sample the core runs; this channel's kept future samples are void */
        for (uint32_t k = 0u; k < MROBS_APP_SLOTS; ++k) {
            mrobs_app_sample_t *o = &app->sample[ch][k];
            if ((o->present != 0u) && (seq_diff(o->seq, seq) >= 0)) {
                o->present = 0u;
            }
        }
        app->stats.resyncs = sat_add_u32(app->stats.resyncs, 1u);
        c->anchor_seq = seq;
        c->anchor_pending = 1u;
    }
    {
        mrobs_app_sample_t *sl = &app->sample[ch][seq % MROBS_APP_SLOTS];
        sl->seq = seq;
        sl->value_mps2 = value;
        sl->sensor_status = status;
        sl->counter = counter;
        sl->present = 1u;
    }
    c->last_seq = seq;
    if ((seq_diff(seq, app->commit_seq) >= 0) && (seq_diff(seq, app->run_seq) < 0)) {
        app->rerun_needed = 1u; /* a step already ran without this frame */
        app->stats.late_samples = sat_add_u32(app->stats.late_samples, 1u);
    }
}

void mrobs_app_rx_frame(mrobs_app_t *app, const mrobs_can_frame_t *frame, uint32_t now_us)
{
    int32_t ch;
    mrobs_app_channel_t *c;
    mrobs_e2e_status_t st;
    float value = 0.0f;
    uint8_t sensor_status = 0u;
    if ((app == NULL) || (frame == NULL)) {
        return;
    }
    app->stats.rx_frames = sat_add_u32(app->stats.rx_frames, 1u);
    ch = channel_of_id(frame->id);
    if (ch < 0) {
        app->stats.rx_ignored = sat_add_u32(app->stats.rx_ignored, 1u);
        return;
    }
    c = &app->ch[ch];
    st = mrobs_e2e_check(channel_cfg((uint32_t)ch), &c->e2e, frame->data, frame->len, now_us);
    if (mrobs_e2e_accepted(st) == 0) {
        c->e2e_error = 1u;
        if ((st == MROBS_E2E_WRONG_SEQUENCE) || (st == MROBS_E2E_REPEATED)) {
            /* the counter counts messages, not samples: a node that repeated a message, or
             * jumped, may carry its next sample under any counter; resync on the next */
            c->seq_broken = 1u;
        }
        return;
    }
    if (decode((uint32_t)ch, frame->data, frame->len, &value, &sensor_status) != 0) {
        c->e2e_error = 1u; /* cannot happen after a length-checked E2E accept */
        return;
    }
    if ((uint32_t)ch != MROBS_APP_CH_CURRENT) {
        /* stuck monitor: a live sensor's noise changes its raw value from frame to frame */
        uint32_t bits;
        (void)memcpy(&bits, &value, sizeof(bits));
        c->repeats = ((c->have_value != 0u) && (bits == c->value_bits)) ? sat_add_u32(c->repeats, 1u) : 0u;
        c->value_bits = bits;
        if ((app->cfg.stuck_after_samples != 0u) && (c->repeats >= (app->cfg.stuck_after_samples - 1u)) &&
            (sensor_status == 0u)) {
            sensor_status = (uint8_t)MROBS_APP_SENSOR_STUCK;
            app->stats.stuck_samples = sat_add_u32(app->stats.stuck_samples, 1u);
        }
    }
    if ((uint32_t)ch != MROBS_APP_CH_CURRENT) {
        store_sample(app, (uint32_t)ch, (uint8_t)(frame->data[1] & 0x0Fu), value, sensor_status);
    }
    c->value = value;
    c->sensor_status = sensor_status;
    c->counter = (uint8_t)(frame->data[1] & 0x0Fu);
    c->rx_time_us = now_us;
    c->fresh = 1u;
    c->have_value = 1u;
}

uint32_t mrobs_app_fresh_mask(const mrobs_app_t *app)
{
    uint32_t m = 0u;
    if (app == NULL) {
        return 0u;
    }
    for (uint32_t c = 0u; c < MROBS_APP_N_CH; ++c) {
        if (app->ch[c].fresh != 0u) {
            m |= 1u << c;
        }
    }
    return m;
}

static uint32_t app_status(const mrobs_app_t *app, uint32_t core_status)
{
    const uint32_t input_rejected =
        app->out.flags & (MROBS_F_REJ_SPRUNG | MROBS_F_REJ_UNSPRUNG | MROBS_F_REJ_CMD | MROBS_F_REJ_MEAS |
                          MROBS_F_NUMERIC_FAULT);
    if (app->init_error != MROBS_OK) {
        return MROBS_APP_STATUS_CONFIG_FAULT;
    }
    if (core_status == MROBS_STATUS_INVALID) {
        return MROBS_APP_STATUS_INVALID;
    }
    /* a rejected input outranks the warm-up: the flags then say which input */
    if ((core_status == MROBS_STATUS_DEGRADED) && (input_rejected != 0u)) {
        return MROBS_APP_STATUS_DEGRADED;
    }
    /* the core's warm-up after (re)initialisation (it reports DEGRADED with MROBS_F_WARMUP),
     * extended by the application's own warmup_samples if that is longer */
    if (((app->out.flags & MROBS_F_WARMUP) != 0u) ||
        (app->out.samples_since_init <= app->cfg.warmup_samples)) {
        return MROBS_APP_STATUS_INIT;
    }
    if (core_status == MROBS_STATUS_DEGRADED) {
        return MROBS_APP_STATUS_DEGRADED;
    }
    /* The core ran on the command in effect over the last interval (received in the previous
     * step), so it can be VALID while this step's command channel has just timed out: the frame
     * then flags the current input invalid and must not say VALID next to it (found by
     * fuzz_can_rx). */
    if ((app->last.input_flags & (MROBS_APP_IN_SPRUNG_INVALID | MROBS_APP_IN_UNSPRUNG_INVALID |
                                  MROBS_APP_IN_CURRENT_INVALID)) != 0u) {
        return MROBS_APP_STATUS_DEGRADED;
    }
    return MROBS_APP_STATUS_VALID;
}

uint32_t mrobs_app_gap_error_class(float sd_mps)
{
    /* exact comparisons against doubling bounds (no log2f: the class edges are the documented
     * powers of two whatever the libm), at most 15 iterations; NaN fails every "<=" */
    float bound_mps = MROBS_APP_GAP_CLASS0_MPS;
    uint32_t c = 0u;
    while ((c < MROBS_APP_GAP_CLASS_MAX) && !(sd_mps <= bound_mps)) {
        bound_mps *= 2.0f;
        ++c;
    }
    return c;
}

static void build_output(mrobs_app_t *app, uint32_t sample_counter, mrobs_can_frame_t *f)
{
    struct mrobs_can_observer_output_t m;
    const uint32_t in = app->last.input_flags;
    uint32_t clipped = 0u;
    const float v = clip(app->out.v_rel_mps, REL_VELOCITY_MIN_MPS, REL_VELOCITY_MAX_MPS, &clipped);
    const float x1 = clip(app->out.x[MROBS_X_X1], REL_DISPLACEMENT_MIN_M, REL_DISPLACEMENT_MAX_M, &clipped);
    if (clipped != 0u) {
        app->last.input_flags |= MROBS_APP_IN_OUTPUT_CLIPPED;
    }
    (void)mrobs_can_observer_output_init(&m);
    m.status = (uint8_t)app->last.status;
    m.rel_velocity = mrobs_can_observer_output_rel_velocity_encode((double)v);
    m.rel_displacement = mrobs_can_observer_output_rel_displacement_encode((double)x1);
    m.sprung_invalid = bit_u8(in, MROBS_APP_IN_SPRUNG_INVALID);
    m.unsprung_invalid = bit_u8(in, MROBS_APP_IN_UNSPRUNG_INVALID);
    m.current_invalid = bit_u8(in, MROBS_APP_IN_CURRENT_INVALID);
    m.sprung_e2e_error = bit_u8(in, MROBS_APP_IN_SPRUNG_E2E_ERROR);
    m.unsprung_e2e_error = bit_u8(in, MROBS_APP_IN_UNSPRUNG_E2E_ERROR);
    m.current_e2e_error = bit_u8(in, MROBS_APP_IN_CURRENT_E2E_ERROR);
    m.sensor_fault = bit_u8(in, MROBS_APP_IN_SENSOR_FAULT);
    m.output_clipped = bit_u8(clipped, UINT32_MAX);
    m.sample_counter = (uint8_t)sample_counter;
    m.gap_error_class = (uint8_t)mrobs_app_gap_error_class(app->out.gap_error_sd_mps);
    (void)memset(f, 0, sizeof(*f));
    f->id = MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID;
    f->len = (uint8_t)MROBS_CAN_OBSERVER_OUTPUT_LENGTH;
    f->flags =
        (uint8_t)(MROBS_CAN_FLAG_FD | ((MROBS_CAN_OBSERVER_OUTPUT_BRS != 0u) ? MROBS_CAN_FLAG_BRS : 0u));
    (void)mrobs_can_observer_output_pack(f->data, &m, sizeof(f->data));
    (void)mrobs_e2e_protect(&mrobs_can_e2e_observer_output, &app->tx_output, f->data, f->len);
}

static void build_diag(mrobs_app_t *app, uint32_t now_us, mrobs_can_frame_t *f)
{
    struct mrobs_can_observer_diag_t m;
    const mrobs_e2e_rx_t *s = &app->ch[MROBS_APP_CH_SPRUNG].e2e;
    const mrobs_e2e_rx_t *u = &app->ch[MROBS_APP_CH_UNSPRUNG].e2e;
    const mrobs_e2e_rx_t *c = &app->ch[MROBS_APP_CH_CURRENT].e2e;
    (void)mrobs_can_observer_diag_init(&m);
    m.status = (uint8_t)app->last.status;
    m.sprung_crc_errors = sat_u16(sat_add_u32(s->crc_errors, s->length_errors));
    m.sprung_seq_errors = sat_u16(sat_add_u32(s->repeated, s->wrong_sequence));
    m.sprung_lost = sat_u16(s->lost);
    m.sprung_timeouts = sat_u8(s->timeouts);
    m.unsprung_crc_errors = sat_u16(sat_add_u32(u->crc_errors, u->length_errors));
    m.unsprung_seq_errors = sat_u16(sat_add_u32(u->repeated, u->wrong_sequence));
    m.unsprung_lost = sat_u16(u->lost);
    m.unsprung_timeouts = sat_u8(u->timeouts);
    m.current_crc_errors = sat_u16(sat_add_u32(c->crc_errors, c->length_errors));
    m.current_seq_errors = sat_u16(sat_add_u32(c->repeated, c->wrong_sequence));
    m.current_lost = sat_u16(c->lost);
    m.current_timeouts = sat_u8(c->timeouts);
    m.rejected_samples = sat_u16(app->stats.rejected_samples);
    m.deadline_misses = sat_u16(app->stats.platform_deadline_misses);
    m.rx_drops = sat_u16(app->stats.platform_rx_drops);
    m.tx_errors = sat_u8(app->stats.tx_errors);
    m.bus_off_events = sat_u8(app->stats.platform_bus_off_events);
    m.uptime_s = (uint8_t)(((now_us - app->start_us) / 1000000u) & 0xFFu);
    (void)memset(f, 0, sizeof(*f));
    f->id = MROBS_CAN_OBSERVER_DIAG_FRAME_ID;
    f->len = (uint8_t)MROBS_CAN_OBSERVER_DIAG_LENGTH;
    f->flags = (uint8_t)(MROBS_CAN_FLAG_FD | ((MROBS_CAN_OBSERVER_DIAG_BRS != 0u) ? MROBS_CAN_FLAG_BRS : 0u));
    (void)mrobs_can_observer_diag_pack(f->data, &m, sizeof(f->data));
    (void)mrobs_e2e_protect(&mrobs_can_e2e_observer_diag, &app->tx_diag, f->data, f->len);
}

/* The first sample not yet received or known lost on both accelerometers (the complete head),
 * as a distance from commit_seq, at least 0. A channel that never delivered holds it at 0. */
static int32_t complete_head(const mrobs_app_t *app)
{
    int32_t h = INT32_MAX;
    for (uint32_t c = 0u; c < MROBS_APP_N_ACCEL; ++c) {
        const mrobs_app_channel_t *ch = &app->ch[c];
        int32_t hc = 0;
        if (ch->have_value != 0u) {
            hc = seq_diff(ch->last_seq, app->commit_seq) + 1;
        }
        if (hc < h) {
            h = hc;
        }
    }
    return (h > 0) ? h : 0;
}

/* One core step for sample seq with what has arrived of it and the given command; returns
 * the MROBS_APP_IN_* flags of that step and leaves the sprung counter in *sample_counter. */
static uint32_t core_step(mrobs_app_t *app, uint32_t seq, float cmd_A, uint32_t cmd_ok,
                          uint32_t *sample_counter)
{
    mrobs_input_t in;
    uint32_t valid = cmd_ok;
    uint32_t flags = 0u;
    float a[MROBS_APP_N_ACCEL] = {0.0f, 0.0f};
    *sample_counter = SAMPLE_COUNTER_NONE;
    for (uint32_t c = 0u; c < MROBS_APP_N_ACCEL; ++c) {
        const mrobs_app_sample_t *sl = &app->sample[c][seq % MROBS_APP_SLOTS];
        /* an input the step does not have is passed as 0 with its flag off (the core reads
         * no value whose flag is off) */
        if ((sl->present != 0u) && (sl->seq == seq)) {
            a[c] = sl->value_mps2;
            if (c == MROBS_APP_CH_SPRUNG) {
                *sample_counter = sl->counter;
            }
            if (sl->sensor_status == 0u) {
                valid |= (c == MROBS_APP_CH_SPRUNG) ? MROBS_IN_SPRUNG_OK : MROBS_IN_UNSPRUNG_OK;
            } else {
                flags |= MROBS_APP_IN_SENSOR_FAULT;
            }
        }
    }
    in.accel_sprung_mps2 = a[MROBS_APP_CH_SPRUNG];
    in.accel_unsprung_mps2 = a[MROBS_APP_CH_UNSPRUNG];
    in.current_cmd_A = cmd_A;
    in.current_meas_A = 0.0f;
    in.valid_flags = valid;
    (void)mrobs_observer_step(&app->obs, &in, &app->out);
    if (((valid & MROBS_IN_SPRUNG_OK) == 0u) || ((app->out.flags & MROBS_F_REJ_SPRUNG) != 0u)) {
        flags |= MROBS_APP_IN_SPRUNG_INVALID;
    }
    if (((valid & MROBS_IN_UNSPRUNG_OK) == 0u) || ((app->out.flags & MROBS_F_REJ_UNSPRUNG) != 0u)) {
        flags |= MROBS_APP_IN_UNSPRUNG_INVALID;
    }
    if ((app->out.flags & MROBS_F_REJ_CMD) != 0u) {
        flags |= MROBS_APP_IN_CURRENT_INVALID;
    }
    app->last.valid_flags = valid;
    app->last.seq = seq;
    app->last.core_steps += 1u;
    app->stats.core_steps = sat_add_u32(app->stats.core_steps, 1u);
    return flags;
}

/* Anchor the channels resynchronised since the last tick (app.h "Sample numbers"): the newest
 * frame becomes run_seq, the frames numbered after the resynchronised one move back with it. */
static void anchor_resynced(mrobs_app_t *app)
{
    for (uint32_t c = 0u; c < MROBS_APP_N_ACCEL; ++c) {
        mrobs_app_channel_t *ch = &app->ch[c];
        const int32_t ahead = seq_diff(ch->last_seq, app->run_seq);
        if ((ch->anchor_pending != 0u) && (ahead > 0)) {
            mrobs_app_sample_t moved[MROBS_APP_SLOTS];
            uint32_t n = 0u;
            for (uint32_t k = 0u; k < MROBS_APP_SLOTS; ++k) {
                mrobs_app_sample_t *sl = &app->sample[c][k];
                if ((sl->present != 0u) && (seq_diff(sl->seq, ch->anchor_seq) >= 0)) {
                    moved[n] = *sl;
                    moved[n].seq = sl->seq - (uint32_t)ahead;
                    ++n;
                    sl->present = 0u;
                }
            }
            for (uint32_t i = 0u; i < n; ++i) {
                if (seq_diff(moved[i].seq, app->commit_seq) < 0) {
                    app->stats.stale_samples = sat_add_u32(app->stats.stale_samples, 1u);
                } else {
                    if (seq_diff(moved[i].seq, app->run_seq) < 0) {
                        app->rerun_needed = 1u;
                        app->stats.late_samples = sat_add_u32(app->stats.late_samples, 1u);
                    }
                    app->sample[c][moved[i].seq % MROBS_APP_SLOTS] = moved[i];
                }
            }
            ch->last_seq = app->run_seq;
        }
        ch->anchor_pending = 0u;
    }
}

/* Step 3 of the tick (app.h, mrobs_app_step): bring the core along the sample timeline.
 * Returns the OR of the MROBS_APP_IN_* flags of the new core steps and of the last one. */
static uint32_t run_samples(mrobs_app_t *app, float cmd_now_A, uint32_t cmd_now_ok, uint32_t *sample_counter)
{
    const int32_t head = complete_head(app);
    const int32_t run = seq_diff(app->run_seq, app->commit_seq);        /* speculative steps, 0..W+1 */
    const int32_t last_head = seq_diff(app->head_seq, app->commit_seq); /* may be < 0 after a commit */
    int32_t target;
    int32_t from = run;
    uint32_t flags = 0u;
    uint32_t rerun = app->rerun_needed;
    if ((head > 0) && (head > last_head)) {
        /* new complete samples: follow them (the speculative steps beyond them are dropped) */
        target =
            (head < (int32_t)MROBS_APP_MAX_STEPS_PER_TICK) ? head : (int32_t)MROBS_APP_MAX_STEPS_PER_TICK;
        if (target < run) {
            rerun = 1u; /* head > 0, so at least one step runs from the snapshot */
        }
        app->head_seq = app->commit_seq + (uint32_t)target;
    } else {
        /* nothing new is complete: one step ahead on what there is of the next sample */
        target = run + 1;
    }
    if (run == 0) {
        if (head < target) {
            app->snapshot = app->obs; /* a speculative step will run: keep the final state */
        }
    } else if (rerun != 0u) {
        app->obs = app->snapshot;
        from = 0;
    } else {
        /* the speculative steps stand as they ran */
    }
    for (int32_t k = from; (k < target) && (k < (int32_t)MROBS_APP_MAX_STEPS_PER_TICK); ++k) {
        float cmd_A = cmd_now_A;
        uint32_t cmd_ok = cmd_now_ok;
        if (k < run) {
            cmd_A = app->spec_cmd_A[k]; /* a re-run keeps the command the step first ran with */
            cmd_ok = app->spec_cmd_ok[k];
            app->stats.replayed_steps = sat_add_u32(app->stats.replayed_steps, 1u);
        } else if (k <= (int32_t)MROBS_APP_LATE_WINDOW_MAX) {
            app->spec_cmd_A[k] = cmd_A;
            app->spec_cmd_ok[k] = cmd_ok;
        } else {
            /* beyond the window: final before the tick ends, never re-run */
        }
        {
            const uint32_t f = core_step(app, app->commit_seq + (uint32_t)k, cmd_A, cmd_ok, sample_counter);
            /* a re-run reports nothing new (its inputs only got more complete): the flags are
             * those of the new samples and of the sample the estimate now stands at */
            if ((k >= run) || (k == (target - 1))) {
                flags |= f;
            }
        }
    }
    app->run_seq = app->commit_seq + (uint32_t)target;
    app->rerun_needed = 0u;
    /* final when every sample run is complete, or the window is full */
    if ((head >= target) || (target > (int32_t)app->cfg.late_window_steps)) {
        app->commit_seq = app->run_seq;
    }
    return flags;
}

uint32_t mrobs_app_step(mrobs_app_t *app, uint32_t now_us, mrobs_can_frame_t *out_frame,
                        mrobs_can_frame_t *diag_frame)
{
    uint32_t flags = 0u;
    uint32_t fresh = 0u;
    uint32_t sample_counter = SAMPLE_COUNTER_NONE;
    uint32_t diag = 0u;
    float cmd_A;
    uint32_t cmd_ok;
    if ((app == NULL) || (out_frame == NULL)) {
        return 0u;
    }
    /* 1. timeouts */
    for (uint32_t c = 0u; c < MROBS_APP_N_CH; ++c) {
        app->ch[c].timed_out = (uint8_t)mrobs_e2e_update_timeout(channel_cfg(c), &app->ch[c].e2e, now_us);
        if (app->ch[c].fresh != 0u) {
            fresh |= 1u << c;
        }
    }
    /* 2. the command: a held value, valid while its channel is not timed out */
    const uint32_t cmd_ok_now =
        ((app->ch[MROBS_APP_CH_CURRENT].have_value != 0u) && (app->ch[MROBS_APP_CH_CURRENT].timed_out == 0u))
            ? MROBS_IN_CMD_OK
            : 0u;
    /* The core gets the command in effect over the interval ending now: the one received in the
     * previous step (the first time there is none, the current one). */
    if (app->cmd_in_effect_ok != 0u) {
        cmd_ok = MROBS_IN_CMD_OK;
        cmd_A = app->cmd_in_effect_A;
    } else {
        cmd_ok = cmd_ok_now;
        cmd_A = app->ch[MROBS_APP_CH_CURRENT].value;
    }

    /* 3. the core, along the sample timeline */
    app->last.core_steps = 0u;
    anchor_resynced(app);
    flags = run_samples(app, cmd_A, cmd_ok, &sample_counter);
    if (app->last.core_steps == 0u) {
        /* the speculative steps became final as they ran: the estimate is the last one sent */
        flags = app->last.input_flags &
                (MROBS_APP_IN_SPRUNG_INVALID | MROBS_APP_IN_UNSPRUNG_INVALID | MROBS_APP_IN_SENSOR_FAULT);
        sample_counter = app->last_sample_counter;
    }
    app->last_sample_counter = sample_counter;
    app->cmd_in_effect_A = app->ch[MROBS_APP_CH_CURRENT].value;
    app->cmd_in_effect_ok = cmd_ok_now;

    if (cmd_ok_now == 0u) {
        flags |= MROBS_APP_IN_CURRENT_INVALID;
    }
    if (app->ch[MROBS_APP_CH_SPRUNG].e2e_error != 0u) {
        flags |= MROBS_APP_IN_SPRUNG_E2E_ERROR;
    }
    if (app->ch[MROBS_APP_CH_UNSPRUNG].e2e_error != 0u) {
        flags |= MROBS_APP_IN_UNSPRUNG_E2E_ERROR;
    }
    if (app->ch[MROBS_APP_CH_CURRENT].e2e_error != 0u) {
        flags |= MROBS_APP_IN_CURRENT_E2E_ERROR;
    }
    if ((flags & (MROBS_APP_IN_SPRUNG_INVALID | MROBS_APP_IN_UNSPRUNG_INVALID |
                  MROBS_APP_IN_CURRENT_INVALID)) != 0u) {
        app->stats.rejected_samples = sat_add_u32(app->stats.rejected_samples, 1u);
    }
    app->stats.steps = sat_add_u32(app->stats.steps, 1u);
    app->last.input_flags = flags;
    app->last.fresh_mask = fresh;
    app->last.status = app_status(app, app->out.status);

    /* 4. frames */
    build_output(app, sample_counter, out_frame);
    for (uint32_t c = 0u; c < MROBS_APP_N_CH; ++c) {
        app->ch[c].fresh = 0u;
        app->ch[c].e2e_error = 0u;
    }
    if ((diag_frame != NULL) && ((app->stats.steps % app->cfg.diag_period_steps) == 0u)) {
        build_diag(app, now_us, diag_frame);
        diag = 1u;
    }
    app->last.diag_sent = diag;
    return diag;
}

void mrobs_app_task(mrobs_app_t *app, const mrobs_app_port_t *port)
{
    mrobs_can_frame_t f;
    mrobs_can_frame_t diag;
    if ((app == NULL) || (port == NULL) || (port->rx_poll == NULL) || (port->tx == NULL) ||
        (port->now_us == NULL)) {
        return;
    }
    for (uint32_t i = 0u; i < app->cfg.max_rx_per_step; ++i) {
        const int32_t r = port->rx_poll(port->ctx, &f);
        if (r < 0) {
            app->stats.rx_driver_errors = sat_add_u32(app->stats.rx_driver_errors, 1u);
            break;
        }
        if (r == 0) {
            break;
        }
        mrobs_app_rx_frame(app, &f, port->now_us(port->ctx));
    }
    {
        const uint32_t now_us = port->now_us(port->ctx);
        const uint32_t have_diag = mrobs_app_step(app, now_us, &f, &diag);
        if (port->tx(port->ctx, &f) < 0) {
            app->stats.tx_errors = sat_add_u32(app->stats.tx_errors, 1u);
        } else {
            app->stats.tx_frames = sat_add_u32(app->stats.tx_frames, 1u);
        }
        if (have_diag != 0u) {
            if (port->tx(port->ctx, &diag) < 0) {
                app->stats.tx_errors = sat_add_u32(app->stats.tx_errors, 1u);
            } else {
                app->stats.tx_frames = sat_add_u32(app->stats.tx_frames, 1u);
            }
        }
    }
}
