/* Deliberately allocating library: strdup allocates (guard meta-test guard.detects_strdup).
 * _POSIX_C_SOURCE for the strdup declaration under -std=c99. */
#define _POSIX_C_SOURCE 200809L
#include <stdlib.h>
#include <string.h>

#include "guard_fixtures.h"

size_t mrobs_guard_fixture_dup_len(const char *text)
{
    char *copy = strdup(text);
    const size_t n = (copy != NULL) ? strlen(copy) : 0u;
    free(copy);
    return n;
}
