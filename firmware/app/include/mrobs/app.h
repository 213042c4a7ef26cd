/*
 * mrobs ECU application: the 1 kHz observer task between the CAN bus and the observer core.
 *
 * Per step (mrobs_app_step), hardware-independent:
 *   1. timeout supervision of the three inputs (E2E layer, per-message timeouts from the DBC);
 *   2. the sample: an accelerometer value is valid for this step only if a frame was accepted
 *      by the E2E check since the previous step ("fresh"), it is not older than
 *      cfg.sample_max_age_us ("late" otherwise), its SensorStatus is OK, and its value is not
 *      stuck (plausibility monitor: the same raw value in cfg.stuck_after_samples consecutive
 *      accepted frames, reported as SensorFault until the value changes). The current command
 *      is a held value: valid while its channel is not timed out;
 *   3. one mrobs_observer_step() with the validity flags: missing/late/corrupt inputs go down
 *      the core's bad-input path (DEGRADED, then INVALID after the table's
 *      invalid_after_samples), they never block or skip the step;
 *   4. the ObserverOutput frame (E2E-protected) with the status and the per-input flags, and
 *      every cfg.diag_period_steps the ObserverDiag frame.
 * Received frames reach the app through mrobs_app_rx_frame() (E2E check, decode, store latest);
 * mrobs_app_task() is the complete task for a port that offers the mrobs_app_port_t functions:
 * drain at most cfg.max_rx_per_step frames, step, transmit.
 *
 * C99, no allocation, all state in the caller-owned mrobs_app_t, bounded loops.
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

/* Channels. */
#define MROBS_APP_CH_SPRUNG 0u
#define MROBS_APP_CH_UNSPRUNG 1u
#define MROBS_APP_CH_CURRENT 2u
#define MROBS_APP_N_CH 3u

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
    uint32_t sample_max_age_us; /* oldest accel frame a step still uses [us]; 1..1e6 */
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

/* One input channel: E2E receiver state plus the latest accepted value. */
typedef struct mrobs_app_channel {
    mrobs_e2e_rx_t e2e;
    uint32_t rx_time_us;   /* receive time of the latest accepted frame */
    float value;           /* its physical value [m/s^2] or [A] */
    uint8_t counter;       /* its alive counter */
    uint8_t sensor_status; /* its SensorStatus (0 = OK; always 0 for the current command) */
    uint8_t fresh;         /* accepted since the previous step */
    uint8_t e2e_error;     /* a frame was rejected since the previous step */
    uint8_t have_value;    /* a frame was accepted since init */
    uint8_t timed_out;     /* timeout state at the last step */
    uint8_t reserved[2];
    uint32_t value_bits; /* bit pattern of the latest accepted value (stuck monitor) */
    uint32_t repeats;    /* consecutive accepted frames with that same value, minus one */
} mrobs_app_channel_t;

/* What the last step did (for ports: latency bookkeeping, lock-step, logging). */
typedef struct mrobs_app_step_info {
    uint32_t input_flags; /* MROBS_APP_IN_* */
    uint32_t valid_flags; /* MROBS_IN_* handed to the core */
    uint32_t fresh_mask;  /* bit c: channel c had a fresh frame */
    uint32_t status;      /* MROBS_APP_STATUS_* sent */
    uint32_t diag_sent;   /* 1 if this step produced the diag frame */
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
} mrobs_app_t;

/* Default configuration: sample_max_age 1500 us (1.5 periods), warmup 0 extra samples (the
 * core's own warm-up applies), 16 frames per step, diag every 100 steps (the DBC's 100 ms),
 * stuck monitor at 20 equal samples (20 ms). */
void mrobs_app_default_config(mrobs_app_config_t *cfg);

/* Initialise app at now_us with the gain table (kept by pointer, must outlive app) and cfg
 * (NULL: defaults; out-of-range fields are replaced by their defaults). A table the core
 * rejects leaves the app running in CONFIG_FAULT: every step still sends ObserverOutput with
 * status CONFIG_FAULT and zero estimates. Returns the core's MROBS_OK / MROBS_ERR_*. */
int32_t mrobs_app_init(mrobs_app_t *app, const mrobs_gain_table_t *table, const mrobs_app_config_t *cfg,
                       uint32_t now_us);

/* Hand one received frame to the app at now_us: E2E check and, if accepted, decode and store
 * as the channel's latest value (an accelerometer value that has been stuck for
 * cfg.stuck_after_samples frames is stored with sensor_status MROBS_APP_SENSOR_STUCK and
 * counted in stats.stuck_samples). Unknown ids are counted and ignored. NULL -> no effect. */
void mrobs_app_rx_frame(mrobs_app_t *app, const mrobs_can_frame_t *frame, uint32_t now_us);

/* Channels with a fresh accepted frame (bit MROBS_APP_CH_*), for lock-step schedulers. */
uint32_t mrobs_app_fresh_mask(const mrobs_app_t *app);

/* One 1 kHz step at now_us: writes the ObserverOutput frame to *out_frame, and when due the
 * ObserverDiag frame to *diag_frame (then returns 1, else 0; diag_frame may be NULL to never
 * produce it). app or out_frame NULL -> returns 0, nothing written. */
uint32_t mrobs_app_step(mrobs_app_t *app, uint32_t now_us, mrobs_can_frame_t *out_frame,
                        mrobs_can_frame_t *diag_frame);

/* A step for a period the platform missed (its 1 kHz timer expired more than once since the last
 * step: a stall). Runs mrobs_app_step with every channel treated as not fresh, so the core makes
 * its gap-filled step for that period, and keeps the frames received so far fresh for the next
 * mrobs_app_step. A platform calls it once per missed period, before the step of the current one:
 * the core's step count then stays the number of 1 kHz periods, as the sample timeline is (one
 * step per wake-up integrated each stall's periods as one: about a_rel x Ts of velocity error per
 * missed period, pulled out by the certified gains over a second). The accelerometer samples of
 * the missed periods were overwritten by the newest (the app keeps one per channel): their
 * unsprung part comes back through the core's gap closure. Writes the ObserverOutput frame of that
 * period to *out_frame; never a diag frame. app or out_frame NULL -> returns 0, nothing written. */
uint32_t mrobs_app_step_missed(mrobs_app_t *app, uint32_t now_us, mrobs_can_frame_t *out_frame);

/* The complete task: drain up to cfg.max_rx_per_step frames from port->rx_poll (timestamped
 * with port->now_us), step, and transmit the output (and diag) frame through port->tx.
 * Never blocks beyond the port functions. NULL or incomplete port -> nothing happens. */
void mrobs_app_task(mrobs_app_t *app, const mrobs_app_port_t *port);

#ifdef __cplusplus
}
#endif

#endif /* MROBS_APP_H */
