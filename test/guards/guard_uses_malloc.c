/* Deliberately allocating library: the allocator guard must reject it (meta-test
 * guard.detects_malloc). Not firmware; exists only to prove the guard can fail. */
#include <stdlib.h>
#include <string.h>

#include "guard_fixtures.h"

int mrobs_guard_fixture_heap_sum(const int *values, size_t n)
{
    int *copy = malloc(n * sizeof *copy);
    if (copy == NULL) {
        return 0;
    }
    memcpy(copy, values, n * sizeof *copy);
    int sum = 0;
    for (size_t i = 0; i < n; ++i) {
        sum += copy[i];
    }
    free(copy);
    return sum;
}
