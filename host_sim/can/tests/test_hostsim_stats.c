/* Unit test of mrobs-hostsim's latency histogram and NRMSE accumulator against independent
 * references: nearest-rank percentiles of the sorted sample (qsort), and the NRMSE of a known
 * signal pair computed in closed form. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "hostsim_stats.h"

static int fails = 0;
#define CHECK(c, ...)                                                                                        \
    do {                                                                                                     \
        if (!(c)) {                                                                                          \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__);                                             \
            fprintf(stderr, __VA_ARGS__);                                                                    \
            fputc('\n', stderr);                                                                             \
            fails++;                                                                                         \
        }                                                                                                    \
    } while (0)

static int cmp_i64(const void *a, const void *b)
{
    const long long x = *(const long long *)a, y = *(const long long *)b;
    return (x > y) - (x < y);
}

/* nearest rank: the ceil(q n)-th smallest value */
static long long ref_quantile(const long long *sorted, size_t n, double q)
{
    size_t rank = (size_t)ceil(q * (double)n - 1e-9);
    if (rank < 1u)
        rank = 1u;
    return sorted[rank - 1u];
}

static mrobs_hs_hist_t h; /* large */

int main(void)
{
    enum { N = 100003 };
    static long long v[N];
    unsigned long long s = 12345u;
    mrobs_hs_hist_init(&h);
    CHECK(mrobs_hs_hist_quantile(&h, 0.5) == -1, "empty histogram must report -1");
    for (size_t i = 0; i < N; ++i) {
        s = s * 6364136223846793005ULL + 1442695040888963407ULL;
        /* heavy-tailed latencies: mostly 100-400 us, a few ms, some beyond the 200 ms range */
        const unsigned r = (unsigned)(s >> 33);
        long long us = 100 + (long long)(r % 300u);
        if (r % 97u == 0u)
            us = 1000 + (long long)(r % 9000u);
        if (r % 9973u == 0u)
            us = 250000 + (long long)(r % 1000u);
        v[i] = us;
        mrobs_hs_hist_add(&h, us);
    }
    qsort(v, N, sizeof v[0], cmp_i64);
    const double qs[] = {0.001, 0.5, 0.9, 0.99, 0.999, 1.0};
    for (size_t j = 0; j < sizeof qs / sizeof qs[0]; ++j) {
        long long want = ref_quantile(v, N, qs[j]);
        if (want > (long long)MROBS_HS_LAT_BINS)
            want = (long long)MROBS_HS_LAT_BINS; /* overflow bin */
        const long long got = (long long)mrobs_hs_hist_quantile(&h, qs[j]);
        CHECK(got == want, "q %.3f: histogram %lld us, sorted reference %lld us", qs[j], got, want);
    }
    CHECK(h.max_us == v[N - 1], "max %lld, want %lld", (long long)h.max_us, v[N - 1]);
    CHECK(h.min_us == v[0], "min %lld, want %lld", (long long)h.min_us, v[0]);
    CHECK(mrobs_hs_hist_quantile(&h, 0.0) == -1 && mrobs_hs_hist_quantile(&h, 1.5) == -1, "q outside (0, 1]");

    /* NRMSE of est = 1.02 * sin + 0.01 against truth sin over whole periods:
     * e = 0.02 sin + 0.01, mean e^2 = 0.02^2/2 + 0.01^2, mean v^2 = 1/2 */
    mrobs_hs_nrmse_t a = {0.0, 0.0, 0u};
    CHECK(mrobs_hs_nrmse(&a) < 0.0, "empty NRMSE must be -1");
    const double pi = 3.14159265358979323846;
    for (int k = 0; k < 10000; ++k) {
        const double t = sin(2.0 * pi * (double)k / 1000.0);
        mrobs_hs_nrmse_add(&a, 1.02 * t + 0.01, t);
    }
    const double want = sqrt((0.02 * 0.02 / 2.0 + 0.01 * 0.01) / 0.5);
    CHECK(fabs(mrobs_hs_nrmse(&a) - want) < 1e-9, "NRMSE %.12f, closed form %.12f", mrobs_hs_nrmse(&a), want);
    if (fails == 0)
        printf("test_hostsim_stats: all checks passed\n");
    return fails ? 1 : 0;
}
