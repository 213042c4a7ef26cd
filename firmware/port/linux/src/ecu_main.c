/*
 * mrobs-ecu: the mrobs ECU application as a Linux process on SocketCAN.
 *
 *   mrobs-ecu --can vcan0 [--lockstep [--lockstep-wait-ms 100]] [--duration-s S] [--max-steps N]
 *             [--stats-json FILE] [--rcvbuf BYTES] [--rt-priority N] [--gains-file FILE]
 *             [--retain FILE] [--bias-store FILE] [--quiet]
 *
 * Real-time mode (default): a 1 kHz absolute-deadline loop on a timerfd (CLOCK_MONOTONIC,
 * TFD_TIMER_ABSTIME); expirations > 1 per read are deadline misses. Frames are drained before
 * each step. Lock-step mode: the ECU steps when both accelerometer frames of a new sample have
 * arrived (see lockstep.h and README.md), in virtual time (1 ms per step).
 * SIGINT/SIGTERM end the loop; a stats summary goes to stdout (and --stats-json).
 * Exit: 0 after a clean stop, 2 usage, 3 CAN interface problem, 4 other runtime failure.
 */
#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <math.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include "latency.h"
#include "lockstep.h"
#include "mrobs/app.h"
#include "mrobs/can_msgs.h"
#include "privilege.h"
#include "retain.h"
#include "socketcan.h"

#ifdef MROBS_ECU_HAVE_DEFAULT_GAINS
#include "mrobs_gains_default.h"
#define ECU_GAINS (&mrobs_gains_default)
#define ECU_GAINS_NOTE ""
#else
#define ECU_GAINS ((const mrobs_gain_table_t *)NULL)
#define ECU_GAINS_NOTE ", built without gains/default"
#endif

#define PERIOD_NS 1000000LL
#define MAX_RX_PER_WAKEUP 64u
#define RETAIN_EVERY_STEPS 100u /* --retain: the record is rewritten every 100 ms while VALID */

static volatile sig_atomic_t g_stop;
static mrobs_app_t g_app;
static mrobs_latency_t g_lat;

typedef struct {
    const char *ifname;
    int lockstep;
    uint32_t lockstep_wait_ms;
    double duration_s;
    uint64_t max_steps;
    const char *stats_json;
    int quiet;
    int rcvbuf;
    int rt_priority;        /* 0: normal scheduling */
    const char *gains_file; /* raw mrobs_gain_table_t bytes instead of the linked table */
    const char *run_as;     /* --run-as UID[:GID]: drop root after the socket is open */
    const char *retain;     /* --retain FILE: retained bias record (retain.h) */
    const char *bias_store; /* --bias-store FILE: stored bias record, kept over a clean stop (retain.h) */
} options_t;

typedef struct {
    mrobs_socketcan_t can;
    struct timespec ts_accel[2]; /* kernel rx stamps of the open sample's accel frames */
    uint32_t ts_have;            /* bit 0 sprung, bit 1 unsprung */
    uint64_t deadline_misses;    /* real time: 1 ms periods lost (timerfd expirations > 1) */
    uint64_t late_outputs;       /* outputs sent > 1 ms after their later accelerometer frame */
    uint64_t status_count[5];
    uint64_t partial_samples; /* steps with an accel frame missing (lock-step) */
    /* input gaps as the core saw them: consecutive steps with the sprung or unsprung sample
     * invalid, counted once a VALID output was sent (the start-up before it is not a gap) */
    uint32_t seen_valid;
    uint64_t gap_run_steps;
    uint64_t gap_max_steps;
    uint64_t gap_max_end_step; /* app step count at the end of the longest gap */
    uint64_t start_ns;
    uint32_t virtual_us; /* lock-step clock */
    int retain_fd;       /* --retain: open before the privilege drop; -1 without */
    uint32_t gains_crc32;
    uint32_t retain_write_errors;
    int store_fd; /* --bias-store: open before the privilege drop; -1 without */
    int store_loaded;
    int store_written;
    float store_b_loaded_mps2;
    float store_b_written_mps2;
} ecu_t;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static uint64_t mono_ns(void)
{
    struct timespec t;
    (void)clock_gettime(CLOCK_MONOTONIC, &t);
    return (uint64_t)t.tv_sec * 1000000000u + (uint64_t)t.tv_nsec;
}

static int64_t ts_ns(const struct timespec *t)
{
    return (int64_t)t->tv_sec * 1000000000LL + (int64_t)t->tv_nsec;
}

static void usage(FILE *f)
{
    fprintf(
        f,
        "usage: mrobs-ecu --can IFACE [--lockstep [--lockstep-wait-ms MS]] [--duration-s S]\n"
        "                 [--max-steps N] [--stats-json FILE] [--rcvbuf BYTES] [--rt-priority N]\n"
        "                 [--quiet]\n"
        "  --can IFACE          SocketCAN interface with MTU 72 (CAN FD), e.g. vcan0\n"
        "  --lockstep           step when both accelerometer frames of a sample arrived\n"
        "                       (deterministic CI runs; protocol in firmware/port/linux/README.md)\n"
        "  --lockstep-wait-ms   step a half-complete sample after this wait (default 100)\n"
        "  --duration-s S       stop after S seconds of wall time (default: run until SIGINT/SIGTERM)\n"
        "  --max-steps N        stop after N observer steps\n"
        "  --stats-json FILE    also write the final statistics as JSON\n"
        "  --rcvbuf BYTES       socket receive buffer (SO_RCVBUF; default: the system's)\n"
        "  --rt-priority N      SCHED_FIFO priority 1..99 and mlockall (needs CAP_SYS_NICE)\n"
        "  --gains-file FILE    gain table as raw mrobs_gain_table_t bytes (gain_table.h layout)\n"
        "                       instead of the linked gains/default; a table the core rejects, or\n"
        "                       a file of the wrong size, runs in CONFIG_FAULT (fault campaign)\n"
        "  --run-as UID[:GID]   after opening the socket (and --rt-priority), drop to this uid/gid\n"
        "                       with no capabilities and no-new-privs (when started as root)\n"
        "  --retain FILE        retained bias record (the stand-in for retained RAM, put it on a tmpfs):\n"
        "                       rewritten every 100 ms while VALID, zeroed on a clean stop; a valid\n"
        "                       record at start (the process was killed mid-drive) warm-starts the core\n"
        "                       with its bias held (observer.h, mrobs_observer_warm_start)\n"
        "  --bias-store FILE    stored bias record (the stand-in for non-volatile memory): read at start,\n"
        "                       a valid record for this gain table warm-starts the core with the bias\n"
        "                       of the previous drive (a valid --retain record goes first); written at\n"
        "                       a clean stop when the last output was VALID, else left as it was\n");
}

static int parse_u64(const char *s, uint64_t *out)
{
    char *end = NULL;
    unsigned long long v;
    if ((s == NULL) || (*s == '\0') || (*s == '-')) {
        return -1;
    }
    errno = 0;
    v = strtoull(s, &end, 10);
    if ((errno != 0) || (end == NULL) || (*end != '\0')) {
        return -1;
    }
    *out = (uint64_t)v;
    return 0;
}

static int parse_args(int argc, char **argv, options_t *o)
{
    memset(o, 0, sizeof(*o));
    o->lockstep_wait_ms = 100u;
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        uint64_t n = 0u;
        if (a == NULL) {
            break;
        }
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            exit(0);
        } else if (strcmp(a, "--can") == 0 && v != NULL) {
            o->ifname = v;
            ++i;
        } else if (strcmp(a, "--lockstep") == 0) {
            o->lockstep = 1;
        } else if (strcmp(a, "--lockstep-wait-ms") == 0 && v != NULL) {
            if (parse_u64(v, &n) != 0 || n < 1u || n > 10000u) {
                fprintf(stderr, "mrobs-ecu: error: --lockstep-wait-ms '%s': want 1..10000\n", v);
                return -1;
            }
            o->lockstep_wait_ms = (uint32_t)n;
            ++i;
        } else if (strcmp(a, "--duration-s") == 0 && v != NULL) {
            char *end = NULL;
            o->duration_s = strtod(v, &end);
            if (end == NULL || *end != '\0' || !(o->duration_s > 0.0) || o->duration_s > 1e7) {
                fprintf(stderr, "mrobs-ecu: error: --duration-s '%s': want a positive number\n", v);
                return -1;
            }
            ++i;
        } else if (strcmp(a, "--max-steps") == 0 && v != NULL) {
            if (parse_u64(v, &n) != 0 || n == 0u) {
                fprintf(stderr, "mrobs-ecu: error: --max-steps '%s': want a positive integer\n", v);
                return -1;
            }
            o->max_steps = n;
            ++i;
        } else if (strcmp(a, "--stats-json") == 0 && v != NULL) {
            o->stats_json = v;
            ++i;
        } else if (strcmp(a, "--rcvbuf") == 0 && v != NULL) {
            if (parse_u64(v, &n) != 0 || n < 1024u || n > 268435456u) {
                fprintf(stderr, "mrobs-ecu: error: --rcvbuf '%s': want 1024..268435456\n", v);
                return -1;
            }
            o->rcvbuf = (int)n;
            ++i;
        } else if (strcmp(a, "--rt-priority") == 0 && v != NULL) {
            if (parse_u64(v, &n) != 0 || n < 1u || n > 99u) {
                fprintf(stderr, "mrobs-ecu: error: --rt-priority '%s': want 1..99\n", v);
                return -1;
            }
            o->rt_priority = (int)n;
            ++i;
        } else if (strcmp(a, "--run-as") == 0 && v != NULL) {
            o->run_as = v;
            ++i;
        } else if (strcmp(a, "--gains-file") == 0 && v != NULL) {
            o->gains_file = v;
            ++i;
        } else if (strcmp(a, "--retain") == 0 && v != NULL) {
            o->retain = v;
            ++i;
        } else if (strcmp(a, "--bias-store") == 0 && v != NULL) {
            o->bias_store = v;
            ++i;
        } else if (strcmp(a, "--quiet") == 0) {
            o->quiet = 1;
        } else {
            fprintf(stderr, "mrobs-ecu: error: unknown or incomplete option '%s' (see --help)\n", a);
            return -1;
        }
    }
    if (o->ifname == NULL) {
        fprintf(stderr, "mrobs-ecu: error: --can IFACE is required (see --help)\n");
        return -1;
    }
    return 0;
}

/* --gains-file: the table as it would sit in flash. Returns 0 with *table set (NULL if the file
 * is not exactly one table: the app then reports CONFIG_FAULT), -1 if it cannot be read. */
static int load_gains_file(const char *path, const mrobs_gain_table_t **table)
{
    static mrobs_gain_table_t loaded;
    unsigned char extra;
    size_t n;
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "mrobs-ecu: error: --gains-file %s: %s\n", path, strerror(errno));
        return -1;
    }
    n = fread(&loaded, 1u, sizeof(loaded), f);
    if ((n != sizeof(loaded)) || (fread(&extra, 1u, 1u, f) != 0u)) {
        fprintf(stderr, "mrobs-ecu: warning: --gains-file %s: not %u bytes (one mrobs_gain_table_t)\n", path,
                (unsigned)sizeof(loaded));
        *table = NULL;
    } else {
        *table = &loaded;
    }
    (void)fclose(f);
    return 0;
}

static int accel_index(uint32_t id)
{
    if (id == MROBS_CAN_ACCEL_SPRUNG_FRAME_ID) {
        return 0;
    }
    if (id == MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID) {
        return 1;
    }
    return -1;
}

/* Step the app at now_us, send its frames, book latency and status. */
static void do_step(ecu_t *e, uint32_t now_us)
{
    mrobs_can_frame_t out, diag;
    struct timespec sent;
    uint32_t have_diag;
    g_app.stats.platform_deadline_misses =
        (e->deadline_misses > UINT32_MAX) ? UINT32_MAX : (uint32_t)e->deadline_misses;
    g_app.stats.platform_rx_drops = e->can.rxq_ovfl;
    have_diag = mrobs_app_step(&g_app, now_us, &out, &diag);
    if (mrobs_socketcan_send(&e->can, &out) == 0) {
        g_app.stats.tx_frames++;
    } else {
        g_app.stats.tx_errors++;
    }
    (void)clock_gettime(CLOCK_REALTIME, &sent);
    if (have_diag != 0u) {
        if (mrobs_socketcan_send(&e->can, &diag) == 0) {
            g_app.stats.tx_frames++;
        } else {
            g_app.stats.tx_errors++;
        }
    }
    if (g_app.last.status < 5u) {
        e->status_count[g_app.last.status]++;
    }
    if ((g_app.last.input_flags & (MROBS_APP_IN_SPRUNG_INVALID | MROBS_APP_IN_UNSPRUNG_INVALID)) != 0u) {
        if (e->seen_valid != 0u) {
            e->gap_run_steps++;
        }
    } else {
        /* a gap counts once data is back: the open one at the end of a run (the sender
         * stopped first) is not a gap the core came through */
        if (e->gap_run_steps > e->gap_max_steps) {
            e->gap_max_steps = e->gap_run_steps;
            e->gap_max_end_step = g_app.stats.steps - 1u;
        }
        e->gap_run_steps = 0u;
    }
    if (g_app.last.status == MROBS_APP_STATUS_VALID) {
        e->seen_valid = 1u;
        if ((e->retain_fd >= 0) && ((g_app.stats.steps % RETAIN_EVERY_STEPS) == 0u)) {
            uint8_t rec[MROBS_RETAIN_BYTES];
            mrobs_retain_encode(rec, e->gains_crc32, g_app.out.x[MROBS_X_B]);
            if (pwrite(e->retain_fd, rec, sizeof(rec), 0) != (ssize_t)sizeof(rec)) {
                e->retain_write_errors++;
            }
        }
    }
    /* latency: the later accelerometer frame's kernel receive stamp -> output frame sent */
    if (((g_app.last.fresh_mask & 3u) == 3u) && (e->ts_have == 3u)) {
        const int64_t a = ts_ns(&e->ts_accel[0]);
        const int64_t b = ts_ns(&e->ts_accel[1]);
        const int64_t lat = ts_ns(&sent) - ((a > b) ? a : b);
        mrobs_latency_add_ns(&g_lat, lat);
        if (lat > PERIOD_NS) {
            e->late_outputs++; /* later than one period after its sample */
        }
    } else {
        e->partial_samples++;
    }
    e->ts_have = 0u;
}

static void note_rx(ecu_t *e, const mrobs_can_frame_t *f, const struct timespec *ts)
{
    const int k = accel_index(f->id);
    if (k >= 0) {
        e->ts_accel[k] = *ts;
        e->ts_have |= 1u << k;
    }
}

static int stop_due(const options_t *o, const ecu_t *e)
{
    if (g_stop != 0) {
        return 1;
    }
    if ((o->max_steps != 0u) && (g_app.stats.steps >= o->max_steps)) {
        return 1;
    }
    if ((o->duration_s > 0.0) && ((double)(mono_ns() - e->start_ns) * 1e-9 >= o->duration_s)) {
        return 1;
    }
    return 0;
}

static int run_realtime(const options_t *o, ecu_t *e)
{
    struct itimerspec its;
    struct pollfd pfd[2];
    const uint64_t first = (mono_ns() / (uint64_t)PERIOD_NS + 2u) * (uint64_t)PERIOD_NS;
    const int tfd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    if (tfd < 0) {
        fprintf(stderr, "mrobs-ecu: error: timerfd_create(CLOCK_MONOTONIC) failed: %s\n", strerror(errno));
        return 4;
    }
    memset(&its, 0, sizeof(its));
    its.it_value.tv_sec = (time_t)(first / 1000000000u);
    its.it_value.tv_nsec = (long)(first % 1000000000u);
    its.it_interval.tv_nsec = (long)PERIOD_NS;
    if (timerfd_settime(tfd, TFD_TIMER_ABSTIME, &its, NULL) < 0) {
        fprintf(stderr, "mrobs-ecu: error: timerfd_settime failed: %s\n", strerror(errno));
        (void)close(tfd);
        return 4;
    }
    pfd[0].fd = tfd;
    pfd[0].events = POLLIN;
    pfd[1].fd = e->can.fd;
    pfd[1].events = POLLIN;
    while (!stop_due(o, e)) {
        const int r = poll(pfd, 2, 100);
        if (r < 0) {
            if (errno == EINTR) {
                continue;
            }
            fprintf(stderr, "mrobs-ecu: error: poll failed: %s\n", strerror(errno));
            (void)close(tfd);
            return 4;
        }
        if ((pfd[1].revents & POLLIN) != 0) {
            for (uint32_t i = 0u; i < MAX_RX_PER_WAKEUP; ++i) {
                mrobs_can_frame_t f;
                struct timespec ts;
                const int k = mrobs_socketcan_recv(&e->can, &f, &ts);
                if (k <= 0) {
                    if (k < 0) {
                        g_app.stats.rx_driver_errors++;
                    }
                    break;
                }
                note_rx(e, &f, &ts);
                mrobs_app_rx_frame(&g_app, &f, (uint32_t)(mono_ns() / 1000u));
            }
        }
        if ((pfd[0].revents & POLLIN) != 0) {
            uint64_t expirations = 0u;
            if (read(tfd, &expirations, sizeof(expirations)) == (ssize_t)sizeof(expirations)) {
                const uint32_t now_us = (uint32_t)(mono_ns() / 1000u);
                if (expirations > 1u) {
                    /* a stall: the samples received meanwhile are run in order by this step
                     * (the app's catch-up, app.h), so a missed period costs no sample */
                    e->deadline_misses += expirations - 1u;
                }
                do_step(e, now_us);
            }
        }
    }
    (void)close(tfd);
    return 0;
}

static int run_lockstep(const options_t *o, ecu_t *e)
{
    mrobs_lockstep_t ls;
    struct pollfd pfd;
    mrobs_lockstep_init(&ls, MROBS_CAN_ACCEL_SPRUNG_FRAME_ID, MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID,
                        (uint64_t)o->lockstep_wait_ms * 1000000u);
    pfd.fd = e->can.fd;
    pfd.events = POLLIN;
    e->virtual_us = 1000u;
    while (!stop_due(o, e)) {
        const uint64_t left = mrobs_lockstep_wait_left(&ls, mono_ns());
        const int timeout_ms = (left == UINT64_MAX) ? 100 : (int)((left + 999999u) / 1000000u);
        const int r = poll(&pfd, 1, timeout_ms);
        if (r < 0) {
            if (errno == EINTR) {
                continue;
            }
            fprintf(stderr, "mrobs-ecu: error: poll failed: %s\n", strerror(errno));
            return 4;
        }
        if ((pfd.revents & POLLIN) != 0) {
            for (uint32_t i = 0u; i < MAX_RX_PER_WAKEUP; ++i) {
                mrobs_can_frame_t f;
                struct timespec ts;
                const int k = mrobs_socketcan_recv(&e->can, &f, &ts);
                if (k <= 0) {
                    if (k < 0) {
                        g_app.stats.rx_driver_errors++;
                    }
                    break;
                }
                if (mrobs_lockstep_before_frame(&ls, f.id, mono_ns()) != 0) {
                    do_step(e, e->virtual_us);
                    e->virtual_us += 1000u;
                    mrobs_lockstep_stepped(&ls);
                }
                note_rx(e, &f, &ts);
                mrobs_app_rx_frame(&g_app, &f, e->virtual_us);
                if (mrobs_lockstep_after_frame(&ls, f.id, mono_ns()) != 0) {
                    do_step(e, e->virtual_us);
                    e->virtual_us += 1000u;
                    mrobs_lockstep_stepped(&ls);
                }
            }
        } else if (mrobs_lockstep_poll(&ls, mono_ns()) != 0) {
            do_step(e, e->virtual_us);
            e->virtual_us += 1000u;
            mrobs_lockstep_stepped(&ls);
        }
    }
    return 0;
}

static void report(const options_t *o, const ecu_t *e)
{
    uint64_t crc = 0u, seq = 0u, lost = 0u, timeouts = 0u;
    for (uint32_t c = 0u; c < MROBS_APP_N_CH; ++c) {
        const mrobs_e2e_rx_t *r = &g_app.ch[c].e2e;
        crc += (uint64_t)r->crc_errors + r->length_errors;
        seq += (uint64_t)r->repeated + r->wrong_sequence;
        lost += r->lost;
        timeouts += r->timeouts;
    }
    printf("mrobs-ecu: mode=%s steps=%" PRIu32 " frames_rx=%" PRIu32 " frames_tx=%" PRIu32
           " crc_errors=%" PRIu64 " counter_errors=%" PRIu64 " lost=%" PRIu64 " timeouts=%" PRIu64
           " rx_drops=%" PRIu32 " deadline_misses=%" PRIu64 " late_outputs=%" PRIu64 " tx_errors=%" PRIu32
           " partial_samples=%" PRIu64 " longest_input_gap_steps=%" PRIu64 "\n",
           o->lockstep ? "lockstep" : "realtime", g_app.stats.steps, e->can.rx_frames, e->can.tx_frames, crc,
           seq, lost, timeouts, e->can.rxq_ovfl, e->deadline_misses, e->late_outputs, g_app.stats.tx_errors,
           e->partial_samples, e->gap_max_steps);
    printf("mrobs-ecu: samples core_steps=%" PRIu32 " late=%" PRIu32 " replayed_steps=%" PRIu32
           " stale=%" PRIu32 " resyncs=%" PRIu32 "\n",
           g_app.stats.core_steps, g_app.stats.late_samples, g_app.stats.replayed_steps,
           g_app.stats.stale_samples, g_app.stats.resyncs);
    printf("mrobs-ecu: latency_us p50=%.0f p99=%.0f p99.9=%.0f max=%.1f n=%" PRIu64 "\n",
           mrobs_latency_percentile_us(&g_lat, 0.5), mrobs_latency_percentile_us(&g_lat, 0.99),
           mrobs_latency_percentile_us(&g_lat, 0.999), mrobs_latency_max_us(&g_lat), g_lat.count);
    printf("mrobs-ecu: status init=%" PRIu64 " valid=%" PRIu64 " degraded=%" PRIu64 " invalid=%" PRIu64
           " config_fault=%" PRIu64 "\n",
           e->status_count[0], e->status_count[1], e->status_count[2], e->status_count[3],
           e->status_count[4]);
    /* the core's start-up bias estimate (observer.h) of its last (re)initialisation */
    const mrobs_bias_ls_t *ls = &g_app.obs.bias_ls;
    const char *ls_state = ls->applied ? "applied" : (ls->active ? "pending" : "not_applied");
    const double ls_t = (ls->var_m2ps4 > 0.0f) ? (double)ls->delta_mps2 / sqrt((double)ls->var_m2ps4) : 0.0;
    printf("mrobs-ecu: start-up bias estimate %s delta_mps2=%.5f t=%.2f\n", ls_state, (double)ls->delta_mps2,
           ls_t);
    if (o->bias_store != NULL) {
        printf("mrobs-ecu: bias store loaded=%d b=%.6g written=%d b=%.6g\n", e->store_loaded,
               (double)e->store_b_loaded_mps2, e->store_written, (double)e->store_b_written_mps2);
    }
    fflush(stdout);
    if (o->stats_json != NULL) {
        FILE *f = fopen(o->stats_json, "w");
        if (f == NULL) {
            fprintf(stderr, "mrobs-ecu: error: cannot write --stats-json %s: %s\n", o->stats_json,
                    strerror(errno));
            return;
        }
        fprintf(f,
                "{\"mode\": \"%s\", \"steps\": %" PRIu32 ", \"frames_rx\": %" PRIu32
                ", \"frames_tx\": %" PRIu32 ", \"crc_errors\": %" PRIu64 ", \"counter_errors\": %" PRIu64
                ", \"lost\": %" PRIu64 ", \"timeouts\": %" PRIu64 ", \"rx_drops\": %" PRIu32
                ", \"deadline_misses\": %" PRIu64 ", \"late_outputs\": %" PRIu64 ", \"tx_errors\": %" PRIu32
                ", \"partial_samples\": %" PRIu64 ", \"longest_input_gap_steps\": %" PRIu64
                ", \"longest_input_gap_end_step\": %" PRIu64 ", \"samples\": {\"core_steps\": %" PRIu32
                ", \"late\": %" PRIu32 ", \"replayed_steps\": %" PRIu32 ", \"stale\": %" PRIu32
                ", \"resyncs\": %" PRIu32 "}"
                ", \"latency_us\": {\"p50\": %.1f, \"p99\": %.1f, \"p999\": %.1f, \"max\": %.1f, "
                "\"count\": %" PRIu64 "}, \"status\": {\"init\": %" PRIu64 ", \"valid\": %" PRIu64
                ", \"degraded\": %" PRIu64 ", \"invalid\": %" PRIu64 ", \"config_fault\": %" PRIu64 "}"
                ", \"bias_estimate\": {\"state\": \"%s\", \"delta_mps2\": %.6g, \"t\": %.3g}"
                ", \"bias_store\": {\"enabled\": %s, \"loaded\": %s, \"b_loaded_mps2\": %.9g, \"written\": %s"
                ", \"b_written_mps2\": %.9g}}\n",
                o->lockstep ? "lockstep" : "realtime", g_app.stats.steps, e->can.rx_frames, e->can.tx_frames,
                crc, seq, lost, timeouts, e->can.rxq_ovfl, e->deadline_misses, e->late_outputs,
                g_app.stats.tx_errors, e->partial_samples, e->gap_max_steps, e->gap_max_end_step,
                g_app.stats.core_steps, g_app.stats.late_samples, g_app.stats.replayed_steps,
                g_app.stats.stale_samples, g_app.stats.resyncs, mrobs_latency_percentile_us(&g_lat, 0.5),
                mrobs_latency_percentile_us(&g_lat, 0.99), mrobs_latency_percentile_us(&g_lat, 0.999),
                mrobs_latency_max_us(&g_lat), g_lat.count, e->status_count[0], e->status_count[1],
                e->status_count[2], e->status_count[3], e->status_count[4], ls_state, (double)ls->delta_mps2,
                ls_t, (o->bias_store != NULL) ? "true" : "false", e->store_loaded ? "true" : "false",
                (double)e->store_b_loaded_mps2, e->store_written ? "true" : "false",
                (double)e->store_b_written_mps2);
        (void)fclose(f);
    }
}

/* Read a bias record (retain.h; store: the --bias-store kind, else --retain) and warm-start the
 * core with it. Returns 1 when the core took it; *b_mps2 gets the record's bias whenever one
 * decoded (also when the core refused it). A missing, short, torn or foreign record is a cold
 * start, said on stderr unless quiet. */
static int warm_start_from(int fd, int store, uint32_t gains_crc32, const char *opt, const char *path,
                           int quiet, float *b_mps2)
{
    uint8_t rec[MROBS_RETAIN_BYTES];
    float b = 0.0f;
    int ok = 0;
    if ((pread(fd, rec, sizeof(rec), 0) == (ssize_t)sizeof(rec)) &&
        (((store != 0) ? mrobs_bias_store_decode(rec, gains_crc32, &b)
                       : mrobs_retain_decode(rec, gains_crc32, &b)) != 0)) {
        if (mrobs_observer_warm_start(&g_app.obs, b) == MROBS_OK) {
            ok = 1;
        }
        *b_mps2 = b;
        fprintf(stderr, "mrobs-ecu: %s %s: %s (b = %.6g m/s^2)\n", opt, path,
                (ok != 0) ? ((store != 0) ? "warm start with the stored bias, held" : "warm start, bias held")
                          : "record refused by the core, cold start",
                (double)b);
    } else if (quiet == 0) {
        fprintf(stderr, "mrobs-ecu: %s %s: no valid record for this gain table, cold start\n", opt, path);
    }
    return ok;
}

int main(int argc, char **argv)
{
    static ecu_t e;
    options_t o;
    char err[256];
    struct sigaction sa;
    const uint32_t ids[3] = {MROBS_CAN_ACCEL_SPRUNG_FRAME_ID, MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID,
                             MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID};
    int32_t init;
    int rc;
    const mrobs_gain_table_t *gains = ECU_GAINS;
    if (parse_args(argc, argv, &o) != 0) {
        return 2;
    }
    if ((o.gains_file != NULL) && (load_gains_file(o.gains_file, &gains) != 0)) {
        return 2;
    }
    if (mrobs_socketcan_open(&e.can, o.ifname, ids, 3u, o.rcvbuf, err, sizeof(err)) != 0) {
        fprintf(stderr, "mrobs-ecu: error: %s\n", err);
        return 3;
    }
    if (o.rt_priority > 0) {
        struct sched_param sp;
        memset(&sp, 0, sizeof(sp));
        sp.sched_priority = o.rt_priority;
        /* no page faults and no preemption by normal tasks inside the 1 kHz loop */
        if ((mlockall(MCL_CURRENT | MCL_FUTURE) != 0) || (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)) {
            fprintf(stderr, "mrobs-ecu: error: --rt-priority %d: %s (needs root or CAP_SYS_NICE)\n",
                    o.rt_priority, strerror(errno));
            mrobs_socketcan_close(&e.can);
            return 4;
        }
    }
    e.retain_fd = -1;
    if (o.retain != NULL) {
        /* opened before the privilege drop: the process needs no file access after it */
        e.retain_fd = open(o.retain, O_RDWR | O_CREAT | O_CLOEXEC, S_IRUSR | S_IWUSR);
        if (e.retain_fd < 0) {
            fprintf(stderr, "mrobs-ecu: error: --retain %s: %s\n", o.retain, strerror(errno));
            mrobs_socketcan_close(&e.can);
            return 4;
        }
    }
    e.store_fd = -1;
    if (o.bias_store != NULL) {
        e.store_fd = open(o.bias_store, O_RDWR | O_CREAT | O_CLOEXEC, S_IRUSR | S_IWUSR);
        if (e.store_fd < 0) {
            fprintf(stderr, "mrobs-ecu: error: --bias-store %s: %s\n", o.bias_store, strerror(errno));
            if (e.retain_fd >= 0) {
                (void)close(e.retain_fd);
            }
            mrobs_socketcan_close(&e.can);
            return 4;
        }
    }
    if (mrobs_privilege_drop(o.run_as, err, sizeof(err)) != 0) {
        fprintf(stderr, "mrobs-ecu: error: %s\n", err);
        mrobs_socketcan_close(&e.can);
        return 4;
    }
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    (void)sigemptyset(&sa.sa_mask);
    (void)sigaction(SIGINT, &sa, NULL);
    (void)sigaction(SIGTERM, &sa, NULL);
    mrobs_latency_init(&g_lat);
    e.start_ns = mono_ns();
    init = mrobs_app_init(&g_app, gains, NULL, o.lockstep ? 1000u : (uint32_t)(e.start_ns / 1000u));
    if (init != MROBS_OK) {
        fprintf(stderr,
                "mrobs-ecu: warning: gain table rejected (%s)%s: every output reports "
                "CONFIG_FAULT\n",
                mrobs_error_name(init), (o.gains_file != NULL) ? ", --gains-file" : ECU_GAINS_NOTE);
    }
    if (!o.quiet) {
        fprintf(stderr, "mrobs-ecu: %s on %s (CAN FD), %s\n", o.lockstep ? "lock-step" : "real-time 1 kHz",
                o.ifname, (init == MROBS_OK) ? "gain table OK" : "CONFIG_FAULT");
    }
    int warm = 0;
    if ((init == MROBS_OK) && (gains != NULL)) { /* init OK implies gains != NULL */
        e.gains_crc32 = gains->crc32;
    }
    if ((e.retain_fd >= 0) && (init == MROBS_OK)) {
        float b = 0.0f;
        warm = warm_start_from(e.retain_fd, 0, e.gains_crc32, "--retain", o.retain, o.quiet, &b);
    }
    if ((e.store_fd >= 0) && (init == MROBS_OK) && !warm) {
        /* the previous drive's bias: a sensor property, so this drive need not learn it again */
        e.store_loaded = warm_start_from(e.store_fd, 1, e.gains_crc32, "--bias-store", o.bias_store, o.quiet,
                                         &e.store_b_loaded_mps2);
    }
    rc = o.lockstep ? run_lockstep(&o, &e) : run_realtime(&o, &e);
    if (e.store_fd >= 0) {
        /* a clean stop (the ignition is off): store the learnt bias for the next drive, if the
         * estimate was VALID at the end (a b in its hold or warm-up is not learnt: keep the old) */
        if ((init == MROBS_OK) && (g_app.last.status == MROBS_APP_STATUS_VALID)) {
            uint8_t rec[MROBS_RETAIN_BYTES];
            const float b = g_app.out.x[MROBS_X_B];
            mrobs_bias_store_encode(rec, e.gains_crc32, b);
            if ((pwrite(e.store_fd, rec, sizeof(rec), 0) == (ssize_t)sizeof(rec)) &&
                (fsync(e.store_fd) == 0)) {
                e.store_written = 1;
                e.store_b_written_mps2 = b;
            } else {
                fprintf(stderr, "mrobs-ecu: warning: --bias-store %s: write failed (%s), record unchanged\n",
                        o.bias_store, strerror(errno));
            }
        } else if (!o.quiet) {
            fprintf(stderr, "mrobs-ecu: --bias-store %s: last output not VALID, record unchanged\n",
                    o.bias_store);
        }
        (void)close(e.store_fd);
    }
    if (e.retain_fd >= 0) {
        /* a clean stop (the ignition is off): the next start is at rest, a cold start */
        static const uint8_t zero[MROBS_RETAIN_BYTES];
        if (pwrite(e.retain_fd, zero, sizeof(zero), 0) != (ssize_t)sizeof(zero)) {
            e.retain_write_errors++;
        }
        if (e.retain_write_errors != 0u) {
            fprintf(stderr, "mrobs-ecu: warning: --retain %s: %" PRIu32 " write(s) failed\n", o.retain,
                    e.retain_write_errors);
        }
        (void)close(e.retain_fd);
    }
    report(&o, &e);
    mrobs_socketcan_close(&e.can);
    return rc;
}
