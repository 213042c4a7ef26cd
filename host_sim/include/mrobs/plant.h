/* mrobs host_sim: quarter-car plant with an MR damper (Bouc-Wen or Spencer), road inputs,
 * current schedules and accelerometer models. Host-only (double precision, libm, stdio).
 *
 * Lock-step use (one 1 ms step at a time, allocation-free after init):
 *
 *     mrobs_plant_params_t p;   mrobs_plant_params_default(&p);        // or load, see params.h
 *     mrobs_scenario_t sc;      mrobs_scenario_from_name("paper-2hz-low", &sc, &err);
 *     mrobs_plant_t plant;      mrobs_plant_init(&plant, &p, &sc, &err);  // may allocate (CSV road)
 *     mrobs_plant_output_t out; mrobs_plant_output(&plant, &out);        // sample at t = 0
 *     for (;;) {
 *         double cmd_A = mrobs_plant_scheduled_current(&plant);           // or the ECU's command
 *         mrobs_plant_step(&plant, cmd_A, &out);                          // t -> t + dt_s
 *     }
 *     mrobs_plant_free(&plant);
 *
 * Coordinates: absolute vertical displacements from static equilibrium (up positive), so
 * gravity and static preloads (spring, tyre, Spencer's k1*x0 accumulator) cancel; the
 * accelerometer outputs are the dynamic accelerations (gravity removed), as the paper's (16).
 * Damper displacement x = z_s - z_u (extension positive), velocity v = zdot_s - zdot_u.
 *
 * Timing convention of a sample k (t_k = k*dt_s): the accelerations and truth are those of the
 * state at t_k; the current command passed to the step that starts at t_k is held (zero-order
 * hold) over [t_k, t_k+1). The CSV row k written by mrobs-sim carries both.
 */
#ifndef MROBS_HOST_SIM_PLANT_H
#define MROBS_HOST_SIM_PLANT_H

#include <stddef.h>
#include <stdint.h>

#include "mrobs/sim_rng.h"

#ifdef __cplusplus
extern "C" {
#endif

/* One-line error message for every bad-input path (init, parsing, scenario names). Functions
 * taking an mrobs_err_t *err need a valid pointer (mrobs_plant_params_validate accepts NULL). */
typedef struct {
    char msg[320];
} mrobs_err_t;

typedef enum { MROBS_DAMPER_BOUC_WEN = 0, MROBS_DAMPER_SPENCER = 1 } mrobs_damper_model_t;

/* Quarter car, paper eqs. (6)-(7); c_t is an optional tyre damping (0 in the paper).
 * tyre_lift_off = 1: the tyre can push but not pull; the dynamic tyre force
 * k_t (z_u - z_r) + c_t (zdot_u - zdot_r) is capped at the static wheel load (m_s + m_u) g, so the
 * wheel leaves the road (in a pothole) instead of being pulled into it. Inactive while the wheel
 * stays on the road, i.e. identical to (7) on the paper's sine tests. */
typedef struct {
    double m_s_kg;          /* sprung mass, > 0 */
    double m_u_kg;          /* unsprung mass, > 0 */
    double k_s_N_per_m;     /* suspension spring, > 0 */
    double k_t_N_per_m;     /* tyre vertical stiffness, > 0 */
    double c_t_Ns_per_m;    /* tyre damping, >= 0 (paper: 0) */
    int tyre_lift_off;      /* 0 or 1 (default 1) */
} mrobs_vehicle_params_t;

/* Bouc-Wen damper, paper eqs. (1)-(4), evolutionary variable z in metres:
 *   F = c0(i) v + k0 x + alpha(i) z,  zdot = -gamma |v| z |z|^(n-1) - beta v |z|^n + A v,
 *   c0 = c0a + c0b i, alpha = alpha_a + alpha_b i. z saturates at z_max = (A/(beta+gamma))^(1/n) m
 *   (the usual case beta + gamma > 0, gamma >= |beta|: z runs up to z_max, not beyond).
 * eta_per_s is the current driver's bandwidth, eq. (5), used for both damper models. */
typedef struct {
    double c0a_Ns_per_m, c0b_Ns_per_mA;
    double k0_N_per_m;
    double alpha_a_N_per_m, alpha_b_N_per_mA;
    double A;               /* dimensionless (z in m, v in m/s) */
    double beta_per_m_n;    /* m^-n */
    double gamma_per_m_n;   /* m^-n */
    double n;               /* exponent, [1, 10] */
    double eta_per_s;       /* eq. (5) driver bandwidth, > 0 */
} mrobs_bouc_wen_params_t;

/* Spencer, Dyke, Sain & Carlson (1997) phenomenological model, SI units, current instead of
 * their filtered voltage; c0, c1, alpha linear in current:
 *   ydot = (alpha z + c0 xdot + k0 (x - y)) / (c0 + c1),
 *   zdot = -gamma |xdot-ydot| z |z|^(n-1) - beta (xdot-ydot) |z|^n + A (xdot-ydot),
 *   F = c1 ydot + k1 (x - x0).  In deviation coordinates the static part -k1 x0 is carried by
 *   the equilibrium, so x0_m does not enter the dynamics (kept for the record). */
typedef struct {
    double c0a_Ns_per_m, c0b_Ns_per_mA;
    double k0_N_per_m;
    double c1a_Ns_per_m, c1b_Ns_per_mA;
    double k1_N_per_m;
    double x0_m;
    double alpha_a_N_per_m, alpha_b_N_per_mA;
    double A;
    double beta_per_m_n, gamma_per_m_n;
    double n;
} mrobs_spencer_params_t;

/* One accelerometer channel: meas = q(sat((1 + scale_error) a_f + bias + noise)), a_f = a, or a
 * through a first-order low-pass of bandwidth_Hz (the sensor's own bandwidth / anti-alias
 * filter, integrated with the plant in continuous time; fixed at init), or a's mean over the
 * sample period (average_over_sample; host_sim/README.md "Sampling floor").
 * noise is white Gaussian, std noise_rms_mps2 per sample (= density * sqrt(fs/2) for a sensor
 * whose noise is flat up to Nyquist; params.c converts a given density). range_mps2 > 0
 * saturates symmetrically; lsb_mps2 > 0 quantises to the nearest multiple (the DBC scale). */
typedef struct {
    double noise_rms_mps2;  /* >= 0 */
    double bias_mps2;
    double scale_error;     /* fraction, e.g. 0.01 = +1 % */
    double range_mps2;      /* > 0 */
    double lsb_mps2;        /* >= 0, 0 = no quantisation */
    double bandwidth_Hz;    /* >= 0, 0 = ideal (no filter); else [1, 1e5) Hz */
    double average_over_sample; /* 0: a at t_k; 1: the mean of a over [t_{k-1}, t_k] (an
                                 * integrate-and-dump output, exact: the mass's velocity change
                                 * / dt; the first sample is the value at t_0); needs
                                 * bandwidth_Hz = 0; fixed at init */
} mrobs_sensor_params_t;

typedef struct {
    double rtol;            /* relative tolerance of the embedded RK5(4) step control, [1e-12, 1e-3] */
    uint32_t max_substeps;  /* per output step; exceeding it is an integrator failure */
} mrobs_integrator_params_t;

typedef struct {
    mrobs_vehicle_params_t vehicle;
    mrobs_damper_model_t model;
    mrobs_bouc_wen_params_t bw;       /* also carries eta_per_s for the driver */
    mrobs_spencer_params_t spencer;
    double i_max_A;                   /* current command clamp [0, i_max_A], > 0 */
    mrobs_sensor_params_t sensor_sprung;
    mrobs_sensor_params_t sensor_unsprung;
    mrobs_integrator_params_t integrator;
    double dt_s;                      /* output / lock-step period, [1e-4, 1e-2]; 1e-3 = 1 kHz */
} mrobs_plant_params_t;

/* ------------------------------------------------------------------ roads */
typedef enum {
    MROBS_ROAD_FLAT = 0,
    MROBS_ROAD_SINE,      /* z_r = amp sin(2 pi f t)                                   */
    MROBS_ROAD_ISO8608,   /* class A-H, waviness 2, filtered white noise (road.c)      */
    MROBS_ROAD_BUMP,      /* (1 - cos) bump of height h and length L at speed V        */
    MROBS_ROAD_POTHOLE,   /* flat-bottom hole of depth h, length L, edge ramps, speed V */
    MROBS_ROAD_STEP,      /* up-step (kerb) of height h with a ramp of length L         */
    MROBS_ROAD_CSV        /* profile from a CSV file, linear interpolation             */
} mrobs_road_type_t;

typedef struct {
    mrobs_road_type_t type;
    double amp_m;           /* SINE amplitude; BUMP/STEP height; POTHOLE depth (all > 0 = size) */
    double freq_Hz;         /* SINE */
    double length_m;        /* BUMP/POTHOLE length; STEP/POTHOLE edge ramp length */
    double ramp_m;          /* POTHOLE edge ramp length */
    double speed_mps;       /* ISO8608, BUMP, POTHOLE, STEP, CSV (spatial) */
    double t_start_s;       /* BUMP/POTHOLE/STEP: time the wheel reaches the feature */
    int iso_class;          /* 0 = A ... 7 = H */
    double iso_nc_per_m;    /* high-pass corner of the filtered noise, cycles/m (default 0.01) */
    char csv_path[256];     /* CSV */
} mrobs_road_spec_t;

/* ------------------------------------------------------------------ current schedules */
typedef enum {
    MROBS_CURRENT_CONST = 0,
    MROBS_CURRENT_STEP,     /* i0 before t_step_s, i1 from t_step_s on               */
    MROBS_CURRENT_PWM,      /* i_high for duty*period at the start of each period     */
    MROBS_CURRENT_SKYHOOK   /* skyhook in the loop on the TRUE velocities (plant.c)    */
} mrobs_current_type_t;

typedef struct {
    mrobs_current_type_t type;
    double i0_A, i1_A;      /* CONST: i0; STEP: i0 -> i1; PWM: low i0, high i1; SKYHOOK: i1 = max */
    double t_step_s;        /* STEP */
    double period_s, duty;  /* PWM: period > 0, duty in [0, 1] */
    double c_sky_Ns_per_m;  /* SKYHOOK: desired force c_sky * zdot_s when passive-feasible */
} mrobs_current_spec_t;

typedef struct {
    char name[64];
    mrobs_road_spec_t road;
    mrobs_current_spec_t current;
    double duration_s;      /* batch length (mrobs-sim); lock-step users may ignore it */
    uint64_t seed;          /* road and sensor noise streams derive from it */
} mrobs_scenario_t;

/* Road state (ISO noise filter, CSV table); owned by the plant. */
typedef struct {
    mrobs_road_spec_t spec;
    double t0_s, t1_s;       /* current step's interval for sampled roads */
    double z0_m, z1_m;       /* road at t0 and t1 (sampled roads) */
    double iso_a, iso_sigma; /* AR(1) coefficient and innovation std per dt */
    mrobs_rng_t rng;
    double *csv_x;           /* abscissa: time (s) or distance (m); malloc'd at init */
    double *csv_z;
    size_t csv_n;
    int csv_spatial;         /* 1: abscissa is distance, divide by speed */
    size_t csv_cursor;
} mrobs_road_t;

/* ------------------------------------------------------------------ plant */
/* z_s, zdot_s, z_u, zdot_u, z (hysteresis), y (Spencer), i, sprung and unsprung sensor filters */
#define MROBS_PLANT_NX 9

/* Status bits of an output sample (and sticky in mrobs_plant_t.status_sticky). */
#define MROBS_SIM_SAT_SPRUNG      (1u << 0)  /* sprung sensor saturated at its range */
#define MROBS_SIM_SAT_UNSPRUNG    (1u << 1)
#define MROBS_SIM_CMD_CLAMPED     (1u << 2)  /* current command outside [0, i_max]: clamped */
#define MROBS_SIM_CMD_NONFINITE   (1u << 3)  /* NaN/Inf command: replaced by the previous one */
#define MROBS_SIM_INTEGRATOR_FAIL (1u << 4)  /* substep limit or non-finite state: state frozen */
#define MROBS_SIM_WHEEL_AIRBORNE  (1u << 5)  /* tyre off the road at this sample (lift-off model) */

typedef struct {
    double t_s;
    double accel_sprung_mps2, accel_unsprung_mps2;          /* sensor outputs */
    double accel_sprung_true_mps2, accel_unsprung_true_mps2;
    double v_rel_true_mps, x_rel_true_m, z_bw_true;         /* z in m (both models) */
    double current_true_A;
    double current_cmd_prev_A;  /* command held over the step that ENDED at this sample */
    double road_m;
    double z_s_m, zdot_s_mps, z_u_m, zdot_u_mps;
    double damper_force_N, tyre_force_N;
    double dzdot_dz_per_s;   /* stiffness indicator: d(zdot)/dz at this state */
    uint32_t substeps;       /* accepted RK substeps of the step that produced this sample */
    uint32_t status;
} mrobs_plant_output_t;

typedef struct {
    mrobs_plant_params_t p;
    mrobs_scenario_t sc;
    mrobs_road_t road;
    double x[MROBS_PLANT_NX];
    double t_s;
    uint64_t k;             /* samples since init */
    double h_s;             /* last accepted RK substep (carried between steps) */
    double err_old;         /* previous accepted error norm (PI step control) */
    double last_cmd_A;      /* command applied over the last step */
    double sched_cmd_A;     /* scheduled command for the step starting now */
    mrobs_rng_t rng_sprung, rng_unsprung;
    mrobs_sensor_params_t s_sprung, s_unsprung;   /* copies, may be changed between steps */
    uint32_t status_sticky;
    uint64_t substeps_total;
    uint32_t substeps_max;
    uint64_t rejected_total;
    double stiffness_max_per_s;
    int failed;
    mrobs_plant_output_t last;   /* sample at t_s */
    double zdot_s_prev_mps, zdot_u_prev_mps; /* the masses' velocities at the previous sample
                                              * (average_over_sample) */
} mrobs_plant_t;

/* Reference plant (shared/notes/observer-maths.md): m_s 400, m_u 45, k_s 30e3, k_t 250e3;
 * Bouc-Wen c0a 1000, c0b 1500, k0 500, eta 100 /s, n 2, and the hysteresis part converted to
 * z in metres. The notes give alpha_a 200 N, alpha_b 700 N/A with z dimensionless and A 150 m^-1,
 * beta = gamma = 75 m^-1 (z_max = 1). For z_m = s z (s in m) the law (1)-(2) is unchanged with
 * A_m = s A, beta_m = beta / s, gamma_m = gamma / s (m^-2), alpha_m = alpha / s (N/m). host_sim
 * takes s = 1/150 m, the convention of gains/default/design.json (tools/synth): A = 1,
 * beta = gamma = 11250 m^-2, alpha_a = 30000 N/m, alpha_b = 105000 N/(m A), so
 * z_max = (A/(beta+gamma))^(1/n) = 6.67 mm. (s = 1 m, i.e. A 150, beta = gamma = 75 m^-2,
 * alpha 200 N/m, z_max 1 m, gives the same force and motion; only z's scale differs.)
 * Spencer: the 1997 published constants in SI with volts read as amperes (plant.c).
 * Tyre lift-off on. Sensors: 0.02 m/s^2 RMS noise, no bias, ranges +-8 g / +-50 g, no
 * quantisation. Integrator rtol 1e-8, 20000 substeps; dt 1 ms. */
void mrobs_plant_params_default(mrobs_plant_params_t *p);

/* Validate every field (finite, in range). Returns 0, or -1 with err naming the field. */
int mrobs_plant_params_validate(const mrobs_plant_params_t *p, mrobs_err_t *err);

/* z_max of the active damper model in m (0 when not bounded). */
double mrobs_plant_z_max_m(const mrobs_plant_params_t *p);

/* Set up plant at static equilibrium, t = 0. Validates p and sc; loads a CSV road (malloc).
 * Returns 0, or -1 with err (nothing to free then). */
int mrobs_plant_init(mrobs_plant_t *s, const mrobs_plant_params_t *p, const mrobs_scenario_t *sc,
                     mrobs_err_t *err);

/* The sample at the present time, as computed by init or the last step (no state change:
 * the sensor noise of a sample is drawn once, when the sample is made). */
void mrobs_plant_output(mrobs_plant_t *s, mrobs_plant_output_t *out);

/* The scenario's current command for the step starting now (skyhook uses the true state). */
double mrobs_plant_scheduled_current(const mrobs_plant_t *s);

/* Advance one dt_s with current command cmd_A (ZOH), then sample. cmd outside [0, i_max_A]
 * is clamped, a non-finite cmd replaced by the previous command; both flagged in out->status.
 * After an integrator failure the state is frozen and every later sample carries
 * MROBS_SIM_INTEGRATOR_FAIL. Returns 0, or -1 on integrator failure. No allocation. */
int mrobs_plant_step(mrobs_plant_t *s, double cmd_A, mrobs_plant_output_t *out);

/* Free what init allocated (CSV road). Safe on a zeroed or failed struct. */
void mrobs_plant_free(mrobs_plant_t *s);

/* Damper force and state derivative for given state, road and command (for tests and the
 * CAN-side sim's diagnostics). dx may be NULL. */
double mrobs_plant_derivs(const mrobs_plant_params_t *p, const double x[MROBS_PLANT_NX], double z_r_m,
                          double zdot_r_mps, double cmd_A, double dx[MROBS_PLANT_NX]);

/* ------------------------------------------------------------------ roads (road.c) */
/* Set up road state; seed for the ISO noise stream. Returns 0 or -1 with err. */
int mrobs_road_init(mrobs_road_t *r, const mrobs_road_spec_t *spec, double dt_s, uint64_t seed,
                    mrobs_err_t *err);
/* Prepare [t0, t0 + dt] (draws the next ISO sample). Call once per step, in order. */
void mrobs_road_begin_step(mrobs_road_t *r, double t0_s, double dt_s);
/* Road height and vertical velocity at t (inside the current step for sampled roads). */
void mrobs_road_eval(const mrobs_road_t *r, double t_s, double *z_m, double *zdot_mps);
void mrobs_road_free(mrobs_road_t *r);
/* ISO 8608 class geometric-mean Gd(n0 = 0.1 c/m) in m^3: 16e-6 * 4^class. */
double mrobs_iso8608_gd_n0_m3(int iso_class);

/* ------------------------------------------------------------------ scenarios (scenario.c) */
/* Names: paper-{2,3,4}hz-{low,high}, iso-<A..H>-<speed m/s>, sine-<f>hz-<amp>mm, bump, pothole,
 * step, flat, csv.
 * Returns 0 or -1 with err ("unknown scenario 'x'; known: ..."). */
int mrobs_scenario_from_name(const char *name, mrobs_scenario_t *sc, mrobs_err_t *err);
/* Parse a current schedule: const:I | step:T:I0:I1 | pwm:PERIOD:DUTY:ILO:IHI | skyhook:C[:IMAX]. */
int mrobs_current_spec_parse(const char *text, mrobs_current_spec_t *c, mrobs_err_t *err);
/* Validate a scenario (finite, in range). */
int mrobs_scenario_validate(const mrobs_scenario_t *sc, mrobs_err_t *err);
/* Newline-free list of scenario names for help texts. */
const char *mrobs_scenario_names(void);

#ifdef __cplusplus
}
#endif

#endif
