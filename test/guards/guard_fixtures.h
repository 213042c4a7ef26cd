/* Fixtures of the allocator-guard self-test (test/guards). */
#ifndef MROBS_GUARD_FIXTURES_H
#define MROBS_GUARD_FIXTURES_H

#include <stddef.h>
#include <stdint.h>

int mrobs_guard_fixture_heap_sum(const int *values, size_t n);
size_t mrobs_guard_fixture_dup_len(const char *text);
/* Mean of the first min(n, 8) values; 0 for NULL or n == 0. */
float mrobs_guard_fixture_mean(const float *values_mps2, uint32_t n);

#endif
