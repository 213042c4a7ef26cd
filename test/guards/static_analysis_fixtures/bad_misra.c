/* Deliberately non-compliant code: the MISRA C 2012 addon must report the recursion (rule 17.2)
 * and the goto (rule 15.1), and the runner must fail on them (meta-test
 * static_analysis.misra_detects_violation). Not built; only analysed. */
#include <stdint.h>

uint32_t mrobs_fixture_sum(uint32_t n)
{
    if (n == 0u) {
        goto done;
    }
    return n + mrobs_fixture_sum(n - 1u);
done:
    return 0u;
}
