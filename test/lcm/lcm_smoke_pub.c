/* lcm_smoke_pub: publish N mrobs_smoke.sample_t messages at a fixed rate over an LCM URL and write
 * the same messages to an LCM log (file://...?mode=w). Allocation-free per message: each sample is
 * encoded with the generated _encode() into one static buffer and sent with lcm_publish() (the
 * generated _publish() mallocs per call). Paced by absolute CLOCK_MONOTONIC deadlines.
 *
 *   lcm_smoke_pub --url URL --log PATH --channel NAME --count N --rate-hz HZ
 *
 * Exit 0 when every publish succeeded; 1 on a publish/encode error; 2 on bad arguments or setup.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <lcm/lcm.h>

#include "mrobs_smoke_sample_t.h"

#define MAX_BYTES 8

static uint8_t g_buf[4096]; /* encode buffer: bigger than _encoded_size() of the largest sample */

static int64_t mono_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000LL + t.tv_nsec;
}

static int usage(const char *why)
{
    fprintf(stderr, "lcm_smoke_pub: %s\nusage: lcm_smoke_pub --url URL --log PATH --channel NAME --count N "
                    "--rate-hz HZ\n", why);
    return 2;
}

int main(int argc, char **argv)
{
    const char *url = NULL, *log_path = NULL, *channel = "MROBS_SMOKE";
    long count = 1000, rate_hz = 1000;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--url") == 0) url = argv[i + 1];
        else if (strcmp(argv[i], "--log") == 0) log_path = argv[i + 1];
        else if (strcmp(argv[i], "--channel") == 0) channel = argv[i + 1];
        else if (strcmp(argv[i], "--count") == 0) count = strtol(argv[i + 1], NULL, 10);
        else if (strcmp(argv[i], "--rate-hz") == 0) rate_hz = strtol(argv[i + 1], NULL, 10);
        else return usage("unknown option");
    }
    if (!url || !log_path || count <= 0 || count > 1000000 || rate_hz <= 0 || rate_hz > 100000)
        return usage("need --url and --log, count 1..1e6, rate 1..1e5 Hz");
    char log_url[4200];
    if (snprintf(log_url, sizeof log_url, "file://%s?mode=w", log_path) >= (int)sizeof log_url)
        return usage("log path too long");
    lcm_t *net = lcm_create(url);
    lcm_t *log = lcm_create(log_url);
    if (!net || !log) {
        fprintf(stderr, "lcm_smoke_pub: lcm_create(%s) failed\n", net ? log_url : url);
        return 2;
    }

    char tag[32];
    int8_t bytes[MAX_BYTES];
    mrobs_smoke_sample_t msg;
    memset(&msg, 0, sizeof msg);
    msg.tag = tag;
    msg.bytes = bytes;
    const int64_t period_ns = 1000000000LL / rate_hz;
    const int64_t t0 = mono_ns() + period_ns;
    long errors = 0, max_size = 0;
    for (long i = 0; i < count; i++) {
        const int64_t deadline = t0 + i * period_ns;
        const struct timespec dl = {(time_t)(deadline / 1000000000LL), (long)(deadline % 1000000000LL)};
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &dl, NULL) == EINTR) {
        }
        const int32_t seq = (int32_t)i;
        msg.utime_us = mono_ns() / 1000;
        msg.seq = seq;
        msg.accel_mps2[0] = 0.5f * (float)seq;
        msg.accel_mps2[1] = -0.25f * (float)seq;
        msg.velocity_mps = 1e-3 * (double)seq;
        snprintf(tag, sizeof tag, "seq-%ld", i);
        msg.n_bytes = (int16_t)(seq % 8);
        for (int b = 0; b < msg.n_bytes; b++)
            bytes[b] = (int8_t)((seq + b) % 128);
        const int size = mrobs_smoke_sample_t_encoded_size(&msg);
        if (size <= 0 || size > (int)sizeof g_buf || mrobs_smoke_sample_t_encode(g_buf, 0, size, &msg) != size) {
            fprintf(stderr, "lcm_smoke_pub: encode of message %ld failed\n", i);
            errors++;
            break;
        }
        if (size > max_size)
            max_size = size;
        if (lcm_publish(net, channel, g_buf, (unsigned)size) != 0 || lcm_publish(log, channel, g_buf, (unsigned)size) != 0) {
            fprintf(stderr, "lcm_smoke_pub: lcm_publish of message %ld failed\n", i);
            errors++;
            break;
        }
    }
    const double span_s = (double)(mono_ns() - t0) / 1e9;
    lcm_destroy(log); /* closes the log file */
    lcm_destroy(net);
    printf("{\"tool\": \"lcm_smoke_pub\", \"url\": \"%s\", \"channel\": \"%s\", \"count\": %ld, \"rate_hz\": %ld, "
           "\"published\": %ld, \"max_encoded_bytes\": %ld, \"span_s\": %.3f}\n",
           url, channel, count, rate_hz, errors ? 0 : count, max_size, span_s);
    return errors ? 1 : 0;
}
