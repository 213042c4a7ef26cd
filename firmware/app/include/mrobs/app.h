/*
 * mrobs ECU application: the 1 kHz observer task between the CAN bus and the observer core.
 *
 * The core runs on the SAMPLE timeline, the task on the 1 kHz timer (mrobs_app_step):
 *   1. timeout supervision of the three inputs (E2E layer, per-message timeouts from the DBC);
 *   2. every E2E-accepted accelerometer frame gets a sample number ("seq": its alive counter
 *      unwrapped, see "Sample numbers" below) and is kept in a slot by seq, with its value and
 *      its SensorStatus (a value stuck for cfg.stuck_after_samples frames is stored as
 *      MROBS_APP_SENSOR_STUCK). Sample s of the core = sprung seq s + unsprung seq s; an input is
 *      valid for that step when its slot is filled with SensorStatus OK. The current command is
 *      a held value: valid while its channel is not timed out;
 *   3. the core (mrobs_observer_step) is brought up to the newest COMPLETE sample (every seq up
 *      to it received or known lost on both accelerometers), one core step per sample in seq
 *      order; several in one tick after a stall or a burst (catch-up), none beyond it. A tick
 *      without a new complete sample runs one step ahead on what it has (the core's gap-filled
 *      prediction: DEGRADED, the missing input flagged), so a period never goes without an
 *      estimate. Such a step is SPECULATIVE: when its missing frame arrives late (within
 *      cfg.late_window_steps steps), the app restores the core to the state before the first
 *      speculative step and re-runs the samples in order with the frame in place, so a late
 *      frame costs the estimate nothing once it is there; a frame that never comes (its seq is
 *      passed by a newer frame of its channel) stays a gap-filled step, as in the core's
 *      bad-input path (DEGRADED, then INVALID after the table's invalid_after_samples);
 *   4. the ObserverOutput frame (E2E-protected) with the status of the last core step and the
 *      per-input flags of the core steps new in this tick and of the last one, and every
 * cfg.diag_period_steps the ObserverDiag frame. Received frames reach the app through mrobs_app_rx_frame()
 * (E2E check, decode, slot); mrobs_app_task() is the complete task for a port that offers the
 * mrobs_app_port_t functions: drain at most cfg.max_rx_per_step frames, step, transmit.
 *
 * Why: a timer-driven step that takes "the newest frame of each input" turns a late frame into a
 * gap-filled step and then skips a sample when frames bunch (end of a delay, a late frame
 * catching up, a stall of the ECU or of the sender): the step count stays right but the
 * integral of the skipped accelerations is lost, 2-3 mm/s of velocity error that the certified
 * gains pull out over about a second (tools/faults/README.md, delay and jitter cases).
 *
 * Sample numbers. A channel's first accepted frame, and any frame after more than
 * MROBS_APP_LATE_WINDOW_MAX + 1 steps without one (the 4-bit counter could then alias), after an
 * E2E WRONG_SEQUENCE or REPEATED, or with the counter of the previous accepted frame (a frozen
 * counter, accepted as INITIAL after a timeout): the alive counter counts messages, not samples,
 * and a node that repeated or jumped may carry its next sample under any counter, so the arrival
 * decides (a repeat that skips a beat then pairs by time, not one sample late for good), or too far
 * ahead (MROBS_APP_SLOTS or more samples beyond the committed point), is RESYNCHRONISED: it
 * becomes the next sample the core runs. Any other accepted frame gets the seq of the previous
 * accepted frame of its channel plus the counter difference (mod 15). A resynchronised channel is
 * ANCHORED at the next tick: its newest frame is the next sample the core runs and the frames
 * counted after the resynchronised one move back with it (a burst of old frames after a long gap
 * must not run the core ahead of the sensor); moved below the committed point they are stale,
 * into the speculative steps they are late. A frame whose sample is
 * already final (later than the late window) is STALE: dropped and counted, since its period ran
 * gap-filled; MROBS_APP_LATE_WINDOW_MAX stale frames in a row (a channel late for good)
 * resynchronise the channel. Frames of one sender never overtake each other on CAN; a frame
 * that does is rejected by the E2E check (WRONG_SEQUENCE) before it gets here.
 *
 * C99, no allocation, all state in the caller-owned mrobs_app_t, bounded loops: at most
 * MROBS_APP_MAX_STEPS_PER_TICK core steps per tick (the rest of a catch-up runs next tick).
 * Times: free-running microsecond clock, wraps at 2^32 (wrap-safe differences).
 */
#ifndef MROBS_APP_H
#define MROBS_APP_H

#include <stdint.h>

#include "mrobs/can_e2e.h"
#include "mrobs/can_frame.h"
#include "mrobs/observer.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ObserverOutput.Status values (DBC VAL_ table). */
/* INIT: warm-up after (re)init, the core's MROBS_F_WARMUP (MROBS_WARMUP_S) or cfg.warmup_samples,
 * whichever is longer. */
#define MROBS_APP_STATUS_INIT 0u
#define MROBS_APP_STATUS_VALID 1u
#define MROBS_APP_STATUS_DEGRADED 2u
#define MROBS_APP_STATUS_INVALID 3u
#define MROBS_APP_STATUS_CONFIG_FAULT 4u /* gain table rejected at init: the core never runs */

/* Bits of mrobs_app_step_info_t.input_flags (same order as the DBC's ObserverOutput bits 48..55). */
#define MROBS_APP_IN_SPRUNG_INVALID (1u << 0)
#define MROBS_APP_IN_UNSPRUNG_INVALID (1u << 1)
#define MROBS_APP_IN_CURRENT_INVALID (1u << 2)
#define MROBS_APP_IN_SPRUNG_E2E_ERROR (1u << 3)
#define MROBS_APP_IN_UNSPRUNG_E2E_ERROR (1u << 4)
#define MROBS_APP_IN_CURRENT_E2E_ERROR (1u << 5)
#define MROBS_APP_IN_SENSOR_FAULT (1u << 6)
#define MROBS_APP_IN_OUTPUT_CLIPPED (1u << 7)

/* ObserverOutput.GapErrorClass (DBC): the core's predicted standard deviation of the velocity
 * error left by an input gap (mrobs_output_t.gap_error_sd_mps, observer.h "Settling after a
 * gap"), on a log2 scale a controller can compare with its own need: 0 when at most
 * MROBS_APP_GAP_CLASS0_MPS (= MROBS_GAP_SETTLED_V_MPS, the core's MROBS_F_GAP_SETTLING bar) or
 * none tracked, c = 1..14 for (2^c, 2^(c+1)] mm/s, 15 above 2^15 mm/s. */
#define MROBS_APP_GAP_CLASS0_MPS MROBS_GAP_SETTLED_V_MPS
#define MROBS_APP_GAP_CLASS_MAX 15u

/* Channels. */
#define MROBS_APP_CH_SPRUNG 0u
#define MROBS_APP_CH_UNSPRUNG 1u
#define MROBS_APP_CH_CURRENT 2u
#define MROBS_APP_N_CH 3u
#define MROBS_APP_N_ACCEL 2u /* channels 0 and 1 carry the samples */

/* Sample timeline (see the top of this file). */
#define MROBS_APP_LATE_WINDOW_MAX 8u     /* largest cfg.late_window_steps: 8 ms at 1 kHz */
#define MROBS_APP_SLOTS 16u              /* received samples kept per accelerometer (by seq mod 16) */
#define MROBS_APP_MAX_STEPS_PER_TICK 16u /* core steps one mrobs_app_step may run */

/* Hardware port: non-blocking functions the platform provides (function pointers, so that a
 * test, the Linux process and the S32K144 image link the same app object). */
typedef struct mrobs_app_port {
    void *ctx;
    /* 1: *frame filled with the oldest pending received frame; 0: none pending; < 0: driver
     * error (counted, draining stops for this step). Must not block. */
    int32_t (*rx_poll)(void *ctx, mrobs_can_frame_t *frame);
    /* 0: frame queued for transmission; < 0: not queued (counted as a tx error). Must not
     * block. */
    int32_t (*tx)(void *ctx, const mrobs_can_frame_t *frame);
    /* Monotonic time [us], wrapping at 2^32. */
    uint32_t (*now_us)(void *ctx);
} mrobs_app_port_t;

typedef struct mrobs_app_config {
    /* Speculative steps a late accelerometer frame can still revise [steps of Ts]: a frame
     * arriving up to this many periods after the step that needed it is re-run in order
     * (mrobs_app_step); 0..MROBS_APP_LATE_WINDOW_MAX, 0 = a step is final when it runs (a late
     * frame is then stale: resynchronised as the newest sample). */
    uint32_t late_window_steps;
    uint32_t warmup_samples;    /* at least N steps after (re)init reported INIT; 0..1e6 */
    uint32_t max_rx_per_step;   /* frames drained per mrobs_app_task call; 1..256 */
    uint32_t diag_period_steps; /* ObserverDiag every N steps; 1..65535 */
    /* Stuck-sensor monitor: an accel channel whose value is bit-identical in this many
     * consecutive accepted frames is reported stuck (SensorFault, sample invalid) until it
     * changes; 2..65535, 0 = off. A live accelerometer's noise (>= 2 LSB RMS on either DBC
     * channel at the sensors' 0.02 m/s^2) makes a run of 20 equal samples a < 1e-16 event at
     * rest; a sensor quieter than its LSB needs a longer run or the monitor off. */
    uint32_t stuck_after_samples;
} mrobs_app_config_t;

/* mrobs_app_channel_t.sensor_status of a value the stuck monitor rejected (outside the DBC's
 * two-bit SensorStatus range, so it cannot be confused with a sensor's own code). */
#define MROBS_APP_SENSOR_STUCK 4u

/* One received accelerometer sample, kept in slot[seq % MROBS_APP_SLOTS] of its channel. */
typedef struct mrobs_app_sample {
    uint32_t seq;          /* sample number (unwrapped alive counter) */
    float value_mps2;      /* physical value [m/s^2] */
    uint8_t sensor_status; /* SensorStatus (0 = OK) or MROBS_APP_SENSOR_STUCK */
    uint8_t present;       /* 1: slot holds sample seq */
    uint8_t counter;       /* its alive counter 0..14 */
    uint8_t reserved;
} mrobs_app_sample_t;

/* One input channel: E2E receiver state plus the latest accepted value. */
typedef struct mrobs_app_channel {
    mrobs_e2e_rx_t e2e;
    uint32_t rx_time_us;     /* receive time of the latest accepted frame */
    float value;             /* its physical value [m/s^2] or [A] */
    uint8_t counter;         /* its alive counter */
    uint8_t sensor_status;   /* its SensorStatus (0 = OK; always 0 for the current command) */
    uint8_t fresh;           /* accepted since the previous step */
    uint8_t e2e_error;       /* a frame was rejected since the previous step */
    uint8_t have_value;      /* a frame was accepted since init */
    uint8_t timed_out;       /* timeout state at the last step */
    uint8_t stale_run;       /* accelerometers: stale frames in a row (store_sample) */
    uint8_t seq_broken;      /* accelerometers: WRONG_SEQUENCE/REPEATED since the last accepted one */
    uint32_t value_bits;     /* bit pattern of the latest accepted value (stuck monitor) */
    uint32_t repeats;        /* consecutive accepted frames with that same value, minus one */
    uint32_t last_seq;       /* accelerometers: seq of the latest accepted frame (valid if have_value) */
    uint32_t anchor_seq;     /* accelerometers: seq given to the last resynchronised frame */
    uint32_t anchor_pending; /* 1: resynchronised since the last tick (anchored at that tick) */
} mrobs_app_channel_t;

/* What the last step did (for ports: latency bookkeeping, lock-step, logging). */
typedef struct mrobs_app_step_info {
    uint32_t input_flags; /* MROBS_APP_IN_* */
    uint32_t valid_flags; /* MROBS_IN_* handed to the core */
    uint32_t fresh_mask;  /* bit c: channel c had a fresh frame */
    uint32_t status;      /* MROBS_APP_STATUS_* sent */
    uint32_t diag_sent;   /* 1 if this step produced the diag frame */
    uint32_t core_steps;  /* core steps run in this tick (re-runs included), 0..MAX_STEPS_PER_TICK */
    uint32_t seq;         /* sample number of the last core step (valid if core_steps > 0) */
} mrobs_app_step_info_t;

/* Counters kept by the app; the platform_* ones are written by the port (it owns them). */
typedef struct mrobs_app_stats {
    uint32_t steps;
    uint32_t rx_frames;        /* frames handed to mrobs_app_rx_frame */
    uint32_t rx_ignored;       /* frames with an id this ECU does not receive */
    uint32_t rx_driver_errors; /* rx_poll < 0 */
    uint32_t tx_frames;
    uint32_t tx_errors;        /* tx < 0 */
    uint32_t rejected_samples; /* steps with a required input invalid */
    uint32_t stuck_samples;    /* accel frames the stuck monitor rejected */
    uint32_t late_samples;     /* accel frames that arrived after their step and were re-run */
    uint32_t stale_samples;    /* accel frames too late to re-run (resynchronised as newest) */
    uint32_t resyncs;          /* accel frames resynchronised (first, after a gap, stale, ahead) */
    uint32_t core_steps;       /* core steps run, re-runs included */
    uint32_t replayed_steps;   /* of those, re-runs after a late frame */
    uint32_t platform_deadline_misses;
    uint32_t platform_rx_drops;
    uint32_t platform_bus_off_events;
} mrobs_app_stats_t;

typedef struct mrobs_app {
    mrobs_observer_t obs;
    int32_t init_error; /* MROBS_OK or the core's MROBS_ERR_* */
    mrobs_app_config_t cfg;
    mrobs_app_channel_t ch[MROBS_APP_N_CH];
    mrobs_e2e_tx_t tx_output;
    mrobs_e2e_tx_t tx_diag;
    uint32_t start_us;
    mrobs_app_stats_t stats;
    mrobs_app_step_info_t last;
    mrobs_output_t out; /* the core's output of the last step */
    /* The damper current command received in step k takes effect from step k on, so the
     * observer's step k+1 gets it as the command in effect over (t_k, t_k+1] (observer.h). */
    float cmd_in_effect_A;
    uint32_t cmd_in_effect_ok; /* MROBS_IN_CMD_OK or 0 */
    /* Sample timeline: samples below commit_seq are final; run_seq is the next sample the core
     * runs (run_seq - commit_seq <= cfg.late_window_steps + 1 speculative steps, each with the
     * command it ran with); head_seq is the complete head the core was last brought up to.
     * snapshot is the core at commit_seq (valid while run_seq > commit_seq). */
    uint32_t commit_seq;
    uint32_t run_seq;
    uint32_t head_seq;
    uint32_t rerun_needed;        /* a late frame landed in [commit_seq, run_seq) */
    uint32_t last_sample_counter; /* SampleCounter of the last output */
    float spec_cmd_A[MROBS_APP_LATE_WINDOW_MAX + 1u];
    uint32_t spec_cmd_ok[MROBS_APP_LATE_WINDOW_MAX + 1u];
    mrobs_observer_t snapshot;
    mrobs_app_sample_t sample[MROBS_APP_N_ACCEL][MROBS_APP_SLOTS]; /* received samples by seq */
} mrobs_app_t;

/* Default configuration: late window 8 steps (8 ms), warmup 0 extra samples (the
 * core's own warm-up applies), 16 frames per step, diag every 100 steps (the DBC's 100 ms),
 * stuck monitor at 20 equal samples (20 ms). */
void mrobs_app_default_config(mrobs_app_config_t *cfg);

/* Initialise app at now_us with the gain table (kept by pointer, must outlive app) and cfg
 * (NULL: defaults; out-of-range fields are replaced by their defaults). A table the core
 * rejects leaves the app running in CONFIG_FAULT: every step still sends ObserverOutput with
 * status CONFIG_FAULT and zero estimates. Returns the core's MROBS_OK / MROBS_ERR_*. */
int32_t mrobs_app_init(mrobs_app_t *app, const mrobs_gain_table_t *table, const mrobs_app_config_t *cfg,
                       uint32_t now_us);

/* Hand one received frame to the app at now_us: E2E check and, if accepted, decode; an
 * accelerometer frame gets its sample number and slot (top of this file; an accelerometer
 * value that has been stuck for cfg.stuck_after_samples frames is stored with sensor_status
 * MROBS_APP_SENSOR_STUCK and counted in stats.stuck_samples), a command frame becomes the
 * channel's latest value. A frame for a sample the core already ran speculatively is counted in
 * stats.late_samples and re-run at the next mrobs_app_step. Unknown ids are counted and
 * ignored. NULL -> no effect. */
void mrobs_app_rx_frame(mrobs_app_t *app, const mrobs_can_frame_t *frame, uint32_t now_us);

/* GapErrorClass of a predicted gap error [m/s] (above): the smallest c in 0..15 with
 * sd_mps <= MROBS_APP_GAP_CLASS0_MPS * 2^c, 15 if none. Bad input: a negative value gives 0 (the
 * core never reports one), NaN gives 15 (an error of unknown size is not a small one). */
uint32_t mrobs_app_gap_error_class(float sd_mps);

/* Channels with a fresh accepted frame (bit MROBS_APP_CH_*), for lock-step schedulers. */
uint32_t mrobs_app_fresh_mask(const mrobs_app_t *app);

/* One 1 kHz tick at now_us (top of this file, step 3): let H be the complete head (the first
 * sample not yet received or known lost on both accelerometers).
 *   - H beyond the head of the last tick: the core is brought to H (re-running from the
 *     snapshot if a late frame landed among the speculative steps or H lies among them: the
 *     speculative steps beyond H are dropped, so the core follows the samples, not the timer);
 *   - otherwise (no new complete sample): one speculative step for the next sample with what
 *     has arrived of it (after a re-run if a late frame landed);
 * then the steps are final when every sample run so far is complete, or when there are more
 * than cfg.late_window_steps speculative ones. At most MROBS_APP_MAX_STEPS_PER_TICK core steps.
 * Writes the ObserverOutput frame to *out_frame (status of the last core step; an *Invalid or
 * SensorFault bit if the last core step, or a core step for a sample new in this tick, lacked
 * that input: a re-run reports nothing the earlier frames did not; SampleCounter = the sprung
 * alive counter of the last core step's sample, 15 if it had none; GapErrorClass =
 * mrobs_app_gap_error_class() of the last core step's gap_error_sd_mps), and when due the
 * ObserverDiag frame to *diag_frame (then returns 1, else 0; diag_frame may be NULL to never
 * produce it). app or out_frame NULL -> returns 0, nothing written. */
uint32_t mrobs_app_step(mrobs_app_t *app, uint32_t now_us, mrobs_can_frame_t *out_frame,
                        mrobs_can_frame_t *diag_frame);

/* The complete task: drain up to cfg.max_rx_per_step frames from port->rx_poll (timestamped
 * with port->now_us), step, and transmit the output (and diag) frame through port->tx.
 * Never blocks beyond the port functions. NULL or incomplete port -> nothing happens. */
void mrobs_app_task(mrobs_app_t *app, const mrobs_app_port_t *port);

#ifdef __cplusplus
}
#endif

#endif /* MROBS_APP_H */
