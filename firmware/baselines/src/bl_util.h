/* Small float helpers shared by the baseline estimators (internal; same rules as the core:
 * no libm, fabsf is a builtin, NaN-safe comparisons). */
#ifndef MROBS_BL_UTIL_H
#define MROBS_BL_UTIL_H

#include <math.h> /* fabsf only: a builtin, inlined */
#include <stdint.h>
#include <string.h>

#include "mrobs/observer.h"

static inline uint32_t bl_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

/* not NaN, not Inf */
static inline int bl_finite(float f)
{
    return (bl_bits(f) & 0x7F800000u) != 0x7F800000u;
}

/* in [lo, hi]; false for NaN */
static inline int bl_in(float f, float lo, float hi)
{
    return (f >= lo) && (f <= hi);
}

static inline float bl_clamp(float f, float lo, float hi, uint32_t *clamped)
{
    if (f < lo) {
        *clamped = 1u;
        return lo;
    }
    if (f > hi) {
        *clamped = 1u;
        return hi;
    }
    return f;
}

static inline void bl_inc(uint32_t *c)
{
    if (*c != UINT32_MAX) {
        *c += 1u;
    }
}

static inline float bl_sign(float f)
{
    if (f > 0.0f) {
        return 1.0f;
    }
    if (f < 0.0f) {
        return -1.0f;
    }
    return 0.0f;
}

/* An accelerometer sample is accepted exactly as the core accepts it. */
static inline int bl_accel_ok(const mrobs_input_t *in, uint32_t flag, float a, float limit)
{
    return ((in->valid_flags & flag) != 0u) && bl_finite(a) && (fabsf(a) <= limit);
}

#endif /* MROBS_BL_UTIL_H */
