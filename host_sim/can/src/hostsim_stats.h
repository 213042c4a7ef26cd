/* mrobs-hostsim: run statistics kept without allocation (latency histogram, NRMSE sums).
 *
 * Latency histogram: 1 us bins over [0, MROBS_HS_LAT_BINS) us plus one overflow bin; the
 * maximum is kept exactly. Percentiles are nearest-rank (the smallest value v such that at
 * least ceil(q * n) samples are <= v), exact to the 1 us bin width below the overflow bin.
 */
#ifndef MROBS_HOSTSIM_STATS_H
#define MROBS_HOSTSIM_STATS_H

#include <stdint.h>

#define MROBS_HS_LAT_BINS 200000u /* 200 ms: anything slower is a stall, reported as >= 200 ms */

typedef struct {
    uint32_t bins[MROBS_HS_LAT_BINS + 1u]; /* last bin: overflow */
    uint64_t n;
    int64_t max_us;
    int64_t min_us;
    double sum_us;
} mrobs_hs_hist_t;

/* Zero the histogram. */
void mrobs_hs_hist_init(mrobs_hs_hist_t *h);
/* Add one latency [us]; negative values (clock step) are counted in bin 0. */
void mrobs_hs_hist_add(mrobs_hs_hist_t *h, int64_t us);
/* Nearest-rank percentile q in (0, 1] [us]; -1 when empty. Overflow -> MROBS_HS_LAT_BINS. */
int64_t mrobs_hs_hist_quantile(const mrobs_hs_hist_t *h, double q);

/* NRMSE accumulator: sum of squared error and of squared truth over the samples given. */
typedef struct {
    double sum_e2;
    double sum_v2;
    uint64_t n;
} mrobs_hs_nrmse_t;

void mrobs_hs_nrmse_add(mrobs_hs_nrmse_t *a, double est, double truth);
/* sqrt(sum_e2 / sum_v2); -1 when no sample or zero truth energy. */
double mrobs_hs_nrmse(const mrobs_hs_nrmse_t *a);

#endif
