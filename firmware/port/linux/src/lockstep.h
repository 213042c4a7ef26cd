/*
 * mrobs-ecu lock-step scheduler (pure logic, no OS calls): decides when the ECU steps in
 * lock-step mode. See firmware/port/linux/README.md for the protocol with the simulator.
 *
 * A sample is complete when one frame of each accelerometer id has ARRIVED (whatever the E2E
 * check then says: a corrupt frame still completes its half of the sample, so fault injection
 * never stalls the loop). The ECU steps
 *   - as soon as both halves arrived;
 *   - before delivering a second frame of an id that already arrived for the open sample (its
 *     partner was lost): the open sample is stepped first, with the partner missing;
 *   - when a half-complete sample has waited longer than the wait limit (partner lost and the
 *     simulator stalled waiting for our output).
 * Nothing arrived: no step (the simulator is not running; virtual time does not advance).
 */
#ifndef MROBS_LOCKSTEP_H
#define MROBS_LOCKSTEP_H

#include <stdint.h>

typedef struct mrobs_lockstep {
    uint32_t id_a, id_b;    /* the two accelerometer ids */
    uint32_t arrived;       /* bit 0: id_a, bit 1: id_b */
    uint64_t opened_ns;     /* monotonic time the open sample's first half arrived */
    uint64_t wait_ns;       /* wait limit for the second half */
    uint32_t partial_steps; /* steps run with a half missing */
    uint32_t timeout_steps; /* of those, triggered by the wait limit */
} mrobs_lockstep_t;

void mrobs_lockstep_init(mrobs_lockstep_t *ls, uint32_t id_a, uint32_t id_b, uint64_t wait_ns);

/* Before delivering a frame with this id at now_ns: 1 if the open sample must be stepped first. */
int mrobs_lockstep_before_frame(mrobs_lockstep_t *ls, uint32_t id, uint64_t now_ns);

/* After delivering it: 1 if the sample is now complete (step now). */
int mrobs_lockstep_after_frame(mrobs_lockstep_t *ls, uint32_t id, uint64_t now_ns);

/* No frame: 1 if a half-complete sample has waited past the limit (step now). */
int mrobs_lockstep_poll(mrobs_lockstep_t *ls, uint64_t now_ns);

/* How long the caller may block waiting for the next frame [ns] (UINT64_MAX: forever). */
uint64_t mrobs_lockstep_wait_left(const mrobs_lockstep_t *ls, uint64_t now_ns);

/* The caller stepped: the next frame opens a new sample. */
void mrobs_lockstep_stepped(mrobs_lockstep_t *ls);

#endif /* MROBS_LOCKSTEP_H */
