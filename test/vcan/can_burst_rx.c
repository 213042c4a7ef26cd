/* can_burst_rx: receive the burst of can_burst_tx on a SocketCAN interface and check it: every
 * sequence number 0..N-1 exactly once, in order, payload intact, and zero frames dropped by the
 * socket receive queue (the kernel's SO_RXQ_OVFL counter). Prints one JSON line.
 *
 *   can_burst_rx --iface vcan0 --count 10000 --ready-file PATH [--id 0x100] [--timeout-s 60]
 *
 * The ready file is created (atomically, by rename) once the socket is bound, so the sender is
 * started only when no frame can be missed. Exit 0 only when the burst arrived complete and clean;
 * 1 when it did not; 2 on bad arguments or socket setup.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <math.h>
#include <net/if.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40
#endif
#define MAX_COUNT 100000u

static double gap_us[MAX_COUNT]; /* inter-arrival times; static: no malloc in the loop */

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec / 1e9;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int usage(const char *why)
{
    fprintf(stderr, "can_burst_rx: %s\nusage: can_burst_rx --iface IF --count N --ready-file PATH "
                    "[--id ID] [--timeout-s S]\n", why);
    return 2;
}

int main(int argc, char **argv)
{
    const char *iface = "vcan0", *ready = NULL;
    unsigned long count = 10000, can_id = 0x100, timeout_s = 60;
    for (int i = 1; i < argc; i++) {
        if (i + 1 >= argc)
            return usage("missing value");
        if (strcmp(argv[i], "--iface") == 0) {
            iface = argv[++i];
            continue;
        }
        if (strcmp(argv[i], "--ready-file") == 0) {
            ready = argv[++i];
            continue;
        }
        char *end = NULL;
        unsigned long v = strtoul(argv[i + 1], &end, 0);
        if (end == argv[i + 1] || *end != '\0')
            return usage("not a number");
        if (strcmp(argv[i], "--count") == 0) count = v;
        else if (strcmp(argv[i], "--id") == 0) can_id = v;
        else if (strcmp(argv[i], "--timeout-s") == 0) timeout_s = v;
        else return usage("unknown option");
        i++;
    }
    if (!ready || count == 0 || count > MAX_COUNT || can_id > CAN_SFF_MASK || timeout_s == 0)
        return usage("need --ready-file, count 1..100000, a standard 11-bit id, timeout > 0");

    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        fprintf(stderr, "can_burst_rx: socket(PF_CAN): %s\n", strerror(errno));
        return 2;
    }
    const int one = 1, rcvbuf = 4 << 20;
    struct can_filter flt = {.can_id = (canid_t)can_id, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG};
    if (setsockopt(s, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one) < 0 ||
        setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, &flt, sizeof flt) < 0) {
        fprintf(stderr, "can_burst_rx: setsockopt: %s\n", strerror(errno));
        return 2;
    }
    /* A large queue rides out scheduling stalls (the sender catches up in a burst after one);
     * SO_RCVBUFFORCE (root) is not capped by net.core.rmem_max. Any drop still shows in SO_RXQ_OVFL. */
    if (setsockopt(s, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0)
        (void)setsockopt(s, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)if_nametoindex(iface);
    if (addr.can_ifindex == 0 || bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        fprintf(stderr, "can_burst_rx: bind %s: %s\n", iface, strerror(errno));
        return 2;
    }
    char tmp[4096];
    if (snprintf(tmp, sizeof tmp, "%s.tmp", ready) >= (int)sizeof tmp) {
        fprintf(stderr, "can_burst_rx: ready path too long\n");
        return 2;
    }
    FILE *rf = fopen(tmp, "w");
    if (!rf || fprintf(rf, "ready %d\n", (int)getpid()) < 0 || fclose(rf) != 0 || rename(tmp, ready) != 0) {
        fprintf(stderr, "can_burst_rx: cannot write ready file %s: %s\n", ready, strerror(errno));
        return 2;
    }

    unsigned long received = 0, in_order = 0, duplicates = 0, missing = 0, bad_payload = 0, other = 0;
    uint32_t ovfl = 0, expected = 0;
    double t_prev = 0.0, t_first = 0.0, t_last = 0.0;
    const double t_start = now_s();
    unsigned long ngaps = 0;
    while (received < count) {
        struct pollfd pfd = {.fd = s, .events = POLLIN};
        const double left_s = (double)timeout_s - (now_s() - t_start);
        if (left_s <= 0.0)
            break;
        const int pr = poll(&pfd, 1, (int)(left_s * 1000.0) + 1);
        if (pr < 0 && errno == EINTR)
            continue;
        if (pr <= 0)
            break;
        struct can_frame f;
        char ctrl[CMSG_SPACE(sizeof(uint32_t))];
        struct iovec iov = {.iov_base = &f, .iov_len = sizeof f};
        struct msghdr m;
        memset(&m, 0, sizeof m);
        m.msg_iov = &iov;
        m.msg_iovlen = 1;
        m.msg_control = ctrl;
        m.msg_controllen = sizeof ctrl;
        const ssize_t n = recvmsg(s, &m, 0);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            fprintf(stderr, "can_burst_rx: recvmsg: %s\n", strerror(errno));
            break;
        }
        const double t = now_s();
        for (struct cmsghdr *c = CMSG_FIRSTHDR(&m); c; c = CMSG_NXTHDR(&m, c))
            if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL)
                memcpy(&ovfl, CMSG_DATA(c), sizeof ovfl); /* cumulative drops of this socket */
        if (n != (ssize_t)sizeof f || f.can_dlc != 8 || (f.can_id & CAN_EFF_FLAG)) {
            other++;
            continue;
        }
        uint32_t seq = 0, chk = 0;
        for (int b = 0; b < 4; b++) {
            seq |= (uint32_t)f.data[b] << (8 * b);
            chk |= (uint32_t)f.data[4 + b] << (8 * b);
        }
        if ((seq ^ 0xA5A5A5A5u) != chk) {
            bad_payload++;
            continue;
        }
        received++;
        if (seq == expected) {
            in_order++;
            expected++;
        } else if (seq < expected) {
            duplicates++;
        } else {
            missing += seq - expected;
            expected = seq + 1;
        }
        if (received == 1)
            t_first = t;
        else if (ngaps < MAX_COUNT)
            gap_us[ngaps++] = (t - t_prev) * 1e6;
        t_prev = t_last = t;
    }
    if (expected < count)
        missing += count - expected; /* the tail that never came */
    close(s);
    double sum = 0.0, sq = 0.0, mean = 0.0, sd = 0.0;
    for (unsigned long i = 0; i < ngaps; i++)
        sum += gap_us[i];
    if (ngaps) {
        mean = sum / (double)ngaps;
        for (unsigned long i = 0; i < ngaps; i++)
            sq += (gap_us[i] - mean) * (gap_us[i] - mean);
        sd = ngaps > 1 ? sqrt(sq / (double)(ngaps - 1)) : 0.0;
        qsort(gap_us, ngaps, sizeof gap_us[0], cmp_double);
    }
    const int ok = received == count && in_order == count && duplicates == 0 && missing == 0 &&
                   bad_payload == 0 && other == 0 && ovfl == 0;
    printf("{\"tool\": \"can_burst_rx\", \"iface\": \"%s\", \"count\": %lu, \"received\": %lu, \"in_order\": %lu, "
           "\"duplicates\": %lu, \"missing\": %lu, \"bad_payload\": %lu, \"other_frames\": %lu, "
           "\"rxq_ovfl_drops\": %u, \"span_s\": %.6f, \"gap_us_mean\": %.1f, \"gap_us_sd\": %.1f, "
           "\"gap_us_min\": %.1f, \"gap_us_p50\": %.1f, \"gap_us_p99\": %.1f, \"gap_us_max\": %.1f, \"ok\": %s}\n",
           iface, count, received, in_order, duplicates, missing, bad_payload, other, ovfl, t_last - t_first,
           mean, sd, ngaps ? gap_us[0] : 0.0, ngaps ? gap_us[ngaps / 2] : 0.0,
           ngaps ? gap_us[(ngaps * 99) / 100] : 0.0, ngaps ? gap_us[ngaps - 1] : 0.0, ok ? "true" : "false");
    return ok ? 0 : 1;
}
