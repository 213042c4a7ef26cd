/* mrobs-hostsim: the host_sim plant as a CAN node (the sensors and the damper controller of one
 * corner), driving the observer ECU (mrobs-ecu) over SocketCAN exactly as on the vehicle bus.
 *
 * Per 1 ms sample k (t_k = k dt):
 *   1. the plant's sample at t_k: sprung and unsprung accelerometer values (sensor model, DBC
 *      quantisation and range), the current command held over [t_k, t_k+1);
 *   2. DamperCurrentCmd, AccelSprung, AccelUnsprung frames: cantools-generated packing
 *      (firmware/can), E2E protection (CRC-8 SAE J1850 + alive counter), sent in that order
 *      (the ECU's lock-step steps when both accelerometer frames are in);
 *   3. the ECU's ObserverOutput for the sample (matched by its SampleCounter = the sprung frame's
 *      alive counter) is E2E-checked, decoded and compared with the truth at t_k;
 *   4. the plant advances to t_k+1 with the command.
 * Clock modes: lock-step (default; step 4 waits for step 3's frame, at most --reply-timeout-ms,
 * then the output counts as lost: deterministic, faster than real time) and --realtime
 * (timerfd, CLOCK_MONOTONIC, absolute 1 ms deadlines; outputs are collected as they come).
 *
 * Outputs: --record CSV (every frame sent and received, kernel timestamps: the reference for the
 * candump cross-check), --stats JSON (the run's statistics), LCM telemetry (truth, estimate,
 * CAN statistics) to --lcm-log FILE (file:// log) and/or --lcm-url URL (live), published
 * allocation-free (_encode into static buffers, lcm_publish).
 * Exit: 0 run completed (bars are judged by the caller), 1 run failed (integrator, I/O),
 * 2 usage/configuration error (one line on stderr).
 */
#include <errno.h>
#include <getopt.h>
#include <inttypes.h>
#include <math.h>
#include <net/if.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include "can_link.h"
#include "hostsim_faults.h"
#include "hostsim_stats.h"
#include "mrobs/can_e2e.h"
#include "mrobs/can_frame.h"
#include "mrobs/can_msgs.h"
#include "mrobs/plant.h"
#include "mrobs/sim_params.h"

#ifdef MROBS_HAVE_LCM
#include <lcm/eventlog.h>
#include <lcm/lcm.h>

#include "mrobs_can_stats_t.h"
#include "mrobs_estimate_t.h"
#include "mrobs_truth_t.h"
#endif

#define RING 64u                  /* samples in flight (power of 2) */
#define FINALIZE_AFTER 32u        /* a sample without output after this many newer ones is lost */
#define STATS_PERIOD_SAMPLES 100u /* MROBS_CAN_STATS at 10 Hz */
#define NRMSE_SKIP_S 1.0          /* first second skipped (observer convergence) */
#define MAX_SILENT_SAMPLES 20u    /* lock-step: give up after this many outputs in a row lost */

static const char USAGE[] =
    "usage: mrobs-hostsim --can IFACE [options]\n"
    "Run the host_sim plant as the sensor/damper-controller CAN node against the observer ECU.\n"
    "  --can IFACE             SocketCAN interface (CAN FD, MTU 72), e.g. vcan0 (required)\n"
    "  --scenario NAME         default paper-2hz-low; known: %s\n"
    "  --plant bouc-wen|spencer  damper model of the plant (default bouc-wen)\n"
    "  --design FILE           gains/<name>/design.json (vehicle + Bouc-Wen damper)\n"
    "  --spencer-fit FILE      gains/fit/damper_fit.json (Spencer parameters)\n"
    "  --params FILE           key = value overrides (mrobs-sim --dump-params format)\n"
    "  --duration S            simulated seconds (default: the scenario's)\n"
    "  --current SPEC          const:I | step:T:I0:I1 | pwm:P:D:ILO:IHI | skyhook:C[:IMAX]\n"
    "  --seed N                road/sensor noise seed (default 1)\n"
    "  --lockstep              advance when the ECU's output for the sample arrived (default)\n"
    "  --realtime              1 kHz absolute deadlines (timerfd, CLOCK_MONOTONIC)\n"
    "  --phase-us N            real time: send at whole ms + N us (default 600; mrobs-ecu steps at whole\n"
    "                          ms, so its inputs are then 1000 - N us old when it steps)\n"
    "  --reply-timeout-ms N    lock-step: wait at most N ms per output (default 1000)\n"
    "  --start-timeout-ms N    lock-step: wait at most N ms for the first output (default 10000)\n"
    "  --record FILE           CSV of every sample: frames sent/received, timestamps, truth, estimate\n"
    "  --stats FILE            JSON statistics of the run\n"
    "  --lcm-log FILE          LCM log (file://) of the telemetry\n"
    "  --lcm-url URL           live LCM telemetry, e.g. udpm://239.255.76.67:7667?ttl=0\n"
    "  --fault SPEC            inject one fault: KIND[,ch=..,t0=S,dur=S,p=P,value=X,delay_ms=N,jitter_ms=N]\n"
    "                          KIND drop|crc|freeze|dataid|dup|reorder|stuck|sat|bias|delay|linkdown\n"
    "                          (host_sim/can/README.md; dup, reorder, delay, linkdown need --realtime)\n"
    "  --fault-seed N          seed of the fault's random draws (default 1)\n"
    "  --exec-at S:CMD         at simulated time S run /bin/sh -c CMD in the background (e.g. restart the "
    "ECU)\n"
    "  --check                 validate the options, parameters and scenario (no CAN), then exit\n"
    "  --quiet                 no progress lines\n";

static volatile sig_atomic_t g_stop = 0;
static void on_signal(int s)
{
    (void)s;
    g_stop = 1;
}

static int die2(const char *fmt, const char *a, const char *b)
{
    fprintf(stderr, "mrobs-hostsim: error: ");
    fprintf(stderr, fmt, a, b);
    fputc('\n', stderr);
    return 2;
}

static int64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + (int64_t)ts.tv_nsec;
}

static int64_t wall_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (int64_t)ts.tv_sec * 1000000 + (int64_t)(ts.tv_nsec / 1000);
}

static void hex(char *dst, const uint8_t *d, uint32_t n)
{
    static const char H[] = "0123456789ABCDEF";
    for (uint32_t i = 0; i < n; ++i) {
        dst[2 * i] = H[d[i] >> 4];
        dst[2 * i + 1] = H[d[i] & 15u];
    }
    dst[2 * n] = '\0';
}

/* One sample in flight. */
typedef struct {
    uint64_t k;
    int used;
    double t_s;
    uint8_t counter;         /* sprung alive counter (what SampleCounter echoes) */
    double a_s_bus, a_u_bus; /* values as encoded on the bus (decoded back) */
    double cmd_A, cmd_bus_A;
    uint8_t tx[3][8];
    int64_t tx_ts_ns[3]; /* kernel timestamps of our own echoes (0: not seen) */
    mrobs_plant_output_t truth;
    int rx; /* output received */
    uint8_t rx_data[8];
    int64_t rx_ts_ns;
    uint32_t status, flags, sample_counter;
    uint32_t gap_error_class; /* ObserverOutput.GapErrorClass */
    double v_est, x_est;
    int64_t latency_us;
    uint32_t fault_flags; /* FF_*: what the fault did to this sample */
    int64_t tick_ns;      /* CLOCK_REALTIME when host_sim started the sample (its "now") */
} sample_t;

/* sample_t.fault_flags */
#define FF_ACTIVE 1u /* the fault is active at this sample */
#define FF_FRAME(i)                                                                                          \
    (2u << (i))      /* frame i (0 sprung, 1 unsprung, 2 cmd) dropped/modified/duplicated/held/delayed */
#define FF_VALUE 16u /* an accelerometer value was changed (stuck, sat, bias) */

typedef struct {
    uint64_t frames_sent, frames_tx_failed;
    uint64_t outputs_received, outputs_lost, outputs_unmatched, outputs_duplicate;
    uint64_t crc_errors, counter_errors, length_errors, e2e_lost;
    uint64_t diag_frames, diag_crc_errors;
    uint64_t timer_overruns, late_outputs;
    uint64_t status_count[16];
    uint64_t not_valid_after_warmup;
    uint64_t echo_missing;
    mrobs_hs_hist_t lat;
    mrobs_hs_nrmse_t nrmse;
    int have_diag;
    double diag_t_s;
    uint32_t diag[24];
} run_stats_t;

enum {
    D_STATUS,
    D_S_CRC,
    D_S_SEQ,
    D_S_LOST,
    D_S_TO,
    D_U_CRC,
    D_U_SEQ,
    D_U_LOST,
    D_U_TO,
    D_C_CRC,
    D_C_SEQ,
    D_C_LOST,
    D_C_TO,
    D_REJ,
    D_DL,
    D_RXDROP,
    D_TXERR,
    D_BUSOFF,
    D_UPTIME,
    D_N
};
static const char *const DIAG_NAMES[D_N] = {"status",
                                            "sprung_crc_errors",
                                            "sprung_seq_errors",
                                            "sprung_lost",
                                            "sprung_timeouts",
                                            "unsprung_crc_errors",
                                            "unsprung_seq_errors",
                                            "unsprung_lost",
                                            "unsprung_timeouts",
                                            "current_crc_errors",
                                            "current_seq_errors",
                                            "current_lost",
                                            "current_timeouts",
                                            "rejected_samples",
                                            "deadline_misses",
                                            "rx_drops",
                                            "tx_errors",
                                            "bus_off_events",
                                            "uptime_s"};

static run_stats_t g_st; /* large (histogram): static, not on the stack */
static hf_fault_t g_fault;
static int g_lockstep = 1;
static uint64_t g_next_out_k; /* lock-step: the oldest sample still waiting for its output */
static sample_t g_ring[RING];
static mrobs_plant_t g_plant;
/* Record buffer: small on purpose. In the vcan guest a flush of 1 MB cost the one emulated CPU ~4 ms
 * of guest time (icount), a stall of both real-time loops every ~2.3 s; 32 KB flushes take well
 * under a period. */
static char g_rec_buf[1 << 15];

typedef struct {
    FILE *rec;
    double dt_s;
    uint32_t warmup_samples;
#ifdef MROBS_HAVE_LCM
    lcm_eventlog_t *log; /* --lcm-log: the file format of LCM's file:// provider */
    int64_t log_events;
    lcm_t *live; /* --lcm-url */
#endif
} ctx_t;

#ifdef MROBS_HAVE_LCM
static uint8_t g_lcm_buf[1024];
/* One encoded message (in g_lcm_buf) to the log and the live URL. The log is written with
 * lcm_eventlog_write_event() from a caller-owned event, not through a file:// lcm_t: liblcm
 * 1.5.3's file provider callocs per lcm_publish (measured by test/integration's allocation
 * test), the eventlog writer only fwrite()s; udpm:// lcm_publish does not allocate. */
static void lcm_pub(ctx_t *cx, const char *ch, int len, int64_t utime)
{
    if (len <= 0) {
        return;
    }
    if (cx->log) {
        lcm_eventlog_event_t ev;
        ev.eventnum = cx->log_events++;
        ev.timestamp = utime;
        ev.channellen = (int32_t)strlen(ch);
        ev.datalen = len;
        ev.channel = (char *)(uintptr_t)ch; /* not written through */
        ev.data = g_lcm_buf;
        (void)lcm_eventlog_write_event(cx->log, &ev);
    }
    if (cx->live) {
        (void)lcm_publish(cx->live, ch, g_lcm_buf, (unsigned int)len);
    }
}
#endif

static void publish_stats(ctx_t *cx, uint64_t samples, double t_s)
{
#ifdef MROBS_HAVE_LCM
    if (!cx->log && !cx->live) {
        return;
    }
    mrobs_can_stats_t m;
    memset(&m, 0, sizeof m);
    m.utime = wall_us();
    m.samples = (int64_t)samples;
    m.t_s = t_s;
    m.frames_sent = (int64_t)g_st.frames_sent;
    m.frames_received = (int64_t)g_st.outputs_received;
    m.outputs_lost = (int64_t)g_st.outputs_lost;
    m.crc_errors = (int64_t)(g_st.crc_errors + g_st.diag_crc_errors);
    m.counter_errors = (int64_t)g_st.counter_errors;
    m.deadline_misses = (int64_t)(g_st.timer_overruns + g_st.late_outputs);
    m.latency_p50_us = (int32_t)mrobs_hs_hist_quantile(&g_st.lat, 0.5);
    m.latency_p99_us = (int32_t)mrobs_hs_hist_quantile(&g_st.lat, 0.99);
    m.latency_p999_us = (int32_t)mrobs_hs_hist_quantile(&g_st.lat, 0.999);
    m.latency_max_us = (int32_t)g_st.lat.max_us;
    m.nrmse = mrobs_hs_nrmse(&g_st.nrmse);
    m.diag_frames = (int64_t)g_st.diag_frames;
    m.ecu_crc_errors = (int32_t)(g_st.diag[D_S_CRC] + g_st.diag[D_U_CRC] + g_st.diag[D_C_CRC]);
    m.ecu_seq_errors = (int32_t)(g_st.diag[D_S_SEQ] + g_st.diag[D_U_SEQ] + g_st.diag[D_C_SEQ]);
    m.ecu_lost = (int32_t)(g_st.diag[D_S_LOST] + g_st.diag[D_U_LOST] + g_st.diag[D_C_LOST]);
    m.ecu_timeouts = (int32_t)(g_st.diag[D_S_TO] + g_st.diag[D_U_TO] + g_st.diag[D_C_TO]);
    m.ecu_deadline_misses = (int32_t)g_st.diag[D_DL];
    m.ecu_rx_drops = (int32_t)g_st.diag[D_RXDROP];
    m.ecu_rejected_samples = (int32_t)g_st.diag[D_REJ];
    lcm_pub(cx, "MROBS_CAN_STATS", mrobs_can_stats_t_encode(g_lcm_buf, 0, (int)sizeof g_lcm_buf, &m),
            m.utime);
#else
    (void)cx;
    (void)samples;
    (void)t_s;
#endif
}

/* Sample s is done (output received or given up): statistics, record row, telemetry. */
static void finalize(ctx_t *cx, sample_t *s)
{
    const mrobs_plant_output_t *o = &s->truth;
    if (!s->rx) {
        g_st.outputs_lost++;
    } else {
        if (s->status < 16u) {
            g_st.status_count[s->status]++;
        }
        if (s->k >= cx->warmup_samples && s->status != MROBS_CAN_OBSERVER_OUTPUT_STATUS_VALID_CHOICE) {
            g_st.not_valid_after_warmup++;
        }
        if (s->t_s >= NRMSE_SKIP_S - 1e-9) {
            mrobs_hs_nrmse_add(&g_st.nrmse, s->v_est, o->v_rel_true_mps);
        }
    }
    if (cx->rec) {
        char tx0[17], tx1[17], tx2[17], rxh[17];
        hex(tx0, s->tx[0], 4);
        hex(tx1, s->tx[1], 4);
        hex(tx2, s->tx[2], 4);
        if (s->rx) {
            hex(rxh, s->rx_data, 8);
        } else {
            rxh[0] = '\0';
        }
        fprintf(cx->rec,
                "%" PRIu64 ",%.6f,%u,%.6g,%.6g,%.9g,%.6g,%s,%s,%s,%" PRId64 ",%" PRId64 ",%" PRId64
                ",%.9g,%.9g,%.9g,%d,%s,%" PRId64 ",%u,%u,%u,%.6g,%.6g,%" PRId64 ",%u,%" PRId64 ",%u\n",
                s->k, s->t_s, (unsigned)s->counter, s->a_s_bus, s->a_u_bus, s->cmd_A, s->cmd_bus_A, tx0, tx1,
                tx2, s->tx_ts_ns[0], s->tx_ts_ns[1], s->tx_ts_ns[2], o->v_rel_true_mps, o->x_rel_true_m,
                o->current_true_A, s->rx, rxh, s->rx ? s->rx_ts_ns : (int64_t)0, s->status, s->flags,
                s->sample_counter, s->rx ? s->v_est : 0.0, s->rx ? s->x_est : 0.0, s->rx ? s->latency_us : -1,
                s->fault_flags, s->tick_ns, s->gap_error_class);
    }
#ifdef MROBS_HAVE_LCM
    if (cx->log || cx->live) {
        const int64_t now = wall_us();
        mrobs_truth_t t;
        t.utime = now;
        t.sample = (int64_t)s->k;
        t.t_s = s->t_s;
        t.v_rel_mps = o->v_rel_true_mps;
        t.x_rel_m = o->x_rel_true_m;
        t.z_bw_m = o->z_bw_true;
        t.current_A = o->current_true_A;
        t.current_cmd_A = s->cmd_A;
        t.road_m = o->road_m;
        t.damper_force_N = o->damper_force_N;
        t.accel_sprung_mps2 = s->a_s_bus;
        t.accel_unsprung_mps2 = s->a_u_bus;
        t.accel_sprung_true_mps2 = o->accel_sprung_true_mps2;
        t.accel_unsprung_true_mps2 = o->accel_unsprung_true_mps2;
        t.plant_status = (int32_t)o->status;
        lcm_pub(cx, "MROBS_TRUTH", mrobs_truth_t_encode(g_lcm_buf, 0, (int)sizeof g_lcm_buf, &t), now);
        mrobs_estimate_t e;
        e.utime = now;
        e.sample = (int64_t)s->k;
        e.t_s = s->t_s;
        e.received = (int8_t)(s->rx ? 1 : 0);
        e.status = (int8_t)s->status;
        e.input_flags = (int16_t)s->flags;
        e.sample_counter = (int8_t)s->sample_counter;
        e.gap_error_class = (int8_t)s->gap_error_class;
        e.v_rel_mps = s->rx ? s->v_est : 0.0;
        e.x_rel_m = s->rx ? s->x_est : 0.0;
        e.v_rel_true_mps = o->v_rel_true_mps;
        e.v_rel_error_mps = s->rx ? s->v_est - o->v_rel_true_mps : 0.0;
        e.latency_us = s->rx ? (int32_t)s->latency_us : -1;
        lcm_pub(cx, "MROBS_ESTIMATE", mrobs_estimate_t_encode(g_lcm_buf, 0, (int)sizeof g_lcm_buf, &e), now);
    }
#endif
    s->used = 0;
}

/* Lock-step: the ECU steps once per sample, in order, so its outputs come in sample order: the
 * output is the oldest sample still waiting whose sprung counter is c, or, for c = 15 (the step
 * had no accepted sprung frame: dropped, corrupt, repeated), the oldest one waiting. */
static sample_t *match_sequential(uint64_t next_k, uint8_t c)
{
    uint64_t j = g_next_out_k;
    if (next_k > 32u && j < next_k - 32u) {
        j = next_k - 32u;
    }
    for (; j < next_k; ++j) {
        sample_t *s = &g_ring[j & (RING - 1u)];
        if (!s->used || s->k != j || s->rx) {
            continue;
        }
        if (c == 15u || s->counter == c) {
            g_next_out_k = j + 1u;
            return s;
        }
    }
    return NULL;
}

/* The in-flight sample whose sprung counter is c (newest first), or NULL. Real time, c = 15 (no
 * sprung frame in that step): the newest sample, if it has no output yet (the ECU steps at whole
 * ms on the frames host_sim sent 400 us before, so an output arrives before the next sample). */
static sample_t *match_counter(uint64_t next_k, uint8_t c)
{
    if (g_lockstep) {
        return match_sequential(next_k, c);
    }
    if (c == 15u) {
        sample_t *s = next_k ? &g_ring[(next_k - 1u) & (RING - 1u)] : NULL;
        return (s && s->used && !s->rx) ? s : NULL;
    }
    for (uint32_t back = 1; back <= 15u && back <= next_k; ++back) {
        sample_t *s = &g_ring[(next_k - back) & (RING - 1u)];
        if (s->used && s->counter == c) {
            return s;
        }
    }
    return NULL;
}

typedef struct {
    mrobs_e2e_rx_t out_rx, diag_rx;
} rx_state_t;

/* Handle one received frame. Returns 1 if it completed sample `want` (lock-step), else 0. */
static int handle_frame(const mrobs_can_frame_t *f, int64_t ts_ns, int own, uint64_t next_k, rx_state_t *rs,
                        const sample_t *want, double period_us)
{
    if (own) {
        int idx = f->id == MROBS_CAN_ACCEL_SPRUNG_FRAME_ID         ? 0
                  : f->id == MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID     ? 1
                  : f->id == MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID ? 2
                                                                   : -1;
        if (idx < 0 || f->len < 2u) {
            return 0;
        }
        /* our echo carries our own counter: the newest sample with these bytes */
        for (uint32_t back = 1; back <= 15u && back <= next_k; ++back) {
            sample_t *s = &g_ring[(next_k - back) & (RING - 1u)];
            if (s->used && s->tx_ts_ns[idx] == 0 && memcmp(s->tx[idx], f->data, 4) == 0) {
                s->tx_ts_ns[idx] = ts_ns;
                break;
            }
        }
        return 0;
    }
    const uint32_t now_us = (uint32_t)(mono_ns() / 1000);
    if (f->id == MROBS_CAN_OBSERVER_DIAG_FRAME_ID) {
        const mrobs_e2e_status_t st =
            mrobs_e2e_check(&mrobs_can_e2e_observer_diag, &rs->diag_rx, f->data, f->len, now_us);
        if (st == MROBS_E2E_BAD_CRC) {
            g_st.diag_crc_errors++;
            return 0;
        }
        if (!mrobs_e2e_accepted(st)) {
            return 0;
        }
        struct mrobs_can_observer_diag_t d;
        if (mrobs_can_observer_diag_unpack(&d, f->data, f->len) != 0) {
            return 0;
        }
        g_st.diag_frames++;
        g_st.have_diag = 1;
        g_st.diag[D_STATUS] = d.status;
        g_st.diag[D_S_CRC] = d.sprung_crc_errors;
        g_st.diag[D_S_SEQ] = d.sprung_seq_errors;
        g_st.diag[D_S_LOST] = d.sprung_lost;
        g_st.diag[D_S_TO] = d.sprung_timeouts;
        g_st.diag[D_U_CRC] = d.unsprung_crc_errors;
        g_st.diag[D_U_SEQ] = d.unsprung_seq_errors;
        g_st.diag[D_U_LOST] = d.unsprung_lost;
        g_st.diag[D_U_TO] = d.unsprung_timeouts;
        g_st.diag[D_C_CRC] = d.current_crc_errors;
        g_st.diag[D_C_SEQ] = d.current_seq_errors;
        g_st.diag[D_C_LOST] = d.current_lost;
        g_st.diag[D_C_TO] = d.current_timeouts;
        g_st.diag[D_REJ] = d.rejected_samples;
        g_st.diag[D_DL] = d.deadline_misses;
        g_st.diag[D_RXDROP] = d.rx_drops;
        g_st.diag[D_TXERR] = d.tx_errors;
        g_st.diag[D_BUSOFF] = d.bus_off_events;
        g_st.diag[D_UPTIME] = d.uptime_s;
        g_st.diag_t_s = next_k > 0 ? g_ring[(next_k - 1u) & (RING - 1u)].t_s : 0.0;
        return 0;
    }
    if (f->id != MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID) {
        return 0;
    }
    const mrobs_e2e_status_t st =
        mrobs_e2e_check(&mrobs_can_e2e_observer_output, &rs->out_rx, f->data, f->len, now_us);
    switch (st) {
    case MROBS_E2E_BAD_CRC:
        g_st.crc_errors++;
        return 0;
    case MROBS_E2E_BAD_LENGTH:
    case MROBS_E2E_BAD_COUNTER:
        g_st.length_errors++;
        return 0;
    case MROBS_E2E_REPEATED:
    case MROBS_E2E_WRONG_SEQUENCE:
        g_st.counter_errors++;
        return 0;
    case MROBS_E2E_OK_SOME_LOST:
        g_st.e2e_lost = rs->out_rx.lost;
        break;
    default:
        break;
    }
    if (!mrobs_e2e_accepted(st)) {
        return 0;
    }
    struct mrobs_can_observer_output_t m;
    if (mrobs_can_observer_output_unpack(&m, f->data, f->len) != 0) {
        g_st.length_errors++;
        return 0;
    }
    sample_t *s = match_counter(next_k, m.sample_counter);
    if (!s) {
        g_st.outputs_unmatched++;
        return 0;
    }
    if (s->rx) {
        g_st.outputs_duplicate++;
        return 0;
    }
    s->rx = 1;
    memcpy(s->rx_data, f->data, 8);
    s->rx_ts_ns = ts_ns;
    s->status = m.status;
    s->sample_counter = m.sample_counter;
    s->gap_error_class = m.gap_error_class;
    s->flags = (uint32_t)m.sprung_invalid | ((uint32_t)m.unsprung_invalid << 1) |
               ((uint32_t)m.current_invalid << 2) | ((uint32_t)m.sprung_e2e_error << 3) |
               ((uint32_t)m.unsprung_e2e_error << 4) | ((uint32_t)m.current_e2e_error << 5) |
               ((uint32_t)m.sensor_fault << 6) | ((uint32_t)m.output_clipped << 7);
    s->v_est = mrobs_can_observer_output_rel_velocity_decode(m.rel_velocity);
    s->x_est = mrobs_can_observer_output_rel_displacement_decode(m.rel_displacement);
    g_st.outputs_received++;
    /* latency: the later accelerometer frame (unsprung, sent last) on the bus -> output on the bus */
    const int64_t t_in = s->tx_ts_ns[1] > s->tx_ts_ns[0] ? s->tx_ts_ns[1] : s->tx_ts_ns[0];
    if (t_in > 0 && ts_ns > 0) {
        s->latency_us = (ts_ns - t_in) / 1000;
        mrobs_hs_hist_add(&g_st.lat, s->latency_us);
        if ((double)s->latency_us > period_us) {
            g_st.late_outputs++;
        }
    } else {
        s->latency_us = -1;
        g_st.echo_missing++;
    }
    return s == want;
}

static double clampd(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Encode the plant sample into the three frames of slot s (values as on the bus kept). */
static void build_frames(sample_t *s, const mrobs_plant_output_t *o, double cmd_A, mrobs_e2e_tx_t tx[3],
                         mrobs_can_frame_t fr[3])
{
    memset(fr, 0, 3 * sizeof fr[0]);
    const uint8_t fl = (uint8_t)(MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS);
    {
        struct mrobs_can_accel_sprung_t m;
        mrobs_can_accel_sprung_init(&m);
        /* raw = round(a / LSB), saturating at the field ends (the DBC's saturation codes) */
        const double raw = clampd(round(o->accel_sprung_mps2 / 0.002), -32768.0, 32767.0);
        m.accel = (int16_t)raw;
        m.sensor_status = (raw <= -32768.0 || raw >= 32767.0 || (o->status & MROBS_SIM_SAT_SPRUNG))
                              ? MROBS_CAN_ACCEL_SPRUNG_SENSOR_STATUS_SATURATED_CHOICE
                              : MROBS_CAN_ACCEL_SPRUNG_SENSOR_STATUS_OK_CHOICE;
        fr[0].id = MROBS_CAN_ACCEL_SPRUNG_FRAME_ID;
        fr[0].len = MROBS_CAN_ACCEL_SPRUNG_LENGTH;
        fr[0].flags = fl;
        (void)mrobs_can_accel_sprung_pack(fr[0].data, &m, sizeof fr[0].data);
        s->a_s_bus = mrobs_can_accel_sprung_accel_decode(m.accel);
    }
    {
        struct mrobs_can_accel_unsprung_t m;
        mrobs_can_accel_unsprung_init(&m);
        const double raw = clampd(round(o->accel_unsprung_mps2 / 0.01), -32768.0, 32767.0);
        m.accel = (int16_t)raw;
        m.sensor_status = (raw <= -32768.0 || raw >= 32767.0 || (o->status & MROBS_SIM_SAT_UNSPRUNG))
                              ? MROBS_CAN_ACCEL_UNSPRUNG_SENSOR_STATUS_SATURATED_CHOICE
                              : MROBS_CAN_ACCEL_UNSPRUNG_SENSOR_STATUS_OK_CHOICE;
        fr[1].id = MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID;
        fr[1].len = MROBS_CAN_ACCEL_UNSPRUNG_LENGTH;
        fr[1].flags = fl;
        (void)mrobs_can_accel_unsprung_pack(fr[1].data, &m, sizeof fr[1].data);
        s->a_u_bus = mrobs_can_accel_unsprung_accel_decode(m.accel);
    }
    {
        struct mrobs_can_damper_current_cmd_t m;
        mrobs_can_damper_current_cmd_init(&m);
        m.current = (uint16_t)clampd(round(cmd_A / 0.0001), 0.0, 65535.0);
        fr[2].id = MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID;
        fr[2].len = MROBS_CAN_DAMPER_CURRENT_CMD_LENGTH;
        fr[2].flags = fl;
        (void)mrobs_can_damper_current_cmd_pack(fr[2].data, &m, sizeof fr[2].data);
        s->cmd_bus_A = mrobs_can_damper_current_cmd_current_decode(m.current);
    }
    (void)mrobs_e2e_protect(&mrobs_can_e2e_accel_sprung, &tx[0], fr[0].data, fr[0].len);
    (void)mrobs_e2e_protect(&mrobs_can_e2e_accel_unsprung, &tx[1], fr[1].data, fr[1].len);
    (void)mrobs_e2e_protect(&mrobs_can_e2e_damper_current_cmd, &tx[2], fr[2].data, fr[2].len);
    s->counter = (uint8_t)(fr[0].data[1] & 0x0Fu);
    for (int i = 0; i < 3; ++i) {
        memcpy(s->tx[i], fr[i].data, 4);
        s->tx_ts_ns[i] = 0;
    }
}

/* ---- fault campaign: sending, the delay queue, the link, the lock-step wait ---- */
typedef struct {
    mrobs_can_frame_t f;
    uint64_t due_k;
} queued_t;
#define QLEN 512u
static queued_t g_q[QLEN];
static uint32_t g_q_n;
static uint64_t g_q_last_due[3];
static mrobs_can_frame_t g_held[3];
static int g_held_have[3];

static void send_counted(mrobs_hs_can_t *can, const mrobs_can_frame_t *f)
{
    if (mrobs_hs_can_send(can, f) == 0) {
        g_st.frames_sent++;
    } else {
        g_st.frames_tx_failed++;
    }
}

static int enqueue(const mrobs_can_frame_t *f, uint64_t due_k)
{
    if (g_q_n >= QLEN) {
        return -1;
    }
    g_q[g_q_n].f = *f;
    g_q[g_q_n].due_k = due_k;
    g_q_n++;
    return 0;
}

/* Send the queued frames due at sample k, in the order they were queued. */
static void flush_queue(mrobs_hs_can_t *can, uint64_t k)
{
    uint32_t keep = 0u;
    for (uint32_t i = 0u; i < g_q_n; ++i) {
        if (g_q[i].due_k <= k) {
            send_counted(can, &g_q[i].f);
        } else {
            g_q[keep++] = g_q[i];
        }
    }
    g_q_n = keep;
}

/* The interface up or down (SIOCSIFFLAGS; needs CAP_NET_ADMIN: root in the vcan guest). */
static int set_link(const char *ifname, int up)
{
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) {
        return -1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
    int rc = ioctl(fd, SIOCGIFFLAGS, &ifr);
    if (rc == 0) {
        if (up) {
            ifr.ifr_flags = (short)(ifr.ifr_flags | IFF_UP);
        } else {
            ifr.ifr_flags = (short)(ifr.ifr_flags & ~IFF_UP);
        }
        rc = ioctl(fd, SIOCSIFFLAGS, &ifr);
    }
    const int e = errno;
    close(fd);
    errno = e;
    return rc;
}

/* Lock-step: receive until want has its output or wait_ns passed. 0, or -1 on a CAN error. */
static int lockstep_wait(mrobs_hs_can_t *can, rx_state_t *rs, sample_t *want, uint64_t next_k,
                         int64_t wait_ns, double period_us)
{
    const int64_t end = mono_ns() + wait_ns;
    while (!want->rx && !g_stop) {
        const int64_t left = end - mono_ns();
        if (left <= 0) {
            break;
        }
        mrobs_can_frame_t f;
        int64_t ts;
        int own;
        const int r = mrobs_hs_can_recv(can, &f, &ts, &own, left);
        if (r < 0) {
            return -1;
        }
        if (r == 0) {
            break;
        }
        (void)handle_frame(&f, ts, own, next_k, rs, want, period_us);
    }
    return 0;
}

static int parse_num(const char *opt, const char *s, double *v, double lo, double hi)
{
    char *end = NULL;
    errno = 0;
    const double x = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE || !isfinite(x) || x < lo || x > hi) {
        fprintf(stderr, "mrobs-hostsim: error: %s: '%s' is not a number in [%g, %g]\n", opt, s, lo, hi);
        return -1;
    }
    *v = x;
    return 0;
}

static void json_hist(FILE *f, const mrobs_hs_hist_t *h)
{
    fprintf(f,
            "{\"n\": %" PRIu64 ", \"p50\": %" PRId64 ", \"p99\": %" PRId64 ", \"p999\": %" PRId64
            ", \"max\": %" PRId64 ", \"min\": %" PRId64 ", \"mean\": %.3f}",
            h->n, mrobs_hs_hist_quantile(h, 0.5), mrobs_hs_hist_quantile(h, 0.99),
            mrobs_hs_hist_quantile(h, 0.999), h->max_us, h->min_us, h->n ? h->sum_us / (double)h->n : -1.0);
}

/* Real-time practice: touch the stack the run will need before it starts, so that no page is
 * faulted in later (a deeper call, e.g. the first progress line's float formatting, once added a
 * 4 kB anonymous page 5-15 s into a soak run, and the soak's flat-memory check saw it). */
#define PREFAULT_STACK_BYTES (256u * 1024u)
static void prefault_stack(void)
{
    volatile unsigned char buf[PREFAULT_STACK_BYTES];
    for (size_t i = 0; i < sizeof buf; i += 4096u)
        buf[i] = 0u;
    buf[sizeof buf - 1u] = 0u;
}

int main(int argc, char **argv)
{
    enum {
        O_CAN = 1000,
        O_SCEN,
        O_PLANT,
        O_DESIGN,
        O_SPENCER,
        O_PARAMS,
        O_DUR,
        O_CURRENT,
        O_SEED,
        O_LOCK,
        O_RT,
        O_REPLY,
        O_START,
        O_PHASE,
        O_REC,
        O_STATS,
        O_LCMLOG,
        O_LCMURL,
        O_QUIET,
        O_CHECK,
        O_FAULT,
        O_FSEED,
        O_EXEC,
        O_HELP
    };
    static const struct option opts[] = {{"can", required_argument, 0, O_CAN},
                                         {"scenario", required_argument, 0, O_SCEN},
                                         {"plant", required_argument, 0, O_PLANT},
                                         {"design", required_argument, 0, O_DESIGN},
                                         {"spencer-fit", required_argument, 0, O_SPENCER},
                                         {"params", required_argument, 0, O_PARAMS},
                                         {"duration", required_argument, 0, O_DUR},
                                         {"current", required_argument, 0, O_CURRENT},
                                         {"seed", required_argument, 0, O_SEED},
                                         {"lockstep", no_argument, 0, O_LOCK},
                                         {"realtime", no_argument, 0, O_RT},
                                         {"reply-timeout-ms", required_argument, 0, O_REPLY},
                                         {"start-timeout-ms", required_argument, 0, O_START},
                                         {"record", required_argument, 0, O_REC},
                                         {"phase-us", required_argument, 0, O_PHASE},
                                         {"stats", required_argument, 0, O_STATS},
                                         {"lcm-log", required_argument, 0, O_LCMLOG},
                                         {"lcm-url", required_argument, 0, O_LCMURL},
                                         {"quiet", no_argument, 0, O_QUIET},
                                         {"help", no_argument, 0, O_HELP},
                                         {"check", no_argument, 0, O_CHECK},
                                         {"fault", required_argument, 0, O_FAULT},
                                         {"fault-seed", required_argument, 0, O_FSEED},
                                         {"exec-at", required_argument, 0, O_EXEC},
                                         {0, 0, 0, 0}};
    const char *ifname = NULL, *scen = "paper-2hz-low", *plant_name = NULL, *design = NULL, *spencer = NULL,
               *params = NULL, *current = NULL, *rec_path = NULL, *stats_path = NULL, *lcm_log = NULL,
               *lcm_url = NULL, *fault_spec = NULL, *exec_at = NULL;
    double fault_seed = 1.0, exec_at_s = -1.0;
    double duration = -1.0, reply_ms = 1000.0, start_ms = 10000.0, seedd = 1.0, phase_us = 600.0;
    int realtime = 0, quiet = 0, check = 0;
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case O_CAN:
            ifname = optarg;
            break;
        case O_SCEN:
            scen = optarg;
            break;
        case O_PLANT:
            plant_name = optarg;
            break;
        case O_DESIGN:
            design = optarg;
            break;
        case O_SPENCER:
            spencer = optarg;
            break;
        case O_PARAMS:
            params = optarg;
            break;
        case O_CURRENT:
            current = optarg;
            break;
        case O_REC:
            rec_path = optarg;
            break;
        case O_STATS:
            stats_path = optarg;
            break;
        case O_LCMLOG:
            lcm_log = optarg;
            break;
        case O_LCMURL:
            lcm_url = optarg;
            break;
        case O_LOCK:
            realtime = 0;
            break;
        case O_RT:
            realtime = 1;
            break;
        case O_QUIET:
            quiet = 1;
            break;
        case O_CHECK:
            check = 1;
            break;
        case O_FAULT:
            fault_spec = optarg;
            break;
        case O_FSEED:
            if (parse_num("--fault-seed", optarg, &fault_seed, 0.0, 9007199254740992.0) != 0 ||
                fault_seed != floor(fault_seed)) {
                return die2("--fault-seed: '%s' is not an unsigned integer%s", optarg, "");
            }
            break;
        case O_EXEC: {
            char *colon = strchr(optarg, ':');
            char *end = NULL;
            if (colon) {
                *colon = '\0';
                exec_at_s = strtod(optarg, &end);
            }
            if (!colon || end == optarg || *end != '\0' || !(exec_at_s >= 0.0) || colon[1] == '\0') {
                return die2("--exec-at: '%s' is not S:COMMAND (S >= 0 simulated seconds)%s", optarg, "");
            }
            exec_at = colon + 1;
            break;
        }
        case O_HELP:
            printf(USAGE, mrobs_scenario_names());
            return 0;
        case O_DUR:
            if (parse_num("--duration", optarg, &duration, 1e-3, 1e6) != 0)
                return 2;
            break;
        case O_REPLY:
            if (parse_num("--reply-timeout-ms", optarg, &reply_ms, 1.0, 600000.0) != 0)
                return 2;
            break;
        case O_PHASE:
            if (parse_num("--phase-us", optarg, &phase_us, 0.0, 999.0) != 0)
                return 2;
            break;
        case O_START:
            if (parse_num("--start-timeout-ms", optarg, &start_ms, 1.0, 600000.0) != 0)
                return 2;
            break;
        case O_SEED:
            if (parse_num("--seed", optarg, &seedd, 0.0, 9007199254740992.0) != 0 || seedd != floor(seedd)) {
                return die2("--seed: '%s' is not an unsigned integer%s", optarg, "");
            }
            break;
        default:
            if (optopt)
                return die2("option '%s' needs a value or is unknown (see --help)%s", argv[optind - 1], "");
            return die2("unknown option '%s' (see --help)%s", argv[optind - 1], "");
        }
    }
    if (optind < argc)
        return die2("unexpected argument '%s'%s", argv[optind], "");
    if (!ifname && !check)
        return die2("--can IFACE is required (e.g. --can vcan0)%s%s", "", "");
    {
        char ferr[256];
        if (hf_parse(fault_spec, (uint64_t)fault_seed, &g_fault, ferr, sizeof ferr) != 0)
            return die2("%s%s", ferr, "");
        const hf_kind_t fk = g_fault.kind;
        /* lock-step: the ECU's clock is the accelerometer frames (a step per sample with both
         * halves or the next sample's first frame), so timing faults have no meaning there */
        if (!realtime && (fk == HF_DUP || fk == HF_REORDER || fk == HF_DELAY || fk == HF_LINKDOWN))
            return die2("--fault %s: needs --realtime (lock-step steps on the frames themselves)%s",
                        hf_kind_name(fk), "");
        if (!realtime && fk == HF_DROP && g_fault.p >= 1.0 && (g_fault.ch_mask & 3u) == 3u)
            return die2(
                "--fault drop,ch=%s with p=1: no accelerometer frame at all stops the lock-step ECU's "
                "clock; use --realtime%s",
                (g_fault.ch_mask & 4u) ? "all" : "accel", "");
    }
    g_lockstep = !realtime;

    mrobs_err_t err = {{0}};
    mrobs_plant_params_t p;
    mrobs_plant_params_default(&p);
    if (design && mrobs_params_load_design_json(design, &p, &err) != 0)
        return die2("%s%s", err.msg, "");
    if (spencer && mrobs_params_load_spencer_json(spencer, &p, &err) != 0)
        return die2("%s%s", err.msg, "");
    if (params && mrobs_params_load_kv(params, &p, &err) != 0)
        return die2("%s%s", err.msg, "");
    if (plant_name) {
        if (strcmp(plant_name, "bouc-wen") == 0) {
            p.model = MROBS_DAMPER_BOUC_WEN;
        } else if (strcmp(plant_name, "spencer") == 0) {
            p.model = MROBS_DAMPER_SPENCER;
        } else {
            return die2("--plant: '%s' unknown; want bouc-wen or spencer%s", plant_name, "");
        }
    }
    /* The bus is the sensor's output stage: quantise to the DBC LSB and saturate at the DBC range
     * inside the sensor model, so the plant's record and the frames carry the same values. */
    p.sensor_sprung.lsb_mps2 = 0.002;
    p.sensor_unsprung.lsb_mps2 = 0.01;
    if (p.sensor_sprung.range_mps2 > 65.534)
        p.sensor_sprung.range_mps2 = 65.534;
    if (p.sensor_unsprung.range_mps2 > 327.67)
        p.sensor_unsprung.range_mps2 = 327.67;
    if (fabs(p.dt_s - 1e-3) > 1e-12) {
        return die2("plant dt_s must be 0.001 s (the DBC's 1 ms cycle)%s%s", "", "");
    }
    if (mrobs_plant_params_validate(&p, &err) != 0)
        return die2("%s%s", err.msg, "");
    mrobs_scenario_t sc;
    if (mrobs_scenario_from_name(scen, &sc, &err) != 0)
        return die2("%s%s", err.msg, "");
    sc.seed = (uint64_t)seedd;
    if (duration > 0.0)
        sc.duration_s = duration;
    if (current && mrobs_current_spec_parse(current, &sc.current, &err) != 0)
        return die2("%s%s", err.msg, "");

    if (check) {
        if (mrobs_plant_init(&g_plant, &p, &sc, &err) != 0)
            return die2("%s%s", err.msg, "");
        mrobs_plant_free(&g_plant);
        printf("mrobs-hostsim: check ok: scenario %s, %s plant, %.3f s, %s\n", scen,
               p.model == MROBS_DAMPER_SPENCER ? "spencer" : "bouc-wen", sc.duration_s,
               realtime ? "realtime" : "lockstep");
        return 0;
    }
    ctx_t cx;
    memset(&cx, 0, sizeof cx);
    cx.dt_s = p.dt_s;
    cx.warmup_samples = 200u; /* the ECU's default warm-up (mrobs_app_default_config) */
#ifdef MROBS_HAVE_LCM
    if (lcm_log) {
        cx.log = lcm_eventlog_create(lcm_log, "w");
        if (!cx.log)
            return die2("--lcm-log %s: cannot open the LCM log for writing (%s)", lcm_log, strerror(errno));
    }
    if (lcm_url) {
        cx.live = lcm_create(lcm_url);
        if (!cx.live)
            return die2("--lcm-url %s: lcm_create failed (multicast route? see host_sim/can/README.md)%s",
                        lcm_url, "");
    }
#else
    if (lcm_log || lcm_url)
        return die2("--lcm-log/--lcm-url: built without LCM%s%s", "", "");
#endif

    const uint32_t ids[] = {MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID, MROBS_CAN_OBSERVER_DIAG_FRAME_ID,
                            MROBS_CAN_ACCEL_SPRUNG_FRAME_ID, MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID,
                            MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID};
    mrobs_hs_can_t can;
    char cerr[256];
    if (mrobs_hs_can_open(&can, ifname, ids, 5u, cerr, sizeof cerr) != 0)
        return die2("%s%s", cerr, "");

    if (mrobs_plant_init(&g_plant, &p, &sc, &err) != 0) {
        mrobs_hs_can_close(&can);
        return die2("%s%s", err.msg, "");
    }
    if (rec_path) {
        cx.rec = fopen(rec_path, "w");
        if (!cx.rec) {
            fprintf(stderr, "mrobs-hostsim: error: --record %s: %s\n", rec_path, strerror(errno));
            return 2;
        }
        setvbuf(cx.rec, g_rec_buf, _IOFBF, sizeof g_rec_buf);
        fputs("k,t_s,counter,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A,current_cmd_bus_A,"
              "tx_sprung,tx_unsprung,tx_cmd,tx_sprung_ts_ns,tx_unsprung_ts_ns,tx_cmd_ts_ns,"
              "v_rel_true_mps,x_rel_true_m,current_true_A,rx,rx_output,rx_ts_ns,status,input_flags,"
              "sample_counter,v_rel_est_mps,x_rel_est_m,latency_us,fault_flags,tick_ns,gap_error_class\n",
              cx.rec);
    }
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    mrobs_hs_hist_init(&g_st.lat);
    prefault_stack();

    int tfd = -1;
    const int64_t period_ns = (int64_t)llround(p.dt_s * 1e9);
    if (realtime) {
        tfd = timerfd_create(CLOCK_MONOTONIC, 0);
        if (tfd < 0)
            return die2("timerfd_create: %s%s", strerror(errno), "");
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        struct itimerspec its;
        memset(&its, 0, sizeof its);
        /* first deadline 1 s away, at whole ms + phase: the ECU's timer runs at whole ms
         * (firmware/port/linux), so the phase fixes where in its period our samples land */
        its.it_value.tv_sec = now.tv_sec + 1;
        its.it_value.tv_nsec = (long)llround(phase_us * 1e3);
        its.it_interval.tv_nsec = (long)period_ns;
        if (timerfd_settime(tfd, TFD_TIMER_ABSTIME, &its, NULL) != 0)
            return die2("timerfd_settime: %s%s", strerror(errno), "");
    }

    const uint64_t n = (uint64_t)llround(g_plant.sc.duration_s / p.dt_s);
    mrobs_e2e_tx_t tx[3] = {{0}, {0}, {0}};
    rx_state_t rs;
    mrobs_e2e_rx_init(&rs.out_rx, (uint32_t)(mono_ns() / 1000));
    mrobs_e2e_rx_init(&rs.diag_rx, (uint32_t)(mono_ns() / 1000));
    const double period_us = p.dt_s * 1e6;
    const int64_t t_wall0 = mono_ns();
    int rc = 0, failed = 0;
    uint64_t k = 0;
    double next_progress_s = 5.0;
    uint32_t silent = 0u; /* lock-step: consecutive samples without an output */
    int open_half = -1;   /* lock-step: the accelerometer frame (0/1) sent alone in the last sample */
    double link_down_t = -1.0, link_up_t = -1.0, exec_t = -1.0;
    const uint16_t data_ids[3] = {mrobs_can_e2e_accel_sprung.data_id, mrobs_can_e2e_accel_unsprung.data_id,
                                  mrobs_can_e2e_damper_current_cmd.data_id};
    if (exec_at)
        signal(SIGCHLD, SIG_IGN); /* --exec-at children are reaped by the kernel */
    mrobs_plant_output_t o;
    /* real time: periods still owed after a timer overrun. The sensors sample on their own clock:
     * when this process was late (an overrun: the timer expired more than once since the last
     * read), the samples of the missed periods are taken and sent at once, back to back, like a
     * sensor's frames queued behind a busy bus. Sending one sample per wake-up instead would slow
     * the plant's clock against the ECU's by one period per overrun, and the ECU, stepping at
     * 1 kHz, would integrate that many extra gap-filled steps (2-3 periods lost in a 4 ms stall of
     * the guest gave 4-5 mm/s of estimate error for seconds, in the fault-free run). */
    uint64_t owed = 0u;
    for (k = 0; k < n && !g_stop; ++k) {
        if (realtime && owed > 0u) {
            --owed;
        } else if (realtime) {
            uint64_t exp = 0;
            /* wait for the deadline, collecting frames meanwhile */
            for (;;) {
                mrobs_can_frame_t f;
                int64_t ts;
                int own;
                const int r = mrobs_hs_can_recv_or(&can, tfd, &f, &ts, &own);
                if (r == 1) {
                    (void)handle_frame(&f, ts, own, k, &rs, NULL, period_us);
                    continue;
                }
                if (r == 2) {
                    if (read(tfd, &exp, sizeof exp) == (ssize_t)sizeof exp)
                        break;
                    if (g_stop)
                        break;
                    continue;
                }
                fprintf(stderr, "mrobs-hostsim: error: CAN receive on %s: %s\n", ifname, strerror(errno));
                rc = 1;
                break;
            }
            if (rc || g_stop)
                break;
            if (exp > 1u) {
                g_st.timer_overruns += exp - 1u;
                owed = exp - 1u;
            }
        }
        /* the slot being reused must be finalised (it is RING samples old) */
        sample_t *s = &g_ring[k & (RING - 1u)];
        if (s->used)
            finalize(&cx, s);
        if (k >= FINALIZE_AFTER) {
            sample_t *old = &g_ring[(k - FINALIZE_AFTER) & (RING - 1u)];
            if (old->used)
                finalize(&cx, old);
        }
        mrobs_plant_output(&g_plant, &o);
        const double cmd = mrobs_plant_scheduled_current(&g_plant);
        memset(s, 0, sizeof *s);
        s->used = 1;
        s->k = k;
        s->t_s = o.t_s;
        s->truth = o;
        s->cmd_A = cmd;
        s->latency_us = -1;
        {
            struct timespec tr;
            clock_gettime(CLOCK_REALTIME, &tr);
            s->tick_ns = (int64_t)tr.tv_sec * 1000000000 + (int64_t)tr.tv_nsec;
        }
        /* fault campaign hooks: the interface down/up, a command at a given time */
        if (g_fault.kind == HF_LINKDOWN) {
            const int act = hf_active(&g_fault, o.t_s);
            if (act && link_down_t < 0.0) {
                if (set_link(ifname, 0) != 0)
                    fprintf(stderr, "mrobs-hostsim: warning: cannot set %s down: %s\n", ifname,
                            strerror(errno));
                link_down_t = o.t_s;
            } else if (!act && link_down_t >= 0.0 && link_up_t < 0.0) {
                if (set_link(ifname, 1) != 0)
                    fprintf(stderr, "mrobs-hostsim: warning: cannot set %s up: %s\n", ifname,
                            strerror(errno));
                link_up_t = o.t_s;
            }
        }
        if (exec_at && exec_t < 0.0 && o.t_s >= exec_at_s - 1e-9) {
            const pid_t pid = fork();
            if (pid == 0) {
                execl("/bin/sh", "sh", "-c", exec_at, (char *)NULL);
                _exit(127);
            }
            if (pid < 0)
                fprintf(stderr, "mrobs-hostsim: warning: --exec-at: fork failed: %s\n", strerror(errno));
            exec_t = o.t_s;
        }
        mrobs_plant_output_t ob = o; /* what the sensors put on the bus (truth stays in s->truth) */
        if (hf_apply_values(&g_fault, o.t_s, &ob.accel_sprung_mps2, &ob.accel_unsprung_mps2) != 0u)
            s->fault_flags |= FF_VALUE;
        if (hf_active(&g_fault, o.t_s))
            s->fault_flags |= FF_ACTIVE;
        mrobs_can_frame_t fr[3];
        build_frames(s, &ob, cmd, tx, fr);
        uint32_t act[3];
        for (int i = 0; i < 3; ++i)
            act[i] = hf_frame_action(&g_fault, o.t_s, i, fr[i].data, fr[i].len, mrobs_e2e_crc, data_ids);
        /* lock-step cannot represent a sample with no accelerometer frame at all (the ECU's clock
         * is the frames): a random loss of both in one sample keeps the unsprung frame */
        if (!realtime && (act[0] & HF_A_DROP) && (act[1] & HF_A_DROP))
            act[1] &= ~HF_A_DROP;
        for (int i = 0; i < 3; ++i) {
            if (act[i] != 0u || hf_delay_would_apply(&g_fault, o.t_s, i))
                s->fault_flags |= FF_FRAME(i);
            memcpy(s->tx[i], fr[i].data, 4); /* the bytes actually sent (echo matching, record) */
        }
        s->counter = (uint8_t)(fr[0].data[1] & 0x0Fu); /* as sent (freeze): what SampleCounter echoes */
        /* command first: the ECU's lock-step steps as soon as both accelerometer frames are in
         * (firmware/port/linux/README.md), so the command must already be there */
        static const int order[3] = {2, 0, 1};
        if (realtime) {
            for (int j = 0; j < 3; ++j) {
                const int i = order[j];
                if (act[i] & HF_A_DROP)
                    continue;
                if (g_fault.kind == HF_DELAY && (g_fault.ch_mask & (1u << i))) {
                    /* delayed in whole ms, order per id kept (the bus is FIFO) */
                    uint64_t due = k + hf_delay_ms(&g_fault, o.t_s, i);
                    if (due < g_q_last_due[i])
                        due = g_q_last_due[i];
                    g_q_last_due[i] = due;
                    if (enqueue(&fr[i], due) != 0)
                        g_st.frames_tx_failed++;
                    continue;
                }
                if (act[i] & HF_A_HOLD) {
                    g_held[i] = fr[i];
                    g_held_have[i] = 1;
                    continue;
                }
                send_counted(&can, &fr[i]);
                if (act[i] & HF_A_DUP)
                    send_counted(&can, &fr[i]);
                if (g_held_have[i]) { /* reorder: the held older frame after the newer one */
                    send_counted(&can, &g_held[i]);
                    g_held_have[i] = 0;
                }
            }
            flush_queue(&can, k);
        } else {
            const uint32_t sent = ((act[0] & HF_A_DROP) ? 0u : 1u) | ((act[1] & HF_A_DROP) ? 0u : 2u);
            if (open_half >= 0 && !(sent & (1u << open_half))) {
                /* the open sample's partner id does not come in this sample either: the ECU closes
                 * it after its --lockstep-wait-ms; wait for that output before sending */
                sample_t *prev = &g_ring[(k - 1u) & (RING - 1u)];
                if (k > 0 && prev->used && prev->k == k - 1u && !prev->rx &&
                    lockstep_wait(&can, &rs, prev, k, (int64_t)(reply_ms * 1e6), period_us) != 0) {
                    fprintf(stderr, "mrobs-hostsim: error: CAN receive on %s: %s\n", ifname, strerror(errno));
                    rc = 1;
                    break;
                }
                open_half = -1;
            }
            /* after a sample with one accelerometer frame missing, the id that did arrive goes first:
             * a second frame of an id makes the ECU step the open sample (with its partner missing)
             * before it takes this one, so every sample is stepped once and the command of this
             * sample is in before this sample's step (firmware/port/linux/src/lockstep.h) */
            int seq[3] = {order[0], order[1], order[2]};
            if (open_half >= 0) {
                seq[0] = open_half;
                seq[1] = 2;
                seq[2] = 1 - open_half;
            }
            for (int j = 0; j < 3; ++j) {
                const int i = seq[j];
                if (act[i] & HF_A_DROP)
                    continue;
                send_counted(&can, &fr[i]);
            }
            if (sent != 3u) {
                /* this sample's output comes when the next sample's first frame arrives; the
                 * previous one's (if it was open too) is due now: wait for it, so that host_sim
                 * stays in lock-step one sample behind instead of racing ahead of the ECU */
                sample_t *prev = &g_ring[(k - 1u) & (RING - 1u)];
                if (open_half >= 0 && k > 0 && prev->used && prev->k == k - 1u && !prev->rx &&
                    lockstep_wait(&can, &rs, prev, k + 1u, (int64_t)(reply_ms * 1e6), period_us) != 0) {
                    fprintf(stderr, "mrobs-hostsim: error: CAN receive on %s: %s\n", ifname, strerror(errno));
                    rc = 1;
                    break;
                }
                open_half = (sent & 1u) ? 0 : 1;
            } else {
                open_half = -1;
                /* lock-step: wait for this sample's output (the ECU's protocol, firmware/port/linux) */
                const int64_t wait_ns = (int64_t)((k == 0 ? start_ms : reply_ms) * 1e6);
                if (lockstep_wait(&can, &rs, s, k + 1u, wait_ns, period_us) != 0) {
                    fprintf(stderr, "mrobs-hostsim: error: CAN receive on %s: %s\n", ifname, strerror(errno));
                    rc = 1;
                    break;
                }
                /* our own echoes come before the output; pick up any still queued (poll only) */
                for (int spin = 0; spin < 8 && (s->tx_ts_ns[0] == 0 || s->tx_ts_ns[1] == 0); ++spin) {
                    mrobs_can_frame_t f;
                    int64_t ts;
                    int own;
                    if (mrobs_hs_can_recv(&can, &f, &ts, &own, 0) != 1)
                        break;
                    (void)handle_frame(&f, ts, own, k + 1u, &rs, s, period_us);
                }
                if (s->rx) {
                    finalize(&cx, s);
                    silent = 0u;
                } else if (++silent >= MAX_SILENT_SAMPLES) {
                    /* the ECU is gone or deaf: waiting --reply-timeout-ms per sample would take hours */
                    fprintf(
                        stderr,
                        "mrobs-hostsim: error: no ObserverOutput for %u consecutive samples (last t = %.3f "
                        "s): is "
                        "mrobs-ecu --lockstep running on %s?\n",
                        (unsigned)silent, o.t_s, ifname);
                    rc = 1;
                    ++k;
                    break;
                }
            }
        }
        if ((k + 1u) % STATS_PERIOD_SAMPLES == 0u)
            publish_stats(&cx, k + 1u, o.t_s);
        if (!quiet && o.t_s >= next_progress_s) {
            fprintf(stderr,
                    "mrobs-hostsim: t = %.0f s: outputs %" PRIu64 " received, %" PRIu64 " lost; NRMSE %.4f\n",
                    o.t_s, g_st.outputs_received, g_st.outputs_lost, mrobs_hs_nrmse(&g_st.nrmse));
            next_progress_s += 5.0;
        }
        if (mrobs_plant_step(&g_plant, cmd, NULL) != 0) {
            fprintf(stderr, "mrobs-hostsim: error: plant integrator failed at t = %.3f s\n", g_plant.t_s);
            failed = 1;
            ++k;
            break;
        }
    }
    const uint64_t samples = k;
    /* lock-step: the last sample was half complete: the ECU steps it after its wait */
    if (!realtime && rc == 0 && open_half >= 0 && samples > 0) {
        sample_t *last = &g_ring[(samples - 1u) & (RING - 1u)];
        if (last->used && !last->rx)
            (void)lockstep_wait(&can, &rs, last, samples, (int64_t)(reply_ms * 1e6), period_us);
    }
    if (link_down_t >= 0.0 && link_up_t < 0.0) { /* never leave the interface down */
        (void)set_link(ifname, 1);
        link_up_t = (double)samples * p.dt_s;
    }
    /* drain: late outputs (real time) and the last diag frame */
    {
        const int64_t end = mono_ns() + (realtime ? 20000000 : 5000000);
        for (;;) {
            const int64_t left = end - mono_ns();
            if (left <= 0)
                break;
            mrobs_can_frame_t f;
            int64_t ts;
            int own;
            if (mrobs_hs_can_recv(&can, &f, &ts, &own, left) != 1)
                break;
            (void)handle_frame(&f, ts, own, samples, &rs, NULL, period_us);
        }
        for (uint64_t j = samples > RING ? samples - RING : 0; j < samples; ++j) {
            sample_t *s = &g_ring[j & (RING - 1u)];
            if (s->used && s->k == j)
                finalize(&cx, s);
        }
    }
    publish_stats(&cx, samples, (double)samples * p.dt_s);
    const double wall_s = (double)(mono_ns() - t_wall0) * 1e-9;
    const double sim_s = (double)samples * p.dt_s;
    if (cx.rec) {
        if (fflush(cx.rec) != 0 || ferror(cx.rec)) {
            fprintf(stderr, "mrobs-hostsim: error: writing --record %s failed\n", rec_path);
            rc = 1;
        }
        fclose(cx.rec);
    }
    const double nrmse = mrobs_hs_nrmse(&g_st.nrmse);
    if (stats_path) {
        FILE *f = fopen(stats_path, "w");
        if (!f) {
            fprintf(stderr, "mrobs-hostsim: error: --stats %s: %s\n", stats_path, strerror(errno));
            rc = 1;
        } else {
            fprintf(f, "{\n  \"tool\": \"mrobs-hostsim\",\n  \"interface\": \"%s\",\n  \"mode\": \"%s\",\n",
                    ifname, realtime ? "realtime" : "lockstep");
            fprintf(f, "  \"scenario\": \"%s\",\n  \"plant\": \"%s\",\n  \"samples\": %" PRIu64 ",\n", scen,
                    p.model == MROBS_DAMPER_SPENCER ? "spencer" : "bouc-wen", samples);
            fprintf(f,
                    "  \"duration_s\": %.3f,\n  \"wall_s\": %.3f,\n  \"interrupted\": %s,\n  "
                    "\"plant_failed\": %s,\n",
                    sim_s, wall_s, g_stop ? "true" : "false", failed ? "true" : "false");
            fprintf(f,
                    "  \"frames\": {\"sent\": %" PRIu64 ", \"tx_failed\": %" PRIu64
                    ", \"outputs_expected\": %" PRIu64 ", \"outputs_received\": %" PRIu64
                    ", \"outputs_lost\": %" PRIu64 ", \"outputs_unmatched\": %" PRIu64
                    ", \"outputs_duplicate\": %" PRIu64 ", \"output_counter_gaps\": %" PRIu64
                    ", \"crc_errors\": %" PRIu64 ", \"counter_errors\": %" PRIu64
                    ", \"length_errors\": %" PRIu64 ", \"diag_frames\": %" PRIu64
                    ", \"diag_crc_errors\": %" PRIu64
                    ", \"rx_drops\": %u, \"tx_errors\": %u, \"echo_missing\": %" PRIu64 "},\n",
                    g_st.frames_sent, g_st.frames_tx_failed, samples, g_st.outputs_received,
                    g_st.outputs_lost, g_st.outputs_unmatched, g_st.outputs_duplicate, g_st.e2e_lost,
                    g_st.crc_errors, g_st.counter_errors, g_st.length_errors, g_st.diag_frames,
                    g_st.diag_crc_errors, can.rx_drops, can.tx_errors, g_st.echo_missing);
            fprintf(f, "  \"latency_bus_us\": ");
            json_hist(f, &g_st.lat);
            fprintf(f,
                    ",\n  \"deadline\": {\"period_us\": %.1f, \"timer_overruns\": %" PRIu64
                    ", \"late_outputs\": %" PRIu64 "},\n",
                    period_us, g_st.timer_overruns, g_st.late_outputs);
            fprintf(f, "  \"nrmse\": %.9g,\n  \"nrmse_samples\": %" PRIu64 ",\n  \"nrmse_skip_s\": %.3f,\n",
                    nrmse, g_st.nrmse.n, NRMSE_SKIP_S);
            fprintf(f, "  \"rms_error_mps\": %.6g,\n  \"rms_true_mps\": %.6g,\n",
                    g_st.nrmse.n ? sqrt(g_st.nrmse.sum_e2 / (double)g_st.nrmse.n) : -1.0,
                    g_st.nrmse.n ? sqrt(g_st.nrmse.sum_v2 / (double)g_st.nrmse.n) : -1.0);
            fprintf(f,
                    "  \"status_counts\": {\"INIT\": %" PRIu64 ", \"VALID\": %" PRIu64
                    ", \"DEGRADED\": %" PRIu64 ", \"INVALID\": %" PRIu64 ", \"CONFIG_FAULT\": %" PRIu64
                    "},\n  \"not_valid_after_warmup\": %" PRIu64 ",\n",
                    g_st.status_count[0], g_st.status_count[1], g_st.status_count[2], g_st.status_count[3],
                    g_st.status_count[4], g_st.not_valid_after_warmup);
            fprintf(
                f,
                "  \"fault\": {\"spec\": \"%s\", \"kind\": \"%s\", \"events\": %" PRIu64
                ", \"link_down_t_s\": %.3f, \"link_up_t_s\": %.3f, \"exec_t_s\": %.3f, \"link_errors\": %u, "
                "\"queued_unsent\": %u},\n",
                fault_spec ? fault_spec : "none", hf_kind_name(g_fault.kind), g_fault.events, link_down_t,
                link_up_t, exec_t, can.link_errors, g_q_n);
            fprintf(f, "  \"ecu_diag\": ");
            if (g_st.have_diag) {
                fprintf(f, "{\"t_s\": %.3f", g_st.diag_t_s);
                for (int i = 0; i < D_N; ++i)
                    fprintf(f, ", \"%s\": %u", DIAG_NAMES[i], g_st.diag[i]);
                fprintf(f, "}\n");
            } else {
                fprintf(f, "null\n");
            }
            fprintf(f, "}\n");
            if (fclose(f) != 0)
                rc = 1;
        }
    }
    if (!quiet) {
        fprintf(stderr,
                "mrobs-hostsim: %s %s, %s plant, %s: %" PRIu64
                " samples (%.3f s) in %.2f s wall (%.1fx real time); "
                "outputs %" PRIu64 " received, %" PRIu64 " lost; crc %" PRIu64 ", counter %" PRIu64
                "; latency p50 %" PRId64 " p99 %" PRId64 " max %" PRId64 " us; NRMSE %.4f\n",
                realtime ? "realtime" : "lockstep", ifname,
                p.model == MROBS_DAMPER_SPENCER ? "spencer" : "bouc-wen", scen, samples, sim_s, wall_s,
                wall_s > 0 ? sim_s / wall_s : 0.0, g_st.outputs_received, g_st.outputs_lost, g_st.crc_errors,
                g_st.counter_errors, mrobs_hs_hist_quantile(&g_st.lat, 0.5),
                mrobs_hs_hist_quantile(&g_st.lat, 0.99), g_st.lat.max_us, nrmse);
    }
#ifdef MROBS_HAVE_LCM
    if (cx.log)
        lcm_eventlog_destroy(cx.log);
    if (cx.live)
        lcm_destroy(cx.live);
#endif
    if (tfd >= 0)
        close(tfd);
    mrobs_hs_can_close(&can);
    mrobs_plant_free(&g_plant);
    if (failed)
        rc = 1;
    return rc;
}
