/*
 * Image for the instruction-counter test: calls the hand-written functions of insn_count_funcs.S
 * in a fixed order and checks their results. check_insn_count.py runs it under the counting
 * plugin and compares the per-call counts with the counts derived in insn_count_funcs.S.
 * Call order (the test depends on it):
 *   loop(1), loop(10), loop(100), outer(5), outer(50), tail(0), tail(7)
 */
#include "mrobs/qemu_mps2.h"

#include <stdint.h>

uint32_t mrobs_insn_loop(uint32_t n);
uint32_t mrobs_insn_outer(uint32_t n);
uint32_t mrobs_insn_tail(uint32_t n);

static volatile uint32_t v_n[7] = {1u, 10u, 100u, 5u, 50u, 0u, 7u};

static uint32_t triangle(uint32_t n)
{
    return n * (n + 1u) / 2u;
}

int main(void)
{
    uint32_t failures = 0u;
    failures += (mrobs_insn_loop(v_n[0]) == triangle(1u)) ? 0u : 1u;
    failures += (mrobs_insn_loop(v_n[1]) == triangle(10u)) ? 0u : 1u;
    failures += (mrobs_insn_loop(v_n[2]) == triangle(100u)) ? 0u : 1u;
    failures += (mrobs_insn_outer(v_n[3]) == triangle(5u) + 5u) ? 0u : 1u;
    failures += (mrobs_insn_outer(v_n[4]) == triangle(50u) + 50u) ? 0u : 1u;
    failures += (mrobs_insn_tail(v_n[5]) == 0u) ? 0u : 1u;
    failures += (mrobs_insn_tail(v_n[6]) == triangle(7u)) ? 0u : 1u;
    mrobs_semihost_write0((failures == 0u) ? "insn_count_image: results ok\n" : "insn_count_image: FAIL\n");
    return (failures == 0u) ? 0 : 1;
}
