/* mrobs-hostsim fault injection: one fault per run, on the frames host_sim sends (pure logic, no
 * CAN: unit-tested in host_sim/can/tests/test_hostsim_faults.c).
 *
 * Spec (--fault): KIND[,key=value...]
 *   KIND  none | drop | crc | freeze | dataid | dup | reorder | stuck | sat | bias | delay | linkdown
 *   ch    sprung | unsprung | cmd | accel (both accelerometers) | all      (default sprung)
 *   t0    fault start [s of simulated time]                                 (default 2.5)
 *   dur   fault duration [s]; 0 = to the end of the run                     (default 0)
 *   p     per-frame probability of the event while active (drop, crc, dup) (default 1)
 *   value stuck: the value held [m/s^2] (default: the value at t0); bias: the offset [m/s^2]
 *   delay_ms, jitter_ms  delay: every frame of ch sent delay_ms + U{0..jitter_ms} whole ms late,
 *                        in order (the bus is FIFO); real time only
 * What each does to a frame of ch in [t0, t0 + dur):
 *   drop     not sent (random with p: Bernoulli per frame, seeded; p = 1: a burst)
 *   crc      one random bit of the frame flipped after protection (CRC check fails)
 *   freeze   alive counter frozen at its value at t0, CRC recomputed (a valid frame, repeated counter)
 *   dataid   protected with the DataID of another message (AccelSprung <-> AccelUnsprung, the
 *            command with AccelSprung's): a mis-routed frame, whose CRC fails at the receiver
 *   dup      sent twice (same counter)
 *   reorder  frames of samples k, k+1 swapped on the bus (k+1 first), pairwise through the window
 *   stuck    the sensor value held (valid frame, SensorStatus OK)
 *   sat      the raw value at the saturation code of the sign of the true value (+-32767/-32768)
 *   bias     value + `value` m/s^2 (valid frame)
 *   delay    see above
 *   linkdown the interface is set down at t0 and up at t0 + dur (host_sim does it: SIOCSIFFLAGS)
 * Determinism: the random draws come from mrobs_rng (xoshiro256**) seeded with --fault-seed,
 * drawn in a fixed order (sprung, unsprung, command) only while the fault is active. */
#ifndef MROBS_HOSTSIM_FAULTS_H
#define MROBS_HOSTSIM_FAULTS_H

#include <stddef.h>
#include <stdint.h>

#include "mrobs/sim_rng.h"

typedef enum {
    HF_NONE = 0,
    HF_DROP,
    HF_CRC,
    HF_FREEZE,
    HF_DATAID,
    HF_DUP,
    HF_REORDER,
    HF_STUCK,
    HF_SAT,
    HF_BIAS,
    HF_DELAY,
    HF_LINKDOWN
} hf_kind_t;

/* Frame indices (host_sim's build_frames order). */
#define HF_SPRUNG 0
#define HF_UNSPRUNG 1
#define HF_CMD 2

/* Actions for one frame (hf_frame_action). */
#define HF_A_DROP (1u << 0)
#define HF_A_DUP (1u << 1)
#define HF_A_MODIFIED (1u << 2) /* bytes changed (crc, freeze, dataid) */
#define HF_A_HOLD (1u << 3)     /* reorder: hold back, send after the next frame of this id */

typedef struct {
    hf_kind_t kind;
    uint32_t ch_mask; /* bit HF_SPRUNG, HF_UNSPRUNG, HF_CMD */
    double t0_s, dur_s, p, value;
    int have_value;
    double delay_ms, jitter_ms;
    /* state */
    mrobs_rng_t rng;
    int held_have[2];
    double held[2];
    int frozen_have[3];
    uint8_t frozen_counter[3];
    uint64_t reorder_n[3]; /* active frames seen per id (even: hold, odd: release) */
    uint64_t events;       /* frames affected */
} hf_fault_t;

/* Parse spec into f (defaults first). 0, or -1 with a one-line reason in err naming the key. */
int hf_parse(const char *spec, uint64_t seed, hf_fault_t *f, char *err, size_t err_len);

/* Short name of the kind ("drop", ...). */
const char *hf_kind_name(hf_kind_t k);

/* 1 while the fault is active at simulated time t_s. */
int hf_active(const hf_fault_t *f, double t_s);

/* Value faults (stuck, sat, bias) on the two sensor values about to be encoded [m/s^2]. Returns a
 * bit per channel changed (1 sprung, 2 unsprung). */
uint32_t hf_apply_values(hf_fault_t *f, double t_s, double *accel_sprung_mps2, double *accel_unsprung_mps2);

/* Frame faults on an E2E-protected frame i (HF_SPRUNG/UNSPRUNG/CMD) of the sample at t_s: may
 * modify data (crc: bit flip; freeze: counter + CRC; dataid: CRC with the wrong id) and returns
 * HF_A_* for the sender (drop, dup, hold). crc_fn(data_id, data, len) computes the E2E CRC. */
uint32_t hf_frame_action(hf_fault_t *f, double t_s, int i, uint8_t *data, uint32_t len,
                         uint8_t (*crc_fn)(uint16_t data_id, const uint8_t *data, uint32_t len),
                         const uint16_t data_id[3]);

/* 1 if frame i at t_s is subject to the delay fault (no random draw). */
int hf_delay_would_apply(const hf_fault_t *f, double t_s, int i);

/* delay: the whole-ms delay of a frame of ch sent at t_s (0 outside the window or for other ids). */
uint32_t hf_delay_ms(hf_fault_t *f, double t_s, int i);

#endif
