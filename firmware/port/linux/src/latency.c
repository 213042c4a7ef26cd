#include "latency.h"

#include <string.h>

void mrobs_latency_init(mrobs_latency_t *h)
{
    memset(h, 0, sizeof(*h));
}

void mrobs_latency_add_ns(mrobs_latency_t *h, int64_t ns)
{
    uint64_t bin;
    if (ns < 0) {
        h->negative++;
        ns = 0;
    }
    bin = (uint64_t)ns / 1000u;
    if (bin >= MROBS_LATENCY_BINS) {
        bin = MROBS_LATENCY_BINS - 1u;
    }
    h->bins[bin]++;
    h->count++;
    if (ns > h->max_ns) {
        h->max_ns = ns;
    }
}

double mrobs_latency_percentile_us(const mrobs_latency_t *h, double p)
{
    uint64_t need, seen = 0u;
    if (h->count == 0u) {
        return 0.0;
    }
    /* rank ceil(p * count), at least 1 */
    need = (uint64_t)(p * (double)h->count);
    if ((double)need < p * (double)h->count) {
        need++;
    }
    if (need == 0u) {
        need = 1u;
    }
    for (uint32_t i = 0u; i < MROBS_LATENCY_BINS; ++i) {
        seen += h->bins[i];
        if (seen >= need) {
            /* report the bin's upper edge: a conservative (never optimistic) percentile */
            const double edge = (double)(i + 1u);
            const double mx = mrobs_latency_max_us(h);
            return (edge < mx) ? edge : mx;
        }
    }
    return mrobs_latency_max_us(h);
}

double mrobs_latency_max_us(const mrobs_latency_t *h)
{
    return (double)h->max_ns / 1000.0;
}
