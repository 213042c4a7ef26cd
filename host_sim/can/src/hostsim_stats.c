/* mrobs-hostsim: latency histogram and NRMSE accumulator (see hostsim_stats.h). */
#include "hostsim_stats.h"

#include <math.h>
#include <string.h>

void mrobs_hs_hist_init(mrobs_hs_hist_t *h)
{
    memset(h, 0, sizeof *h);
    h->max_us = -1;
    h->min_us = -1;
}

void mrobs_hs_hist_add(mrobs_hs_hist_t *h, int64_t us)
{
    int64_t b = us < 0 ? 0 : us;
    if (b > (int64_t)MROBS_HS_LAT_BINS) {
        b = (int64_t)MROBS_HS_LAT_BINS;
    }
    h->bins[b]++;
    h->n++;
    h->sum_us += (double)us;
    if (us > h->max_us) {
        h->max_us = us;
    }
    if (h->min_us < 0 || us < h->min_us) {
        h->min_us = us;
    }
}

int64_t mrobs_hs_hist_quantile(const mrobs_hs_hist_t *h, double q)
{
    if (h->n == 0u || !(q > 0.0) || q > 1.0) {
        return -1;
    }
    /* rank = ceil(q n), at least 1 */
    double r = ceil(q * (double)h->n - 1e-9);
    uint64_t rank = r < 1.0 ? 1u : (uint64_t)r;
    uint64_t cum = 0u;
    for (uint32_t b = 0u; b <= MROBS_HS_LAT_BINS; ++b) {
        cum += h->bins[b];
        if (cum >= rank) {
            /* the top bin holds the exact max only when it is not the overflow bin */
            return (int64_t)b;
        }
    }
    return (int64_t)MROBS_HS_LAT_BINS;
}

void mrobs_hs_nrmse_add(mrobs_hs_nrmse_t *a, double est, double truth)
{
    const double e = est - truth;
    a->sum_e2 += e * e;
    a->sum_v2 += truth * truth;
    a->n++;
}

double mrobs_hs_nrmse(const mrobs_hs_nrmse_t *a)
{
    if (a->n == 0u || !(a->sum_v2 > 0.0)) {
        return -1.0;
    }
    return sqrt(a->sum_e2 / a->sum_v2);
}
