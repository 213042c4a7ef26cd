/* Allocation-free library in firmware style: the guard must pass it (test guard.no_heap.
 * mrobs_guard_fixture_clean). Uses libc (memcpy) and float math so it has undefined symbols
 * the guard has to look at and accept. */
#include <stdint.h>
#include <string.h>

#include "guard_fixtures.h"

float mrobs_guard_fixture_mean(const float *values_mps2, uint32_t n)
{
    float buf[8];
    const uint32_t m = (n < 8u) ? n : 8u;
    if ((values_mps2 == NULL) || (m == 0u)) {
        return 0.0f;
    }
    memcpy(buf, values_mps2, m * sizeof buf[0]);
    float sum = 0.0f;
    for (uint32_t i = 0u; i < m; ++i) {
        sum += buf[i];
    }
    return sum / (float)m;
}
