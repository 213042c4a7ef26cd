#include "mrobs/sim_rng.h"

#include <math.h>

static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

void mrobs_rng_seed(mrobs_rng_t *r, uint64_t seed, uint64_t stream)
{
    uint64_t x = seed ^ (stream * 0x9E3779B97F4A7C15ull) ^ 0x6A09E667F3BCC909ull;
    for (int i = 0; i < 4; ++i) {
        r->s[i] = splitmix64(&x);
    }
    r->spare = 0.0;
    r->has_spare = 0;
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

uint64_t mrobs_rng_next_u64(mrobs_rng_t *r)
{
    uint64_t *s = r->s;
    const uint64_t result = rotl(s[1] * 5u, 7) * 9u;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

double mrobs_rng_uniform(mrobs_rng_t *r)
{
    /* 53 random bits, shifted by one ulp so the result is in (0, 1]. */
    return (double)((mrobs_rng_next_u64(r) >> 11) + 1u) * 0x1.0p-53;
}

double mrobs_rng_normal(mrobs_rng_t *r)
{
    if (r->has_spare) {
        r->has_spare = 0;
        return r->spare;
    }
    const double u1 = mrobs_rng_uniform(r);
    const double u2 = mrobs_rng_uniform(r);
    const double rad = sqrt(-2.0 * log(u1));
    const double th = 6.283185307179586476925 * u2;
    r->spare = rad * sin(th);
    r->has_spare = 1;
    return rad * cos(th);
}
