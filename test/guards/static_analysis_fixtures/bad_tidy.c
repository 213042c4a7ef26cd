/* Deliberately non-conforming code: clang-tidy must flag the unbraced if and the division by a
 * zero divisor (meta-test static_analysis.clang_tidy_detects_bug). Not built; only analysed. */
#include <stdint.h>

int32_t mrobs_fixture_ratio(int32_t num)
{
    int32_t den = 0;
    if (num > 100)
        num = 100;
    return num / den;
}
