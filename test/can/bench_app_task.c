/*
 * Cost of one 1 kHz ECU task on the Cortex-M4F (qemu-system-arm -M mps2-an386, counted by
 * arm_task_cost.py from QEMU's single-step execution trace): bench_task() = mrobs_app_task with a
 * port that delivers the three input frames of a sample, one observer step with the default gain
 * table, the E2E-protected ObserverOutput (and every 100th call ObserverDiag). Then the worst
 * call the app's sample timeline allows with the default drain of 16 frames per task: after 8
 * periods without accelerometer frames (8 speculative steps), the 8 late samples' 16 frames in one
 * task, re-run in order from the snapshot (8 core steps; app.h).
 */
#include <string.h>

#include "mrobs/app.h"
#include "mrobs/can_msgs.h"
#include "mrobs_gains_default.h"

#define N_CALLS 120u
#define N_LATE 8u /* 16 frames: cfg.max_rx_per_step */

typedef struct {
    mrobs_can_frame_t f[2u * N_LATE + 1u];
    uint32_t n, next, now_us, tx;
} bench_port_t;

static mrobs_app_t g_app;
static bench_port_t g_port;
static mrobs_e2e_tx_t g_tx[3];

static int32_t rx(void *ctx, mrobs_can_frame_t *f)
{
    bench_port_t *p = (bench_port_t *)ctx;
    if (p->next >= p->n) {
        return 0;
    }
    *f = p->f[p->next++];
    return 1;
}

static int32_t tx(void *ctx, const mrobs_can_frame_t *f)
{
    (void)f;
    ((bench_port_t *)ctx)->tx++;
    return 0;
}

static uint32_t now(void *ctx)
{
    return ((bench_port_t *)ctx)->now_us;
}

static void frame(uint32_t c, uint32_t k, mrobs_can_frame_t *f)
{
    static const uint32_t ids[3] = {MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID,
                                    MROBS_CAN_ACCEL_SPRUNG_FRAME_ID,
                                    MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID};
    const mrobs_e2e_config_t *cfg[3] = {&mrobs_can_e2e_damper_current_cmd,
                                        &mrobs_can_e2e_accel_sprung,
                                        &mrobs_can_e2e_accel_unsprung};
    memset(f, 0, sizeof(*f));
    f->id = ids[c];
    f->len = 4u;
    f->flags = MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS;
    f->data[2] = (uint8_t)(k * 37u + c);
    f->data[3] = (uint8_t)((c == 0u) ? 0x13u : 0x00u);
    (void)mrobs_e2e_protect(cfg[c], &g_tx[c], f->data, 4u);
}

static void make(uint32_t k)
{
    for (uint32_t c = 0u; c < 3u; ++c) {
        frame(c, k, &g_port.f[c]);
    }
    g_port.n = 3u;
    g_port.next = 0u;
}

/* one 1 kHz task, as the S32K144 main loop runs it */
__attribute__((noinline)) void bench_task(const mrobs_app_port_t *port);
__attribute__((noinline)) void bench_task(const mrobs_app_port_t *port)
{
    mrobs_app_task(&g_app, port);
}

int main(void)
{
    const mrobs_app_port_t port = {&g_port, rx, tx, now};
    g_port.now_us = 1000u;
    if (mrobs_app_init(&g_app, &mrobs_gains_default, NULL, g_port.now_us) != MROBS_OK) {
        return 2;
    }
    for (uint32_t k = 0u; k < N_CALLS; ++k) {
        make(k);
        g_port.now_us += 1000u;
        bench_task(&port);
    }
    /* the late burst: N_LATE periods with the command only, then the late samples all at once */
    {
        mrobs_can_frame_t late[2u * N_LATE];
        for (uint32_t k = 0u; k < N_LATE; ++k) {
            frame(1u, N_CALLS + k, &late[2u * k]);
            frame(2u, N_CALLS + k, &late[(2u * k) + 1u]);
            frame(0u, N_CALLS + k, &g_port.f[0]);
            g_port.n = 1u;
            g_port.next = 0u;
            g_port.now_us += 1000u;
            bench_task(&port);
        }
        memcpy(g_port.f, late, sizeof(late));
        g_port.n = 2u * N_LATE;
        g_port.next = 0u;
        g_port.now_us += 1000u;
        bench_task(&port);
    }
    /* every call stepped and sent its output (+ one diag at call 100); the burst re-ran N_LATE */
    return ((g_app.stats.steps == N_CALLS + N_LATE + 1u) && (g_port.tx == N_CALLS + N_LATE + 2u) &&
            (g_app.last.core_steps == N_LATE) && (g_app.stats.replayed_steps == N_LATE))
               ? 0
               : 1;
}
