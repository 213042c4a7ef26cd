/* mrobs-ecu: latency histogram with 1 us bins and exact percentiles (no allocation). */
#ifndef MROBS_LATENCY_H
#define MROBS_LATENCY_H

#include <stdint.h>

#define MROBS_LATENCY_BINS 100000u /* 0 .. 99.999 ms; larger values land in the last bin */

typedef struct mrobs_latency {
    uint32_t bins[MROBS_LATENCY_BINS];
    uint64_t count;
    int64_t max_ns;
    uint32_t negative; /* samples with a negative latency (clock stepped), counted in bin 0 */
} mrobs_latency_t;

void mrobs_latency_init(mrobs_latency_t *h);
void mrobs_latency_add_ns(mrobs_latency_t *h, int64_t ns);
/* Smallest x [us] with at least p (0..1) of the samples <= x + 1 us (bin upper edge); 0 if empty. */
double mrobs_latency_percentile_us(const mrobs_latency_t *h, double p);
double mrobs_latency_max_us(const mrobs_latency_t *h);

#endif
