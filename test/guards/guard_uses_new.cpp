// Deliberately allocating C++ library: operator new[]/delete[] (mangled _Znam/_Znaj, _ZdaPv)
// must be caught by the allocator guard (meta-test guard.detects_operator_new).
#include <cstddef>

extern "C" int mrobs_guard_fixture_new_sum(const int *values, std::size_t n)
{
    int *copy = new int[n];
    int sum = 0;
    for (std::size_t i = 0; i < n; ++i) {
        copy[i] = values[i];
        sum += copy[i];
    }
    delete[] copy;
    return sum;
}
