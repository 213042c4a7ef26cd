/* Deterministic random numbers for host_sim: xoshiro256** (Blackman & Vigna) seeded through
 * splitmix64, Gaussian samples by the Box-Muller transform. Same seed -> same stream on every
 * platform with IEEE doubles and a correctly rounded libm log/sqrt/cos/sin (glibc). No rand(). */
#ifndef MROBS_HOST_SIM_RNG_H
#define MROBS_HOST_SIM_RNG_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    uint64_t s[4];
    double spare;      /* second Box-Muller sample */
    int has_spare;
} mrobs_rng_t;

/* Seed a stream: the state is four splitmix64 outputs of (seed ^ stream * golden ratio), so
 * streams with different ids are independent for practical purposes. */
void mrobs_rng_seed(mrobs_rng_t *r, uint64_t seed, uint64_t stream);
uint64_t mrobs_rng_next_u64(mrobs_rng_t *r);
/* Uniform in (0, 1]: never 0, so log() in Box-Muller is finite. */
double mrobs_rng_uniform(mrobs_rng_t *r);
/* Standard normal N(0, 1). */
double mrobs_rng_normal(mrobs_rng_t *r);

#ifdef __cplusplus
}
#endif

#endif
