/*
 * ECU application behaviour: frames in, ObserverOutput/ObserverDiag frames out.
 *   - nominal inputs -> INIT during warm-up, then VALID, no input flags, output E2E-correct;
 *   - a missing, late, corrupt (bad CRC), repeated or sensor-flagged accel frame -> the step
 *     still runs, the matching *Invalid / *E2eError / SensorFault bit is set, status DEGRADED,
 *     and the next good sample is VALID again;
 *   - all inputs gone -> one output per step regardless (no stall), DEGRADED then INVALID after
 *     the table's invalid_after_samples, timeouts counted in ObserverDiag;
 *   - a current-command timeout -> CurrentInvalid;
 *   - a gain table the core rejects -> CONFIG_FAULT in every output, still one per step;
 *   - mrobs_app_task() with a port: bounded draining under a frame flood, tx errors counted;
 *   - the stuck-sensor monitor: the Nth equal value in a row (N = cfg.stuck_after_samples) and
 *     every further one is SensorFault + *Invalid, the first changed value is good again;
 *   - GapErrorClass: the core's predicted gap error on the log2 scale of the DBC, every frame.
 * Frames are built and read with the cantools-generated code (checked against cantools'
 * Python encoder by test_codec_vectors.py) and the E2E layer (test_can_e2e).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mrobs/app.h"
#include "mrobs/can_msgs.h"
#include "mrobs_gains_default.h"
#include "test_gain_table.h"

static int g_fail;
#define CHECK(cond)                                                                                \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                                 \
            ++g_fail;                                                                              \
        }                                                                                          \
    } while (0)

typedef struct {
    mrobs_e2e_tx_t tx[3];
    mrobs_e2e_rx_t out_rx;
    uint32_t t_us;
} bench_t;

static mrobs_gain_table_t g_table;

static void frame_accel(bench_t *b, uint32_t ch, float a_mps2, uint8_t status, mrobs_can_frame_t *f)
{
    memset(f, 0, sizeof(*f));
    f->flags = MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS;
    if (ch == MROBS_APP_CH_SPRUNG) {
        struct mrobs_can_accel_sprung_t m;
        mrobs_can_accel_sprung_init(&m);
        m.accel = mrobs_can_accel_sprung_accel_encode((double)a_mps2);
        m.sensor_status = status;
        f->id = MROBS_CAN_ACCEL_SPRUNG_FRAME_ID;
        f->len = MROBS_CAN_ACCEL_SPRUNG_LENGTH;
        mrobs_can_accel_sprung_pack(f->data, &m, sizeof(f->data));
        mrobs_e2e_protect(&mrobs_can_e2e_accel_sprung, &b->tx[ch], f->data, f->len);
    } else {
        struct mrobs_can_accel_unsprung_t m;
        mrobs_can_accel_unsprung_init(&m);
        m.accel = mrobs_can_accel_unsprung_accel_encode((double)a_mps2);
        m.sensor_status = status;
        f->id = MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID;
        f->len = MROBS_CAN_ACCEL_UNSPRUNG_LENGTH;
        mrobs_can_accel_unsprung_pack(f->data, &m, sizeof(f->data));
        mrobs_e2e_protect(&mrobs_can_e2e_accel_unsprung, &b->tx[ch], f->data, f->len);
    }
}

static void frame_current(bench_t *b, float i_A, mrobs_can_frame_t *f)
{
    struct mrobs_can_damper_current_cmd_t m;
    memset(f, 0, sizeof(*f));
    mrobs_can_damper_current_cmd_init(&m);
    m.current = mrobs_can_damper_current_cmd_current_encode((double)i_A);
    f->id = MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID;
    f->len = MROBS_CAN_DAMPER_CURRENT_CMD_LENGTH;
    f->flags = MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS;
    mrobs_can_damper_current_cmd_pack(f->data, &m, sizeof(f->data));
    mrobs_e2e_protect(&mrobs_can_e2e_damper_current_cmd, &b->tx[2], f->data, f->len);
}

/* Input selection for one sample. */
enum { IN_ALL = 0, IN_NO_SPRUNG = 1, IN_NO_UNSPRUNG = 2, IN_NO_CURRENT = 4, IN_NONE = 7 };

typedef struct {
    struct mrobs_can_observer_output_t o;
    mrobs_e2e_status_t e2e;
    uint32_t diag;
    struct mrobs_can_observer_diag_t d;
} result_t;

/* Deliver the selected inputs at t, step at t + 200 us, decode the output. */
static result_t run_sample(bench_t *b, mrobs_app_t *app, int omit, float as, float au, float i_A)
{
    mrobs_can_frame_t f, out, diag;
    result_t r;
    memset(&r, 0, sizeof(r));
    b->t_us += 1000u;
    /* an omitted frame is still sent by its node (its counter advances) but lost on the bus */
    frame_current(b, i_A, &f);
    if ((omit & IN_NO_CURRENT) == 0) {
        mrobs_app_rx_frame(app, &f, b->t_us);
    }
    frame_accel(b, MROBS_APP_CH_SPRUNG, as, 0u, &f);
    if ((omit & IN_NO_SPRUNG) == 0) {
        mrobs_app_rx_frame(app, &f, b->t_us + 50u);
    }
    frame_accel(b, MROBS_APP_CH_UNSPRUNG, au, 0u, &f);
    if ((omit & IN_NO_UNSPRUNG) == 0) {
        mrobs_app_rx_frame(app, &f, b->t_us + 60u);
    }
    r.diag = mrobs_app_step(app, b->t_us + 200u, &out, &diag);
    CHECK(out.id == MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID);
    CHECK(out.len == MROBS_CAN_OBSERVER_OUTPUT_LENGTH);
    CHECK(out.flags == (MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS));
    r.e2e = mrobs_e2e_check(&mrobs_can_e2e_observer_output, &b->out_rx, out.data, out.len,
                            b->t_us + 200u);
    CHECK(mrobs_e2e_accepted(r.e2e));
    CHECK(mrobs_can_observer_output_unpack(&r.o, out.data, out.len) == 0);
    if (r.diag != 0u) {
        CHECK(diag.id == MROBS_CAN_OBSERVER_DIAG_FRAME_ID && diag.len == 32u);
        CHECK(mrobs_e2e_crc(MROBS_CAN_OBSERVER_DIAG_E2E_DATA_ID, diag.data, diag.len) == diag.data[0]);
        CHECK(mrobs_can_observer_diag_unpack(&r.d, diag.data, diag.len) == 0);
    }
    return r;
}

static uint32_t in_bits(const struct mrobs_can_observer_output_t *o)
{
    return (uint32_t)o->sprung_invalid | ((uint32_t)o->unsprung_invalid << 1) |
           ((uint32_t)o->current_invalid << 2) | ((uint32_t)o->sprung_e2e_error << 3) |
           ((uint32_t)o->unsprung_e2e_error << 4) | ((uint32_t)o->current_e2e_error << 5) |
           ((uint32_t)o->sensor_fault << 6) | ((uint32_t)o->output_clipped << 7);
}

static void setup(bench_t *b, mrobs_app_t *app, uint32_t warmup)
{
    mrobs_app_config_t cfg;
    memset(b, 0, sizeof(*b));
    b->t_us = 5000000u;
    mrobs_e2e_rx_init(&b->out_rx, b->t_us);
    mrobs_app_default_config(&cfg);
    cfg.warmup_samples = warmup;
    cfg.stuck_after_samples = 0u; /* these tests hold inputs constant; the monitor has its own test */
    CHECK(mrobs_app_init(app, &g_table, &cfg, b->t_us) == MROBS_OK);
}

static void test_nominal_and_single_faults(void)
{
    static mrobs_app_t app;
    bench_t b;
    result_t r;
    setup(&b, &app, 10u);
    /* the core's warm-up (MROBS_WARMUP_S at Ts) is longer than the app's 10 samples: it decides */
    CHECK(app.obs.warmup_samples == (uint32_t)(MROBS_WARMUP_S / g_table.Ts_s + 0.5f));
    CHECK(app.obs.warmup_samples > 10u);
    for (int k = 0; k < (int)app.obs.warmup_samples; ++k) {
        r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 0.5f);
        if (r.o.status != MROBS_APP_STATUS_INIT) {
            printf("step %d: status %u core %u flags 0x%x in 0x%x\n", k, r.o.status,
                   app.out.status, app.out.flags, in_bits(&r.o));
        }
        CHECK(r.o.status == MROBS_APP_STATUS_INIT);
        CHECK(in_bits(&r.o) == 0u);
        CHECK(r.o.sample_counter == (uint8_t)(k % 15));
    }
    r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 0.5f);
    CHECK(r.o.status == MROBS_APP_STATUS_VALID);
    CHECK(in_bits(&r.o) == 0u);
    CHECK(r.e2e == MROBS_E2E_OK); /* output counter advances by one per step */

    /* missing unsprung frame: this step DEGRADED with UnsprungInvalid, next step VALID */
    r = run_sample(&b, &app, IN_NO_UNSPRUNG, 0.0f, 0.0f, 0.5f);
    CHECK(r.o.status == MROBS_APP_STATUS_DEGRADED);
    CHECK(in_bits(&r.o) == MROBS_APP_IN_UNSPRUNG_INVALID);
    r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 0.5f);
    CHECK(r.o.status == MROBS_APP_STATUS_VALID);
    CHECK(in_bits(&r.o) == 0u);
    /* the lost unsprung counter value shows up as lost in the diag */
    CHECK(app.ch[MROBS_APP_CH_UNSPRUNG].e2e.lost == 1u);

    /* missing sprung frame: SampleCounter NONE */
    r = run_sample(&b, &app, IN_NO_SPRUNG, 0.0f, 0.0f, 0.5f);
    CHECK(r.o.status == MROBS_APP_STATUS_DEGRADED);
    CHECK(in_bits(&r.o) == MROBS_APP_IN_SPRUNG_INVALID);
    CHECK(r.o.sample_counter == 15u);

    /* corrupt sprung frame (bit flip after protection) */
    {
        mrobs_can_frame_t f, out;
        b.t_us += 1000u;
        frame_current(&b, 0.5f, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_SPRUNG, 1.0f, 0u, &f);
        f.data[2] ^= 0x04u;
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_UNSPRUNG, 1.0f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        mrobs_app_step(&app, b.t_us + 200u, &out, NULL);
        CHECK(mrobs_can_observer_output_unpack(&r.o, out.data, out.len) == 0);
        CHECK(r.o.status == MROBS_APP_STATUS_DEGRADED);
        CHECK(in_bits(&r.o) == (MROBS_APP_IN_SPRUNG_INVALID | MROBS_APP_IN_SPRUNG_E2E_ERROR));
        CHECK(app.ch[MROBS_APP_CH_SPRUNG].e2e.crc_errors == 1u);
        mrobs_e2e_check(&mrobs_can_e2e_observer_output, &b.out_rx, out.data, out.len, b.t_us);
    }

    /* repeated sprung frame (the same bytes twice in one period, then nothing new) */
    {
        mrobs_can_frame_t f, out;
        b.t_us += 1000u;
        frame_current(&b, 0.5f, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_SPRUNG, 1.0f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_UNSPRUNG, 1.0f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        mrobs_app_step(&app, b.t_us + 200u, &out, NULL);
        mrobs_e2e_check(&mrobs_can_e2e_observer_output, &b.out_rx, out.data, out.len, b.t_us);
        b.t_us += 1000u;
        frame_current(&b, 0.5f, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        /* replay the previous unsprung... as a repeated sprung we resend the last sprung bytes */
        {
            mrobs_can_frame_t s;
            mrobs_e2e_tx_t saved = b.tx[MROBS_APP_CH_SPRUNG];
            b.tx[MROBS_APP_CH_SPRUNG].counter =
                (uint8_t)((saved.counter + 14u) % 15u); /* same counter as last time */
            frame_accel(&b, MROBS_APP_CH_SPRUNG, 1.0f, 0u, &s);
            /* the copy replaced this sample's frame: the sender's counter has moved on */
            b.tx[MROBS_APP_CH_SPRUNG].counter = (uint8_t)((saved.counter + 1u) % 15u);
            mrobs_app_rx_frame(&app, &s, b.t_us);
        }
        frame_accel(&b, MROBS_APP_CH_UNSPRUNG, 1.0f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        mrobs_app_step(&app, b.t_us + 200u, &out, NULL);
        CHECK(mrobs_can_observer_output_unpack(&r.o, out.data, out.len) == 0);
        CHECK(in_bits(&r.o) == (MROBS_APP_IN_SPRUNG_INVALID | MROBS_APP_IN_SPRUNG_E2E_ERROR));
        CHECK(app.ch[MROBS_APP_CH_SPRUNG].e2e.repeated == 1u);
        mrobs_e2e_check(&mrobs_can_e2e_observer_output, &b.out_rx, out.data, out.len, b.t_us);
    }

    /* after the repeat the sprung channel is resynchronised by its next frame (app.h "Sample
     * numbers": a counter that repeated no longer tells the sample) */
    r = run_sample(&b, &app, IN_ALL, 1.0f, 1.0f, 0.5f);
    CHECK(r.o.status == MROBS_APP_STATUS_VALID && in_bits(&r.o) == 0u);

    /* late: the sprung frame of a sample arrives after its step (the step runs on without it,
     * DEGRADED), before the next one: the next step re-runs the sample with it, VALID */
    {
        mrobs_can_frame_t f, late, out;
        const uint32_t late0 = app.stats.late_samples, replay0 = app.stats.replayed_steps;
        b.t_us += 1000u;
        frame_current(&b, 0.5f, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_SPRUNG, 1.0f, 0u, &late);
        frame_accel(&b, MROBS_APP_CH_UNSPRUNG, 1.0f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        mrobs_app_step(&app, b.t_us + 200u, &out, NULL);
        CHECK(mrobs_can_observer_output_unpack(&r.o, out.data, out.len) == 0);
        CHECK(in_bits(&r.o) == MROBS_APP_IN_SPRUNG_INVALID);
        CHECK(r.o.status == MROBS_APP_STATUS_DEGRADED);
        CHECK(app.last.core_steps == 1u);
        mrobs_e2e_check(&mrobs_can_e2e_observer_output, &b.out_rx, out.data, out.len, b.t_us);
        mrobs_app_rx_frame(&app, &late, b.t_us + 900u);
        CHECK(app.stats.late_samples == late0 + 1u);
        r = run_sample(&b, &app, IN_ALL, 1.0f, 1.0f, 0.5f);
        CHECK(r.o.status == MROBS_APP_STATUS_VALID);
        CHECK(in_bits(&r.o) == 0u);
        CHECK(app.last.core_steps == 2u); /* the late sample re-run, then the new one */
        CHECK(app.stats.replayed_steps == replay0 + 1u);
    }

    /* sensor reports SATURATED */
    {
        mrobs_can_frame_t f, out;
        b.t_us += 1000u;
        frame_current(&b, 0.5f, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_SPRUNG, 1.0f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_UNSPRUNG, 1.0f, 1u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        mrobs_app_step(&app, b.t_us + 200u, &out, NULL);
        CHECK(mrobs_can_observer_output_unpack(&r.o, out.data, out.len) == 0);
        CHECK(in_bits(&r.o) == (MROBS_APP_IN_UNSPRUNG_INVALID | MROBS_APP_IN_SENSOR_FAULT));
        CHECK(r.o.status == MROBS_APP_STATUS_DEGRADED);
        mrobs_e2e_check(&mrobs_can_e2e_observer_output, &b.out_rx, out.data, out.len, b.t_us);
    }

    /* a raw value at the end of the field (sensor saturated at +-33 g) counts as saturated */
    {
        mrobs_can_frame_t f, out;
        b.t_us += 1000u;
        frame_current(&b, 0.5f, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_SPRUNG, 1.0f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_UNSPRUNG, 327.67f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        mrobs_app_step(&app, b.t_us + 200u, &out, NULL);
        CHECK(mrobs_can_observer_output_unpack(&r.o, out.data, out.len) == 0);
        CHECK(in_bits(&r.o) == (MROBS_APP_IN_UNSPRUNG_INVALID | MROBS_APP_IN_SENSOR_FAULT));
        mrobs_e2e_check(&mrobs_can_e2e_observer_output, &b.out_rx, out.data, out.len, b.t_us);
    }
    r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 0.5f);
    CHECK(r.o.status == MROBS_APP_STATUS_VALID);
    CHECK(in_bits(&r.o) == 0u);
}

static void test_inputs_gone(void)
{
    static mrobs_app_t app;
    bench_t b;
    result_t r;
    uint32_t degraded = 0u, invalid = 0u, first_invalid = 0u;
    setup(&b, &app, 0u);
    for (uint32_t k = 0; k <= app.obs.warmup_samples; ++k) {
        r = run_sample(&b, &app, IN_ALL, 0.1f, -0.2f, 1.0f);
        CHECK(r.o.status ==
              (k < app.obs.warmup_samples ? MROBS_APP_STATUS_INIT : MROBS_APP_STATUS_VALID));
    }
    /* all three inputs stop: one output per step, never blocked */
    for (uint32_t k = 1u; k <= 100u; ++k) {
        r = run_sample(&b, &app, IN_NONE, 0.0f, 0.0f, 0.0f);
        CHECK((in_bits(&r.o) & 0x3u) == 0x3u);
        if (r.o.status == MROBS_APP_STATUS_DEGRADED) {
            ++degraded;
            CHECK(invalid == 0u); /* DEGRADED strictly before INVALID */
        } else if (r.o.status == MROBS_APP_STATUS_INVALID) {
            if (invalid == 0u) {
                first_invalid = k;
            }
            ++invalid;
            CHECK(r.o.rel_velocity == 0);
        } else {
            CHECK(0 && "status must be DEGRADED or INVALID without inputs");
        }
        /* the current command is held until its 10 ms timeout */
        CHECK(r.o.current_invalid == (k >= 10u ? 1u : 0u));
    }
    CHECK(app.stats.steps == app.obs.warmup_samples + 1u + 100u);
    /* the core goes INVALID after invalid_after_samples (20) consecutive rejected samples */
    printf("inputs gone: DEGRADED for %u steps, INVALID from step %u\n", degraded, first_invalid);
    CHECK(first_invalid >= 20u && first_invalid <= 21u);
    CHECK(app.ch[MROBS_APP_CH_SPRUNG].e2e.timeouts == 1u);
    CHECK(app.ch[MROBS_APP_CH_CURRENT].e2e.timeouts == 1u);

    /* the next diag frame (every 100 steps) reports them */
    {
        uint32_t got_diag = 0u;
        for (int k = 0; k < 100; ++k) {
            r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 0.5f);
            if (r.diag != 0u) {
                got_diag = 1u;
                CHECK(r.d.sprung_timeouts == 1u);
                CHECK(r.d.unsprung_timeouts == 1u);
                CHECK(r.d.current_timeouts == 1u);
                CHECK(r.d.rejected_samples == 100u);
                CHECK(r.d.sprung_crc_errors == 0u);
            }
        }
        CHECK(got_diag == 1u);
    }
    /* inputs back: the core re-initialised after an outage of a running estimate, so INIT for the
     * outage restart's warm-up (observer.h "Restart after an outage": with a bias state the bias is
     * held and the warm-up is max(warm-up, hold); a 3-state table restarts as after init), then VALID */
    CHECK(r.o.status == MROBS_APP_STATUS_INIT);
    {
        const uint32_t hold = (g_table.n_states == 4u) ? app.obs.restart_hold_samples : 0u;
        CHECK(app.obs.warmup_now_samples == ((hold > app.obs.warmup_samples) ? hold : app.obs.warmup_samples));
    }
    for (uint32_t k = 0; k < app.obs.warmup_now_samples - 100u; ++k) {
        r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 0.5f);
    }
    CHECK(r.o.status == MROBS_APP_STATUS_INIT);
    for (uint32_t k = 0; k < 100u; ++k) {
        r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 0.5f);
    }
    CHECK(r.o.status == MROBS_APP_STATUS_VALID);
    CHECK(app.obs.health.reinits >= 1u);
}

static void test_config_fault(void)
{
    static mrobs_app_t app;
    static mrobs_gain_table_t bad;
    bench_t b;
    result_t r;
    mrobs_app_config_t cfg;
    memcpy(&bad, &g_table, sizeof(bad));
    bad.crc32 ^= 1u;
    memset(&b, 0, sizeof(b));
    mrobs_app_default_config(&cfg);
    CHECK(mrobs_app_init(&app, &bad, &cfg, 0u) == MROBS_ERR_CRC);
    mrobs_e2e_rx_init(&b.out_rx, 0u);
    for (int k = 0; k < 5; ++k) {
        r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 0.5f);
        CHECK(r.o.status == MROBS_APP_STATUS_CONFIG_FAULT);
        CHECK(r.o.rel_velocity == 0);
    }
    CHECK(mrobs_app_init(&app, NULL, NULL, 0u) == MROBS_ERR_NULL);
    CHECK(mrobs_app_init(NULL, &g_table, NULL, 0u) == MROBS_ERR_NULL);
}

/* ---- a fake port: rx queue, tx log, settable clock ---------------------------------------- */
typedef struct {
    mrobs_can_frame_t q[2048];
    uint32_t head, tail;
    mrobs_can_frame_t tx_log[8];
    uint32_t tx_count, tx_fail;
    uint32_t now;
    int32_t rx_error;
} fake_port_t;

static int32_t fp_rx(void *ctx, mrobs_can_frame_t *f)
{
    fake_port_t *p = (fake_port_t *)ctx;
    if (p->rx_error != 0) {
        return p->rx_error;
    }
    if (p->head == p->tail) {
        return 0;
    }
    *f = p->q[p->head++];
    return 1;
}

static int32_t fp_tx(void *ctx, const mrobs_can_frame_t *f)
{
    fake_port_t *p = (fake_port_t *)ctx;
    if (p->tx_fail != 0u) {
        return -1;
    }
    p->tx_log[p->tx_count % 8u] = *f;
    p->tx_count++;
    return 0;
}

static uint32_t fp_now(void *ctx)
{
    return ((fake_port_t *)ctx)->now;
}

static void test_task_port(void)
{
    static mrobs_app_t app;
    static fake_port_t p;
    bench_t b;
    const mrobs_app_port_t port = {&p, fp_rx, fp_tx, fp_now};
    memset(&p, 0, sizeof(p));
    setup(&b, &app, 0u);
    p.now = b.t_us;
    /* a flood of 1600 frames (unknown id mixed in): each task call takes at most 16 */
    for (uint32_t i = 0u; i < 1600u; ++i) {
        mrobs_can_frame_t f;
        if (i % 4u == 3u) {
            memset(&f, 0, sizeof(f));
            f.id = 0x7FFu;
            f.len = 8u;
        } else {
            frame_accel(&b, i % 2u, 0.0f, 0u, &f);
        }
        p.q[p.tail++] = f;
    }
    for (uint32_t k = 0u; k < 10u; ++k) {
        p.now += 1000u;
        mrobs_app_task(&app, &port);
    }
    CHECK(p.head == 160u); /* 10 calls x 16 frames */
    CHECK(app.stats.rx_frames == 160u);
    CHECK(app.stats.rx_ignored == 40u);
    CHECK(p.tx_count == 10u);
    CHECK(app.stats.tx_frames == 10u);
    /* driver error: counted, the step still runs and sends */
    p.rx_error = -5;
    p.now += 1000u;
    mrobs_app_task(&app, &port);
    CHECK(app.stats.rx_driver_errors == 1u);
    CHECK(p.tx_count == 11u);
    /* tx refused: counted */
    p.rx_error = 0;
    p.tx_fail = 1u;
    p.now += 1000u;
    mrobs_app_task(&app, &port);
    CHECK(app.stats.tx_errors == 1u);
    /* incomplete port: no effect, no crash */
    {
        const mrobs_app_port_t bad = {&p, NULL, fp_tx, fp_now};
        mrobs_app_task(&app, &bad);
        mrobs_app_task(&app, NULL);
        mrobs_app_rx_frame(&app, NULL, 0u);
        CHECK(mrobs_app_step(&app, 0u, NULL, NULL) == 0u);
        CHECK(app.stats.steps == 12u);
    }
}

/* The estimate itself reaches the frame: a constant relative acceleration integrates to a
 * velocity; compare the decoded RelVelocity with the core's own output within 1 LSB. */
static void test_value_path(void)
{
    static mrobs_app_t app;
    bench_t b;
    result_t r;
    setup(&b, &app, 0u);
    for (int k = 0; k < 100; ++k) {
        r = run_sample(&b, &app, IN_ALL, 0.0f, -2.0f, 0.0f);
        CHECK(fabs(r.o.rel_velocity * 1e-4 - (double)app.out.v_rel_mps) <= 0.5e-4 + 1e-9);
        CHECK(fabs(r.o.rel_displacement * 1e-5 - (double)app.out.x[MROBS_X_X1]) <= 0.5e-5 + 1e-9);
    }
    printf("value path: v_rel after 100 ms of +2 m/s^2 relative accel: %.4f m/s\n",
           r.o.rel_velocity * 1e-4);
    CHECK(r.o.rel_velocity > 0);
}

/* A current command received in step k is in effect from t_k on: the core must see it in step
 * k+1 (observer.h: current_cmd_A is the command in effect over the interval ending at the sample),
 * so its modelled current follows eq. (5) one step later: i_{k+1} = lag * 1 A from i = 0. */
static void test_command_in_effect_next_step(void)
{
    static mrobs_app_t app;
    bench_t b;
    result_t r;
    setup(&b, &app, 10u);
    for (int k = 0; k < 5; ++k) {
        r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 0.0f);
        CHECK(app.out.current_A == 0.0f);
    }
    r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 1.0f); /* command 1 A arrives with sample 5 */
    CHECK(app.out.current_A == 0.0f);                   /* sample 5 still under the 0 A command */
    CHECK(r.o.current_invalid == 0u);
    r = run_sample(&b, &app, IN_ALL, 0.0f, 0.0f, 1.0f);
    CHECK(fabsf(app.out.current_A - g_table.current_lag) <= 1e-6f);
}

/* Stuck monitor (app.h cfg.stuck_after_samples): varying values are never flagged; a value
 * held in N consecutive frames is flagged from the Nth frame on, per channel; a change clears it;
 * 0 turns it off; an out-of-range setting (1) falls back to the default 20. */
static void test_stuck_monitor(void)
{
    static mrobs_app_t app;
    mrobs_app_config_t cfg;
    bench_t b;
    result_t r;
    memset(&b, 0, sizeof(b));
    b.t_us = 5000000u;
    mrobs_e2e_rx_init(&b.out_rx, b.t_us);
    mrobs_app_default_config(&cfg);
    CHECK(cfg.stuck_after_samples == 20u);
    cfg.stuck_after_samples = 1u; /* out of range: the default applies */
    CHECK(mrobs_app_init(&app, &g_table, &cfg, b.t_us) == MROBS_OK);
    CHECK(app.cfg.stuck_after_samples == 20u);
    for (int k = 0; k < 40; ++k) { /* 2 LSB steps on both channels: never stuck */
        r = run_sample(&b, &app, IN_ALL, 0.004f * (float)k, -0.02f * (float)k, 0.5f);
        CHECK((in_bits(&r.o) & MROBS_APP_IN_SENSOR_FAULT) == 0u);
    }
    for (int j = 1; j <= 25; ++j) { /* sprung held at 0.7 m/s^2, unsprung still moving */
        r = run_sample(&b, &app, IN_ALL, 0.7f, 0.01f * (float)j, 0.5f);
        if (j < 20) {
            CHECK((in_bits(&r.o) & MROBS_APP_IN_SENSOR_FAULT) == 0u);
        } else {
            CHECK(in_bits(&r.o) == (MROBS_APP_IN_SPRUNG_INVALID | MROBS_APP_IN_SENSOR_FAULT));
            CHECK(r.o.status == MROBS_APP_STATUS_DEGRADED || r.o.status == MROBS_APP_STATUS_INIT);
            CHECK((app.last.valid_flags & MROBS_IN_SPRUNG_OK) == 0u);
        }
    }
    CHECK(app.stats.stuck_samples == 6u);
    r = run_sample(&b, &app, IN_ALL, 0.702f, 0.3f, 0.5f); /* one LSB off: live again */
    CHECK(in_bits(&r.o) == 0u);
    for (int j = 1; j <= 20; ++j) { /* now the unsprung channel sticks */
        r = run_sample(&b, &app, IN_ALL, 0.002f * (float)j, -1.0f, 0.5f);
    }
    CHECK(in_bits(&r.o) == (MROBS_APP_IN_UNSPRUNG_INVALID | MROBS_APP_IN_SENSOR_FAULT));
    CHECK(app.stats.stuck_samples == 7u);

    cfg.stuck_after_samples = 0u; /* off */
    CHECK(mrobs_app_init(&app, &g_table, &cfg, b.t_us) == MROBS_OK);
    mrobs_e2e_rx_init(&b.out_rx, b.t_us);
    for (int k = 0; k < 100; ++k) {
        r = run_sample(&b, &app, IN_ALL, 0.7f, -1.0f, 0.5f);
        CHECK((in_bits(&r.o) & MROBS_APP_IN_SENSOR_FAULT) == 0u);
    }
    CHECK(app.stats.stuck_samples == 0u);
}

/* ---- the sample timeline (app.h): late, bunched and slipped frames ------------------------- */

/* Sample k's frames, the same bytes whatever app gets them and whenever; alive counter k mod 15.
 * These tests run the generated default gains (gains/default): the accelerations are those of a
 * quarter car with that table's own Bouc-Wen damper (eqs. 1-6; m_u 40 kg, k_t 250 kN/m) on a
 * 2 Hz, 20 mm road, so the estimate tracks a real motion (the unit-test table above has no
 * observer gains to speak of, and an inconsistent pair of sines drives the estimate to its state
 * bound, where every run looks alike); the
 * command steps 0.3 -> 0.8 A at sample 1000. The events of these tests start at TL_EVENT,
 * after the core's 2 s warm-up. */
#define TL_EVENT 2100u
#define TL_N 2320u
enum { TL_CUR = 2, TL_SPR = 0, TL_UNS = 1 };
static float g_tl_as[TL_N], g_tl_au[TL_N];
static double g_tl_v[TL_N]; /* the true relative velocity [m/s], for the printout */

static float tl_cmd_A(uint32_t k)
{
    return (k < 1000u) ? 0.3f : 0.8f;
}

static void tl_make_signals(void)
{
    const mrobs_gain_table_t *g = &mrobs_gains_default;
    const double ms = (double)g->m_s_kg, ks = (double)g->k_s_N_per_m, mu = 40.0, kt = 250e3;
    const double h = (double)g->Ts_s / 20.0;
    const double eta = -log(1.0 - (double)g->current_lag) / (double)g->Ts_s; /* eq. 5 [1/s] */
    double xs = 0.0, vs = 0.0, xu = 0.0, vu = 0.0, z = 0.0, i = 0.0, t = 0.0;
    for (uint32_t k = 0u; k < TL_N; ++k) {
        double as = 0.0, au = 0.0;
        const double u = (double)tl_cmd_A(k);
        for (int j = 0; j < 20; ++j) { /* semi-implicit Euler, 50 us: far inside every time constant */
            const double x1 = xs - xu, v = vs - vu;
            const double c0 = (double)g->c0a_Ns_per_m + (double)g->c0b_Ns_per_mA * i;
            const double al = (double)g->alpha_a_N_per_m + (double)g->alpha_b_N_per_mA * i;
            const double F = c0 * v + (double)g->k0_N_per_m * x1 + al * z;
            const double zr = 0.02 * sin(2.0 * 3.141592653589793 * 2.0 * t);
            as = (-ks * x1 - F) / ms;
            au = (ks * x1 + F - kt * (xu - zr)) / mu;
            z += h * ((double)g->A * v - (double)g->beta_per_m2 * v * z * z -
                      (double)g->gamma_per_m2 * fabs(v) * z * fabs(z));
            i += h * (u - i) * eta;
            vs += h * as;
            vu += h * au;
            xs += h * vs;
            xu += h * vu;
            t += h;
        }
        g_tl_v[k] = vs - vu;
        g_tl_as[k] = (float)as;
        g_tl_au[k] = (float)au;
    }
}

static void tl_frame_counter(uint32_t ch, uint32_t k, uint32_t counter, mrobs_can_frame_t *f)
{
    bench_t b;
    memset(&b, 0, sizeof(b));
    b.tx[ch].counter = (uint8_t)(counter % 15u);
    if (ch == (uint32_t)TL_CUR) {
        frame_current(&b, tl_cmd_A(k), f);
    } else if (ch == (uint32_t)TL_SPR) {
        frame_accel(&b, MROBS_APP_CH_SPRUNG, g_tl_as[k], 0u, f);
    } else {
        frame_accel(&b, MROBS_APP_CH_UNSPRUNG, g_tl_au[k], 0u, f);
    }
}

static void tl_rx(mrobs_app_t *app, uint32_t ch, uint32_t k, uint32_t now_us)
{
    mrobs_can_frame_t f;
    tl_frame_counter(ch, k, k, &f);
    mrobs_app_rx_frame(app, &f, now_us);
}

static void tl_init(mrobs_app_t *app, uint32_t window)
{
    mrobs_app_config_t cfg;
    mrobs_app_default_config(&cfg);
    cfg.stuck_after_samples = 0u;
    cfg.late_window_steps = window;
    CHECK(mrobs_app_init(app, &mrobs_gains_default, &cfg, 0u) == MROBS_OK);
}

/* Tick k at 1 ms * k + 0.5 ms: the command of tick k (always on time), the accelerometer frames
 * of the samples listed, then the step. */
static void tl_tick(mrobs_app_t *app, uint32_t k, const uint32_t *samples, uint32_t n,
                    struct mrobs_can_observer_output_t *o)
{
    mrobs_can_frame_t out;
    const uint32_t now = 1000u * k + 500u;
    tl_rx(app, TL_CUR, k, now - 400u);
    for (uint32_t i = 0u; i < n; ++i) {
        tl_rx(app, TL_SPR, samples[i], now - 300u);
        tl_rx(app, TL_UNS, samples[i], now - 200u);
    }
    (void)mrobs_app_step(app, now, &out, NULL);
    CHECK(mrobs_can_observer_output_unpack(o, out.data, out.len) == 0);
}

/* The on-time run of all TL_N samples, its core outputs from TL_EVENT on in ref_out. */
static void tl_reference_run(mrobs_app_t *ref, mrobs_output_t *ref_out)
{
    struct mrobs_can_observer_output_t o;
    tl_init(ref, MROBS_APP_LATE_WINDOW_MAX);
    for (uint32_t k = 0u; k < TL_N; ++k) {
        tl_tick(ref, k, &k, 1u, &o);
        if (k >= TL_EVENT) {
            ref_out[k - TL_EVENT] = ref->out;
        }
    }
}

/* Samples 0 .. TL_EVENT-1 on time; returns TL_EVENT, the next tick. */
static uint32_t tl_run_to_event(mrobs_app_t *app)
{
    struct mrobs_can_observer_output_t o;
    uint32_t k;
    for (k = 0u; k < TL_EVENT; ++k) {
        tl_tick(app, k, &k, 1u, &o);
    }
    return k;
}

static int same_core(const mrobs_app_t *a, const mrobs_app_t *b)
{
    return (memcmp(a->obs.x, b->obs.x, sizeof(a->obs.x)) == 0) && (a->obs.i_A == b->obs.i_A) &&
           (a->obs.health.samples == b->obs.health.samples) &&
           (memcmp(&a->out, &b->out, sizeof(a->out)) == 0);
}

/* A burst of late frames (the sender delayed samples E..E+4 by 1..5 periods, then caught up, as
 * at the end of a bus delay or after a stall of the sender) leaves the core bit-identical to the
 * on-time run once the frames are in; the outputs in between are the DEGRADED predictions, never
 * a skipped sample. With late_window_steps 0 the same burst is final as it runs (the timer-driven
 * behaviour: the late frames are stale, dropped): the core then differs. */
static void test_timeline_late_burst(void)
{
    static mrobs_app_t ref, app, nowin;
    const uint32_t E = TL_EVENT;
    struct mrobs_can_observer_output_t o;
    uint32_t k;
    tl_init(&ref, MROBS_APP_LATE_WINDOW_MAX);
    tl_init(&app, MROBS_APP_LATE_WINDOW_MAX);
    tl_init(&nowin, 0u);
    for (k = 0u; k < E; ++k) {
        tl_tick(&ref, k, &k, 1u, &o);
        tl_tick(&app, k, &k, 1u, &o);
        tl_tick(&nowin, k, &k, 1u, &o);
    }
    CHECK(o.status == MROBS_APP_STATUS_VALID && in_bits(&o) == 0u);
    CHECK(same_core(&ref, &app) && same_core(&ref, &nowin));
    for (; k < E + 5u; ++k) { /* nothing arrives for 5 periods */
        tl_tick(&ref, k, &k, 1u, &o);
        tl_tick(&app, k, NULL, 0u, &o);
        CHECK(o.status == MROBS_APP_STATUS_DEGRADED && in_bits(&o) == 3u && o.sample_counter == 15u);
        CHECK(app.last.core_steps == 1u);
        tl_tick(&nowin, k, NULL, 0u, &o);
    }
    {
        const uint32_t burst[6] = {E, E + 1u, E + 2u, E + 3u, E + 4u, E + 5u};
        tl_tick(&ref, k, &k, 1u, &o);
        tl_tick(&app, k, burst, 6u, &o);
        CHECK(app.last.core_steps == 6u);
        CHECK(app.stats.late_samples == 10u && app.stats.replayed_steps == 5u);
        CHECK(in_bits(&o) == 0u && o.sample_counter == (uint8_t)((E + 5u) % 15u));
        CHECK(same_core(&ref, &app));
        tl_tick(&nowin, k, burst, 6u, &o);
        CHECK(nowin.stats.stale_samples == 10u && nowin.last.core_steps == 1u);
        CHECK(!same_core(&ref, &nowin));
        ++k;
    }
    for (; k < TL_N; ++k) {
        tl_tick(&ref, k, &k, 1u, &o);
        tl_tick(&app, k, &k, 1u, &o);
        CHECK(app.last.core_steps == 1u && in_bits(&o) == 0u && o.status == MROBS_APP_STATUS_VALID);
    }
    CHECK(same_core(&ref, &app));
    /* not a degenerate run: the estimate follows the quarter car's relative velocity */
    CHECK(fabs((double)ref.out.v_rel_mps - g_tl_v[TL_N - 1u]) < 0.005);
    printf("timeline: late burst of %u frames re-run in %u steps, core bit-identical to the on-time run\n",
           (unsigned)app.stats.late_samples, (unsigned)app.stats.replayed_steps);
}

/* The whole window: 8 periods without accelerometer frames (8 speculative steps, the most
 * cfg.late_window_steps allows), then the 8 late samples with the current one: 9 core steps, the
 * core bit-identical to the on-time run. One period more and the speculative steps are final:
 * the late frames are stale (dropped), and the core differs. */
static void test_timeline_full_window(void)
{
    static mrobs_app_t ref, app, over;
    const uint32_t E = TL_EVENT;
    struct mrobs_can_observer_output_t o;
    uint32_t k, burst[10];
    tl_init(&ref, MROBS_APP_LATE_WINDOW_MAX);
    tl_init(&app, MROBS_APP_LATE_WINDOW_MAX);
    tl_init(&over, MROBS_APP_LATE_WINDOW_MAX);
    for (k = 0u; k < E; ++k) {
        tl_tick(&ref, k, &k, 1u, &o);
        tl_tick(&app, k, &k, 1u, &o);
        tl_tick(&over, k, &k, 1u, &o);
    }
    for (; k < E + 9u; ++k) {
        tl_tick(&ref, k, &k, 1u, &o);
        if (k < E + 8u) {
            tl_tick(&app, k, NULL, 0u, &o);
        } else {
            for (uint32_t i = 0u; i < 9u; ++i) {
                burst[i] = E + i;
            }
            tl_tick(&app, k, burst, 9u, &o);
            CHECK(app.last.core_steps == 9u && app.stats.replayed_steps == 8u && app.stats.stale_samples == 0u);
            CHECK(same_core(&ref, &app));
        }
        tl_tick(&over, k, NULL, 0u, &o);
    }
    for (uint32_t i = 0u; i < 10u; ++i) {
        burst[i] = E + i;
    }
    tl_tick(&ref, k, &k, 1u, &o);
    tl_tick(&over, k, burst, 10u, &o);
    CHECK(over.stats.stale_samples >= 2u && over.stats.replayed_steps == 0u);
    CHECK(!same_core(&ref, &over));
}

/* A steady delay of 3 periods from sample E on (all frames, in order): 3 DEGRADED predictions,
 * then the core follows the samples 3 periods behind, VALID with no flag (a delay the frames do
 * not carry is not detectable; tools/faults/README.md), its output exactly the on-time run's of
 * 3 periods before; when the delay ends (4 samples at once) it is bit-identical again. */
static void test_timeline_steady_delay(void)
{
    static mrobs_app_t ref, app;
    static mrobs_output_t ref_out[TL_N - TL_EVENT];
    const uint32_t E = TL_EVENT;
    struct mrobs_can_observer_output_t o;
    uint32_t k;
    tl_reference_run(&ref, ref_out);
    tl_init(&app, MROBS_APP_LATE_WINDOW_MAX);
    k = tl_run_to_event(&app);
    for (; k < E + 3u; ++k) {
        tl_tick(&app, k, NULL, 0u, &o);
        CHECK(o.status == MROBS_APP_STATUS_DEGRADED);
    }
    for (; k < E + 100u; ++k) {
        const uint32_t s = k - 3u;
        tl_tick(&app, k, &s, 1u, &o);
        CHECK(o.status == MROBS_APP_STATUS_VALID && in_bits(&o) == 0u && app.last.core_steps == 1u);
        CHECK(memcmp(&app.out, &ref_out[s - E], sizeof(app.out)) == 0);
    }
    {
        const uint32_t bunch[4] = {k - 3u, k - 2u, k - 1u, k};
        tl_tick(&app, k, bunch, 4u, &o);
        CHECK(app.last.core_steps == 4u && o.status == MROBS_APP_STATUS_VALID);
        CHECK(memcmp(&app.out, &ref_out[k - E], sizeof(app.out)) == 0);
        ++k;
    }
    for (; k < TL_N; ++k) {
        tl_tick(&app, k, &k, 1u, &o);
    }
    CHECK(same_core(&ref, &app));
    CHECK(app.stats.stale_samples == 0u && app.stats.late_samples == 2u);
}

/* One accelerometer one period behind the other for good (a sender that skipped a beat, or a
 * slower sensor path): after one DEGRADED prediction the core pairs the samples by their numbers,
 * one step per tick, VALID, one period behind the on-time run. A frame that never arrives (lost:
 * the next one of its channel passes it) is a gap-filled step, and stays one. */
static void test_timeline_slip_and_loss(void)
{
    static mrobs_app_t ref, app;
    static mrobs_output_t ref_out[TL_N - TL_EVENT];
    const uint32_t E = TL_EVENT;
    struct mrobs_can_observer_output_t o;
    mrobs_can_frame_t out;
    uint32_t k, valid = 0u;
    tl_reference_run(&ref, ref_out);
    tl_init(&app, MROBS_APP_LATE_WINDOW_MAX);
    k = tl_run_to_event(&app);
    for (; k < E + 100u; ++k) { /* sprung sample k-1 with unsprung sample k */
        const uint32_t now = 1000u * k + 500u;
        tl_rx(&app, TL_CUR, k, now - 400u);
        if (k > E) {
            tl_rx(&app, TL_SPR, k - 1u, now - 300u);
        }
        tl_rx(&app, TL_UNS, k, now - 200u);
        (void)mrobs_app_step(&app, now, &out, NULL);
        CHECK(mrobs_can_observer_output_unpack(&o, out.data, out.len) == 0);
        if (k == E) {
            CHECK(o.status == MROBS_APP_STATUS_DEGRADED && in_bits(&o) == MROBS_APP_IN_SPRUNG_INVALID);
        } else {
            CHECK(in_bits(&o) == 0u && app.last.core_steps == 1u);
            CHECK(memcmp(&app.out, &ref_out[k - 1u - E], sizeof(app.out)) == 0);
            valid += (o.status == MROBS_APP_STATUS_VALID) ? 1u : 0u;
        }
    }
    CHECK(valid == 99u);
    /* sprung sample E+99 is never sent: this tick runs it gap-filled and sample E+100, both final */
    {
        const uint32_t now = 1000u * k + 500u;
        tl_rx(&app, TL_CUR, k, now - 400u);
        tl_rx(&app, TL_SPR, k, now - 300u);
        tl_rx(&app, TL_UNS, k, now - 200u);
        (void)mrobs_app_step(&app, now, &out, NULL);
        CHECK(mrobs_can_observer_output_unpack(&o, out.data, out.len) == 0);
        CHECK(app.last.core_steps == 2u && in_bits(&o) == MROBS_APP_IN_SPRUNG_INVALID);
        CHECK((app.out.flags & MROBS_F_REJ_SPRUNG) == 0u && o.status == MROBS_APP_STATUS_DEGRADED);
        CHECK(app.commit_seq == app.run_seq);
        CHECK(memcmp(&app.out, &ref_out[k - E], sizeof(app.out)) != 0); /* the gap-filled sample */
        printf("timeline: one lost sprung sample: v_rel %.6f m/s against %.6f with it (truth %.6f)\n",
               (double)app.out.v_rel_mps, (double)ref_out[k - E].v_rel_mps, g_tl_v[k]);
        ++k;
    }
    for (; k < TL_N; ++k) {
        tl_tick(&app, k, &k, 1u, &o);
        CHECK(o.status == MROBS_APP_STATUS_VALID && app.last.core_steps == 1u);
    }
    CHECK(app.stats.stale_samples == 0u && app.obs.health.samples == ref.obs.health.samples);
}

/* A frozen alive counter (the sprung sender repeats counter c for 20 samples with fresh data,
 * host_sim's frozen_counter fault): repeats are rejected, a repeat after the E2E timeout is
 * accepted as INITIAL and resynchronised (its counter tells nothing), the counter's return is a
 * WRONG_SEQUENCE and the next frame is resynchronised too, so the core is back on the current
 * sample, one step per tick, VALID: no lasting lag behind the ticks (a counter-mapped resumption
 * put the core one sample behind for good, found by the fault campaign). */
static void test_timeline_frozen_counter(void)
{
    static mrobs_app_t ref, app;
    const uint32_t E = TL_EVENT;
    struct mrobs_can_observer_output_t o;
    mrobs_can_frame_t out, f;
    uint32_t k;
    tl_init(&ref, MROBS_APP_LATE_WINDOW_MAX);
    tl_init(&app, MROBS_APP_LATE_WINDOW_MAX);
    for (k = 0u; k < E; ++k) {
        tl_tick(&ref, k, &k, 1u, &o);
        tl_tick(&app, k, &k, 1u, &o);
    }
    for (; k < E + 20u; ++k) {
        const uint32_t now = 1000u * k + 500u;
        tl_tick(&ref, k, &k, 1u, &o);
        tl_rx(&app, TL_CUR, k, now - 400u);
        tl_frame_counter(TL_SPR, k, E, &f);
        mrobs_app_rx_frame(&app, &f, now - 300u);
        tl_rx(&app, TL_UNS, k, now - 200u);
        (void)mrobs_app_step(&app, now, &out, NULL);
    }
    CHECK(app.ch[MROBS_APP_CH_SPRUNG].e2e.repeated >= 10u);
    for (; k < TL_N; ++k) {
        tl_tick(&ref, k, &k, 1u, &o);
        tl_tick(&app, k, &k, 1u, &o);
        if (k >= E + 22u) {
            CHECK(o.status == MROBS_APP_STATUS_VALID && app.last.core_steps == 1u);
            CHECK(o.sample_counter == (uint8_t)(k % 15u)); /* this tick's sample, not the one before */
        }
    }
    CHECK(app.ch[MROBS_APP_CH_SPRUNG].e2e.wrong_sequence == 1u);
    CHECK(fabs((double)app.out.v_rel_mps - g_tl_v[TL_N - 1u]) < 0.005);
}

/* ObserverOutput.GapErrorClass. The class function against a double-precision reference
 * (c = 0 at or below the bound, else the smallest c with sd <= bound 2^c, capped at 15) on a
 * log sweep and on every class edge with its float neighbours; then a blackout of both
 * accelerometers (GAP_N samples) on the timeline's noise-free quarter-car road: every frame
 * carries the class of the core output it was built from, the class is 0 on every frame before
 * the gap (nothing to report), and after it the class tells the real error: |v_hat - v| never
 * exceeds twice the class's upper edge 2^(c+1) mm/s (the class is a standard deviation; the
 * error the gap left is 5-13 mm/s here for more than a second, the certified gains' slow decay,
 * tools/faults/README.md). */
static uint32_t gap_class_reference(double sd_mps)
{
    if (sd_mps != sd_mps) { /* NaN */
        return 15u;
    }
    for (uint32_t c = 0u; c < 15u; ++c) {
        if (sd_mps <= (double)MROBS_APP_GAP_CLASS0_MPS * (double)(1u << c)) {
            return c;
        }
    }
    return 15u;
}

#define GAP_N 45u    /* < the table's invalid_after_samples (50): no re-initialisation */
#define GAP_AT 1200u /* in the core's warm-up (INIT), after the Kalman acquisition: ~1.1 s to settle */
static void test_gap_error_class(void)
{
    static mrobs_app_t app;
    struct mrobs_can_observer_output_t o;
    uint32_t k, bad = 0u, max_class = 0u;
    double worst_ratio = 0.0;
    for (uint32_t c = 0u; c <= 15u; ++c) {
        const float edge = MROBS_APP_GAP_CLASS0_MPS * (float)(1u << c);
        const float around[3] = {nextafterf(edge, 0.0f), edge, nextafterf(edge, INFINITY)};
        for (uint32_t j = 0u; j < 3u; ++j) {
            bad += (mrobs_app_gap_error_class(around[j]) != gap_class_reference((double)around[j])) ? 1u : 0u;
        }
    }
    for (int e = -400; e <= 400; ++e) { /* 1e-8 .. 1e8 m/s */
        const float sd = powf(10.0f, (float)e / 50.0f);
        bad += (mrobs_app_gap_error_class(sd) != gap_class_reference((double)sd)) ? 1u : 0u;
    }
    CHECK(bad == 0u);
    CHECK(mrobs_app_gap_error_class(0.0f) == 0u);
    CHECK(mrobs_app_gap_error_class(MROBS_GAP_SETTLED_V_MPS) == 0u); /* the core's flag bar: no flag, class 0 */
    CHECK(mrobs_app_gap_error_class(-1.0f) == 0u);
    CHECK(mrobs_app_gap_error_class(NAN) == 15u);
    CHECK(mrobs_app_gap_error_class(INFINITY) == 15u);

    tl_init(&app, MROBS_APP_LATE_WINDOW_MAX);
    for (k = 0u; k < TL_N; ++k) {
        const int in_gap = (k >= GAP_AT) && (k < GAP_AT + GAP_N);
        tl_tick(&app, k, &k, in_gap ? 0u : 1u, &o);
        CHECK(o.gap_error_class == mrobs_app_gap_error_class(app.out.gap_error_sd_mps));
        CHECK(((app.out.flags & MROBS_F_GAP_SETTLING) != 0u) == (o.gap_error_class != 0u));
        if (k < GAP_AT) {
            CHECK(o.gap_error_class == 0u);
        } else {
            max_class = (o.gap_error_class > max_class) ? o.gap_error_class : max_class;
        }
        if (k >= GAP_AT + GAP_N) {
            const double edge_mps = (double)MROBS_APP_GAP_CLASS0_MPS * (double)(1u << o.gap_error_class);
            const double ratio = fabs((double)app.out.v_rel_mps - g_tl_v[k]) / edge_mps;
            worst_ratio = (ratio > worst_ratio) ? ratio : worst_ratio;
        }
    }
    printf("gap error class: largest %u during/after a %u-sample blackout, class %u at the end; "
           "largest |error| after it / class upper edge %.2f (bar 2)\n",
           max_class, GAP_N, o.gap_error_class, worst_ratio);
    CHECK(max_class >= 2u);
    CHECK(worst_ratio <= 2.0);
}

int main(void)
{
    test_gain_table_make(&g_table);
    test_nominal_and_single_faults();
    test_inputs_gone();
    test_config_fault();
    test_task_port();
    test_value_path();
    test_command_in_effect_next_step();
    test_stuck_monitor();
    tl_make_signals();
    test_timeline_late_burst();
    test_timeline_full_window();
    test_timeline_steady_delay();
    test_timeline_slip_and_loss();
    test_timeline_frozen_counter();
    test_gap_error_class();
    if (g_fail != 0) {
        printf("test_can_app: %d check(s) failed\n", g_fail);
        return 1;
    }
    printf("test_can_app: all checks passed\n");
    return 0;
}
