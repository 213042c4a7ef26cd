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
 *     every further one is SensorFault + *Invalid, the first changed value is good again.
 * Frames are built and read with the cantools-generated code (checked against cantools'
 * Python encoder by test_codec_vectors.py) and the E2E layer (test_can_e2e).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mrobs/app.h"
#include "mrobs/can_msgs.h"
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
            b.tx[MROBS_APP_CH_SPRUNG] = saved;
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

    /* late: frame received 1.6 ms before the step (> sample_max_age 1.5 ms) */
    {
        mrobs_can_frame_t f, out;
        b.t_us += 1000u;
        frame_current(&b, 0.5f, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_SPRUNG, 1.0f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us);
        frame_accel(&b, MROBS_APP_CH_UNSPRUNG, 1.0f, 0u, &f);
        mrobs_app_rx_frame(&app, &f, b.t_us + 900u);
        mrobs_app_step(&app, b.t_us + 1600u, &out, NULL);
        CHECK(mrobs_can_observer_output_unpack(&r.o, out.data, out.len) == 0);
        CHECK(in_bits(&r.o) == MROBS_APP_IN_SPRUNG_INVALID);
        CHECK(r.o.status == MROBS_APP_STATUS_DEGRADED);
        mrobs_e2e_check(&mrobs_can_e2e_observer_output, &b.out_rx, out.data, out.len, b.t_us);
        b.t_us += 1000u;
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

/* Deliver the frames of one sample at b->t_us + 1000 us without stepping (a stalled platform). */
static void deliver_sample(bench_t *b, mrobs_app_t *app, float as, float au, float i_A)
{
    mrobs_can_frame_t f;
    b->t_us += 1000u;
    frame_current(b, i_A, &f);
    mrobs_app_rx_frame(app, &f, b->t_us);
    frame_accel(b, MROBS_APP_CH_SPRUNG, as, 0u, &f);
    mrobs_app_rx_frame(app, &f, b->t_us + 50u);
    frame_accel(b, MROBS_APP_CH_UNSPRUNG, au, 0u, &f);
    mrobs_app_rx_frame(app, &f, b->t_us + 60u);
}

/* mrobs_app_step_missed (a platform that missed a period): a stall over sample k+1, then
 * step_missed + step at k+2, must leave the core exactly where a run that stepped every period and
 * lost sample k+1's accelerometer frames is (the same inputs: the gap fill, then sample k+2), and
 * where one step per wake-up is not (one core step fewer). Its frames stay fresh for the step. */
static void test_step_missed(void)
{
    static mrobs_app_t a, b, c;
    bench_t ba, bb, bc;
    mrobs_can_frame_t out;
    float as, au;
    setup(&ba, &a, 10u);
    setup(&bb, &b, 10u);
    setup(&bc, &c, 10u);
    for (int k = 0; k < 300; ++k) {
        as = 0.5f * sinf(0.02f * (float)k);
        au = -1.2f * sinf(0.031f * (float)k);
        (void)run_sample(&ba, &a, IN_ALL, as, au, 0.3f);
        (void)run_sample(&bb, &b, IN_ALL, as, au, 0.3f);
        (void)run_sample(&bc, &c, IN_ALL, as, au, 0.3f);
    }
    /* sample 300: a and c stall (frames arrive, no step); b steps with the accelerometer frames lost */
    deliver_sample(&ba, &a, 0.7f, -0.4f, 0.3f);
    deliver_sample(&bc, &c, 0.7f, -0.4f, 0.3f);
    (void)run_sample(&bb, &b, IN_NO_SPRUNG | IN_NO_UNSPRUNG, 0.7f, -0.4f, 0.3f);
    /* sample 301: a runs the missed period first, then the current one; c steps once */
    deliver_sample(&ba, &a, 0.9f, -0.1f, 0.3f);
    deliver_sample(&bc, &c, 0.9f, -0.1f, 0.3f);
    CHECK(mrobs_app_step_missed(&a, ba.t_us + 200u, &out) == 0u);
    CHECK(out.id == MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID);
    CHECK((a.out.flags & (MROBS_F_REJ_SPRUNG | MROBS_F_REJ_UNSPRUNG)) == (MROBS_F_REJ_SPRUNG | MROBS_F_REJ_UNSPRUNG));
    CHECK(mrobs_app_fresh_mask(&a) == 7u); /* the frames are kept for the current step */
    (void)mrobs_app_step(&a, ba.t_us + 200u, &out, NULL);
    (void)mrobs_app_step(&c, bc.t_us + 200u, &out, NULL);
    (void)run_sample(&bb, &b, IN_ALL, 0.9f, -0.1f, 0.3f);
    CHECK(memcmp(a.obs.x, b.obs.x, sizeof(a.obs.x)) == 0);
    CHECK(a.obs.health.samples == b.obs.health.samples && a.stats.steps == b.stats.steps);
    CHECK(a.obs.health.samples == c.obs.health.samples + 1u);
    CHECK(memcmp(a.obs.x, c.obs.x, sizeof(a.obs.x)) != 0);
    CHECK(mrobs_app_step_missed(NULL, 0u, &out) == 0u && mrobs_app_step_missed(&a, 0u, NULL) == 0u);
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
    test_step_missed();
    if (g_fail != 0) {
        printf("test_can_app: %d check(s) failed\n", g_fail);
        return 1;
    }
    printf("test_can_app: all checks passed\n");
    return 0;
}
