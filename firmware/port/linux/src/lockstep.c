/* mrobs-ecu lock-step scheduler. See lockstep.h. */
#include "lockstep.h"

#include <stddef.h>

static uint32_t bit_of(const mrobs_lockstep_t *ls, uint32_t id)
{
    if (id == ls->id_a) {
        return 1u;
    }
    if (id == ls->id_b) {
        return 2u;
    }
    return 0u;
}

void mrobs_lockstep_init(mrobs_lockstep_t *ls, uint32_t id_a, uint32_t id_b, uint64_t wait_ns)
{
    ls->id_a = id_a;
    ls->id_b = id_b;
    ls->arrived = 0u;
    ls->opened_ns = 0u;
    ls->wait_ns = wait_ns;
    ls->partial_steps = 0u;
    ls->timeout_steps = 0u;
}

int mrobs_lockstep_before_frame(mrobs_lockstep_t *ls, uint32_t id, uint64_t now_ns)
{
    const uint32_t b = bit_of(ls, id);
    (void)now_ns;
    if ((b != 0u) && ((ls->arrived & b) != 0u)) {
        ls->partial_steps++;
        return 1;
    }
    return 0;
}

int mrobs_lockstep_after_frame(mrobs_lockstep_t *ls, uint32_t id, uint64_t now_ns)
{
    const uint32_t b = bit_of(ls, id);
    if (b == 0u) {
        return 0;
    }
    if (ls->arrived == 0u) {
        ls->opened_ns = now_ns;
    }
    ls->arrived |= b;
    return (ls->arrived == 3u) ? 1 : 0;
}

int mrobs_lockstep_poll(mrobs_lockstep_t *ls, uint64_t now_ns)
{
    if ((ls->arrived != 0u) && ((now_ns - ls->opened_ns) >= ls->wait_ns)) {
        ls->partial_steps++;
        ls->timeout_steps++;
        return 1;
    }
    return 0;
}

uint64_t mrobs_lockstep_wait_left(const mrobs_lockstep_t *ls, uint64_t now_ns)
{
    uint64_t waited;
    if (ls->arrived == 0u) {
        return UINT64_MAX;
    }
    waited = now_ns - ls->opened_ns;
    return (waited >= ls->wait_ns) ? 0u : (ls->wait_ns - waited);
}

void mrobs_lockstep_stepped(mrobs_lockstep_t *ls)
{
    ls->arrived = 0u;
}
