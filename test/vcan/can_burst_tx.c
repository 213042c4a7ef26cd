/* can_burst_tx: send a burst of sequence-numbered classic CAN frames at a fixed rate on a SocketCAN
 * interface, paced by CLOCK_MONOTONIC absolute deadlines (clock_nanosleep TIMER_ABSTIME), so the
 * rate does not drift with the loop's own run time. Prints one JSON line of timing statistics.
 *
 *   can_burst_tx --iface vcan0 --count 10000 --rate-hz 1000 [--id 0x100]
 *
 * Frame i: id, DLC 8, bytes 0..3 = i (little endian), bytes 4..7 = i ^ 0xA5A5A5A5 (payload check).
 * Exit 0 when every frame was written; 1 on a write error; 2 on bad arguments or socket setup.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <inttypes.h>
#include <net/if.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

#define MAX_COUNT 100000u

static double lateness_us[MAX_COUNT]; /* per-frame wake-up lateness; static: no malloc in the loop */

static int64_t ts_ns(const struct timespec *t) { return (int64_t)t->tv_sec * 1000000000LL + t->tv_nsec; }

static struct timespec ns_ts(int64_t ns)
{
    struct timespec t;
    t.tv_sec = (time_t)(ns / 1000000000LL);
    t.tv_nsec = (long)(ns % 1000000000LL);
    return t;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int usage(const char *why)
{
    fprintf(stderr, "can_burst_tx: %s\nusage: can_burst_tx --iface IF --count N --rate-hz HZ [--id ID]\n", why);
    return 2;
}

int main(int argc, char **argv)
{
    const char *iface = "vcan0";
    unsigned long count = 10000, rate_hz = 1000, can_id = 0x100;
    for (int i = 1; i < argc; i++) {
        if (i + 1 >= argc)
            return usage("missing value");
        char *end = NULL;
        if (strcmp(argv[i], "--iface") == 0) {
            iface = argv[++i];
            continue;
        }
        unsigned long v = strtoul(argv[i + 1], &end, 0);
        if (end == argv[i + 1] || *end != '\0')
            return usage("not a number");
        if (strcmp(argv[i], "--count") == 0) count = v;
        else if (strcmp(argv[i], "--rate-hz") == 0) rate_hz = v;
        else if (strcmp(argv[i], "--id") == 0) can_id = v;
        else return usage("unknown option");
        i++;
    }
    if (count == 0 || count > MAX_COUNT || rate_hz == 0 || rate_hz > 100000 || can_id > CAN_SFF_MASK)
        return usage("count must be 1..100000, rate 1..100000 Hz, id a standard 11-bit id");

    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        fprintf(stderr, "can_burst_tx: socket(PF_CAN): %s\n", strerror(errno));
        return 2;
    }
    /* Our own frames are not needed back: keep this socket's receive queue empty. */
    int zero = 0;
    (void)setsockopt(s, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &zero, sizeof zero);
    (void)setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, NULL, 0);
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)if_nametoindex(iface);
    if (addr.can_ifindex == 0 || bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        fprintf(stderr, "can_burst_tx: bind %s: %s\n", iface, strerror(errno));
        return 2;
    }

    /* Real-time scheduling and locked memory when allowed (root in the guest); reported either way. */
    struct sched_param sp = {.sched_priority = 50};
    const int rt = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
    const int locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;

    const int64_t period_ns = 1000000000LL / (int64_t)rate_hz;
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    const int64_t t0 = ts_ns(&now) + period_ns;
    unsigned long overruns = 0, write_errors = 0, retries = 0;
    int64_t t_first = 0, t_last = 0;
    for (unsigned long i = 0; i < count; i++) {
        const int64_t deadline = t0 + (int64_t)i * period_ns;
        const struct timespec dl = ns_ts(deadline);
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &dl, NULL) == EINTR) {
        }
        clock_gettime(CLOCK_MONOTONIC, &now);
        const int64_t late = ts_ns(&now) - deadline;
        lateness_us[i] = (double)late / 1e3;
        if (late > period_ns)
            overruns++;
        struct can_frame f;
        memset(&f, 0, sizeof f);
        f.can_id = (canid_t)can_id;
        f.can_dlc = 8;
        const uint32_t seq = (uint32_t)i, chk = seq ^ 0xA5A5A5A5u;
        for (int b = 0; b < 4; b++) {
            f.data[b] = (uint8_t)(seq >> (8 * b));
            f.data[4 + b] = (uint8_t)(chk >> (8 * b));
        }
        /* A full device queue (ENOBUFS) is retried a bounded number of times, and counted. */
        ssize_t n = -1;
        for (int attempt = 0; attempt < 100; attempt++) {
            n = write(s, &f, sizeof f);
            if (n == (ssize_t)sizeof f || (errno != ENOBUFS && errno != EAGAIN))
                break;
            retries++;
            const struct timespec backoff = {0, 20000};
            nanosleep(&backoff, NULL);
        }
        if (n != (ssize_t)sizeof f) {
            write_errors++;
            fprintf(stderr, "can_burst_tx: write frame %lu: %s\n", i, n < 0 ? strerror(errno) : "short write");
            break;
        }
        if (i == 0)
            t_first = ts_ns(&now);
        t_last = ts_ns(&now);
    }
    close(s);
    const unsigned long sent = write_errors ? 0 : count;
    double sum = 0.0, max = 0.0;
    for (unsigned long i = 0; i < count; i++) {
        sum += lateness_us[i];
        if (lateness_us[i] > max)
            max = lateness_us[i];
    }
    qsort(lateness_us, count, sizeof lateness_us[0], cmp_double);
    printf("{\"tool\": \"can_burst_tx\", \"iface\": \"%s\", \"count\": %lu, \"sent\": %lu, \"rate_hz\": %lu, "
           "\"sched_fifo\": %s, \"mlockall\": %s, \"span_s\": %.6f, \"expected_span_s\": %.6f, "
           "\"lateness_us_mean\": %.1f, \"lateness_us_p50\": %.1f, \"lateness_us_p99\": %.1f, "
           "\"lateness_us_max\": %.1f, \"overruns\": %lu, \"enobufs_retries\": %lu, \"write_errors\": %lu}\n",
           iface, count, sent, rate_hz, rt ? "true" : "false", locked ? "true" : "false",
           (double)(t_last - t_first) / 1e9, (double)(count - 1) * (double)period_ns / 1e9, sum / (double)count,
           lateness_us[count / 2], lateness_us[(count * 99) / 100], max, overruns, retries, write_errors);
    return write_errors ? 1 : 0;
}
