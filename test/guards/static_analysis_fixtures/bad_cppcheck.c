/* Deliberately wrong code: cppcheck must report the out-of-bounds write (meta-test
 * static_analysis.cppcheck_detects_bug). Not built; only analysed. */
#include <stdint.h>

uint32_t mrobs_fixture_fill(void)
{
    uint32_t buf[4];
    for (uint32_t i = 0u; i <= 4u; ++i) {
        buf[i] = i;
    }
    return buf[0];
}
