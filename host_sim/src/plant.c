/* Quarter-car plant with an MR damper: dynamics (paper eqs. 1-7, Spencer 1997), an embedded
 * Runge-Kutta 5(4) integrator (Dormand & Prince 1980) with error-controlled substeps inside each
 * output step, sensor models and current schedules.
 *
 * Why adaptive RK5(4) and not fixed RK4 or an implicit step: the fitted hysteresis constants
 * make d(zdot)/dz reach 1e4..1e5 /s (shared/notes/observer-maths.md, stiffness); the step
 * controller keeps every substep inside the method's stability region (|h lambda| <~ 3.3) and the
 * local error under rtol automatically, including at the kinks of |v| and sign(z) where the
 * right-hand side is only continuous. Its cost follows the stiffness actually met, the result is
 * deterministic (the same inputs take the same substeps) and the accuracy is checked against
 * scipy's Radau in tools/sim/tests/test_reference.py. */
#include "mrobs/plant.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

enum { XS = 0, VS = 1, XU = 2, VU = 3, ZH = 4, YS = 5, IC = 6, FS = 7, FU = 8 };

void mrobs_plant_params_default(mrobs_plant_params_t *p)
{
    memset(p, 0, sizeof *p);
    p->vehicle.m_s_kg = 400.0;
    p->vehicle.m_u_kg = 45.0;
    p->vehicle.k_s_N_per_m = 30e3;
    p->vehicle.k_t_N_per_m = 250e3;
    p->vehicle.c_t_Ns_per_m = 0.0;
    p->vehicle.tyre_lift_off = 1;
    p->model = MROBS_DAMPER_BOUC_WEN;
    p->bw.c0a_Ns_per_m = 1000.0;
    p->bw.c0b_Ns_per_mA = 1500.0;
    p->bw.k0_N_per_m = 500.0;
    /* notes' values with z in metres, scale s = 1/150 m (see plant.h) */
    p->bw.alpha_a_N_per_m = 30000.0;
    p->bw.alpha_b_N_per_mA = 105000.0;
    p->bw.A = 1.0;
    p->bw.beta_per_m_n = 11250.0;
    p->bw.gamma_per_m_n = 11250.0;
    p->bw.n = 2.0;
    p->bw.eta_per_s = 100.0;
    /* Spencer et al. (1997) prototype damper, published constants converted cm -> m
     * (N s/cm x 100 = N s/m, N/cm x 100 = N/m, cm^-2 x 1e4 = m^-2), volts read as amperes. */
    p->spencer.c0a_Ns_per_m = 2100.0;
    p->spencer.c0b_Ns_per_mA = 350.0;
    p->spencer.k0_N_per_m = 4690.0;
    p->spencer.c1a_Ns_per_m = 28300.0;
    p->spencer.c1b_Ns_per_mA = 295.0;
    p->spencer.k1_N_per_m = 500.0;
    p->spencer.x0_m = 0.143;
    p->spencer.alpha_a_N_per_m = 14000.0;
    p->spencer.alpha_b_N_per_mA = 69500.0;
    p->spencer.A = 301.0;
    p->spencer.beta_per_m_n = 363e4;
    p->spencer.gamma_per_m_n = 363e4;
    p->spencer.n = 2.0;
    p->i_max_A = 3.0;
    const double g = 9.80665;
    p->sensor_sprung.noise_rms_mps2 = 0.02;
    p->sensor_sprung.range_mps2 = 8.0 * g;
    p->sensor_unsprung.noise_rms_mps2 = 0.02;
    p->sensor_unsprung.range_mps2 = 50.0 * g;
    p->integrator.rtol = 1e-8;
    p->integrator.max_substeps = 20000u;
    p->dt_s = 1e-3;
}

static int bad(mrobs_err_t *err, const char *field, double v, const char *want)
{
    if (err) {
        snprintf(err->msg, sizeof err->msg, "parameter %s = %g: %s", field, v, want);
    }
    return -1;
}

#define CHECK(cond, field, v, want)          \
    do {                                     \
        if (!(isfinite(v) && (cond))) {      \
            return bad(err, field, v, want); \
        }                                    \
    } while (0)

int mrobs_plant_params_validate(const mrobs_plant_params_t *p, mrobs_err_t *err)
{
    const mrobs_vehicle_params_t *v = &p->vehicle;
    CHECK(v->m_s_kg > 0.0 && v->m_s_kg < 1e5, "vehicle.m_s_kg", v->m_s_kg, "want (0, 1e5) kg");
    CHECK(v->m_u_kg > 0.0 && v->m_u_kg < 1e4, "vehicle.m_u_kg", v->m_u_kg, "want (0, 1e4) kg");
    CHECK(v->k_s_N_per_m > 0.0 && v->k_s_N_per_m < 1e8, "vehicle.k_s_N_per_m", v->k_s_N_per_m, "want (0, 1e8) N/m");
    CHECK(v->k_t_N_per_m > 0.0 && v->k_t_N_per_m < 1e9, "vehicle.k_t_N_per_m", v->k_t_N_per_m, "want (0, 1e9) N/m");
    CHECK(v->c_t_Ns_per_m >= 0.0 && v->c_t_Ns_per_m < 1e6, "vehicle.c_t_Ns_per_m", v->c_t_Ns_per_m,
          "want [0, 1e6) N s/m");
    if (v->tyre_lift_off != 0 && v->tyre_lift_off != 1) {
        return bad(err, "vehicle.tyre_lift_off", (double)v->tyre_lift_off, "want 0 or 1");
    }
    const mrobs_bouc_wen_params_t *b = &p->bw;
    /* eta is the driver's and always used; the Bouc-Wen set is always validated because it is
     * also what the observer's design sees (a nonsense set is a broken design file). */
    CHECK(b->eta_per_s > 0.0 && b->eta_per_s <= 1e5, "damper.eta_per_s", b->eta_per_s, "want (0, 1e5] 1/s");
    if (p->model == MROBS_DAMPER_BOUC_WEN) {
        CHECK(b->c0a_Ns_per_m >= 0.0 && b->c0a_Ns_per_m < 1e7, "damper.c0a_Ns_per_m", b->c0a_Ns_per_m, "want [0, 1e7)");
        CHECK(fabs(b->c0b_Ns_per_mA) < 1e7, "damper.c0b_Ns_per_mA", b->c0b_Ns_per_mA, "want |.| < 1e7");
        CHECK(fabs(b->k0_N_per_m) < 1e8, "damper.k0_N_per_m", b->k0_N_per_m, "want |.| < 1e8");
        CHECK(fabs(b->alpha_a_N_per_m) < 1e10, "damper.alpha_a_N_per_m", b->alpha_a_N_per_m, "want |.| < 1e10");
        CHECK(fabs(b->alpha_b_N_per_mA) < 1e10, "damper.alpha_b_N_per_mA", b->alpha_b_N_per_mA, "want |.| < 1e10");
        CHECK(b->A > 0.0 && b->A < 1e8, "damper.A", b->A, "want (0, 1e8)");
        CHECK(b->n >= 1.0 && b->n <= 10.0, "damper.n", b->n, "want [1, 10]");
        CHECK(fabs(b->beta_per_m_n) < 1e16, "damper.beta_per_m_n", b->beta_per_m_n, "want |.| < 1e16");
        CHECK(b->gamma_per_m_n + b->beta_per_m_n > 0.0 && b->gamma_per_m_n < 1e16, "damper.gamma_per_m_n",
              b->gamma_per_m_n, "want gamma + beta > 0 (bounded z) and gamma < 1e16");
        CHECK(b->c0a_Ns_per_m + b->c0b_Ns_per_mA * p->i_max_A >= 0.0, "damper.c0b_Ns_per_mA", b->c0b_Ns_per_mA,
              "c0 = c0a + c0b i must stay >= 0 up to i_max_A");
    } else {
        const mrobs_spencer_params_t *s = &p->spencer;
        CHECK(s->c0a_Ns_per_m >= 0.0 && s->c0a_Ns_per_m < 1e7, "spencer.c0a_Ns_per_m", s->c0a_Ns_per_m, "want [0, 1e7)");
        CHECK(fabs(s->c0b_Ns_per_mA) < 1e7, "spencer.c0b_Ns_per_mA", s->c0b_Ns_per_mA, "want |.| < 1e7");
        CHECK(s->c1a_Ns_per_m > 0.0 && s->c1a_Ns_per_m < 1e8, "spencer.c1a_Ns_per_m", s->c1a_Ns_per_m, "want (0, 1e8)");
        CHECK(fabs(s->c1b_Ns_per_mA) < 1e8, "spencer.c1b_Ns_per_mA", s->c1b_Ns_per_mA, "want |.| < 1e8");
        CHECK(fabs(s->k0_N_per_m) < 1e8, "spencer.k0_N_per_m", s->k0_N_per_m, "want |.| < 1e8");
        CHECK(fabs(s->k1_N_per_m) < 1e8, "spencer.k1_N_per_m", s->k1_N_per_m, "want |.| < 1e8");
        CHECK(fabs(s->x0_m) < 10.0, "spencer.x0_m", s->x0_m, "want |.| < 10 m");
        CHECK(fabs(s->alpha_a_N_per_m) < 1e10, "spencer.alpha_a_N_per_m", s->alpha_a_N_per_m, "want |.| < 1e10");
        CHECK(fabs(s->alpha_b_N_per_mA) < 1e10, "spencer.alpha_b_N_per_mA", s->alpha_b_N_per_mA, "want |.| < 1e10");
        CHECK(s->A > 0.0 && s->A < 1e8, "spencer.A", s->A, "want (0, 1e8)");
        CHECK(s->n >= 1.0 && s->n <= 10.0, "spencer.n", s->n, "want [1, 10]");
        CHECK(fabs(s->beta_per_m_n) < 1e16, "spencer.beta_per_m_n", s->beta_per_m_n, "want |.| < 1e16");
        CHECK(s->gamma_per_m_n + s->beta_per_m_n > 0.0 && s->gamma_per_m_n < 1e16, "spencer.gamma_per_m_n",
              s->gamma_per_m_n, "want gamma + beta > 0 (bounded z) and gamma < 1e16");
        CHECK(s->c0a_Ns_per_m + s->c0b_Ns_per_mA * p->i_max_A >= 0.0, "spencer.c0b_Ns_per_mA", s->c0b_Ns_per_mA,
              "c0 must stay >= 0 up to i_max_A");
        CHECK(s->c1a_Ns_per_m + s->c1b_Ns_per_mA * p->i_max_A > 0.0, "spencer.c1b_Ns_per_mA", s->c1b_Ns_per_mA,
              "c1 must stay > 0 up to i_max_A");
    }
    CHECK(p->i_max_A > 0.0 && p->i_max_A <= 100.0, "driver.i_max_A", p->i_max_A, "want (0, 100] A");
    const mrobs_sensor_params_t *ss[2] = {&p->sensor_sprung, &p->sensor_unsprung};
    const char *nm[2][5] = {
        {"sensor.sprung.noise_rms_mps2", "sensor.sprung.bias_mps2", "sensor.sprung.scale_error",
         "sensor.sprung.range_mps2", "sensor.sprung.lsb_mps2"},
        {"sensor.unsprung.noise_rms_mps2", "sensor.unsprung.bias_mps2", "sensor.unsprung.scale_error",
         "sensor.unsprung.range_mps2", "sensor.unsprung.lsb_mps2"}};
    for (int c = 0; c < 2; ++c) {
        CHECK(ss[c]->noise_rms_mps2 >= 0.0 && ss[c]->noise_rms_mps2 < 1e3, nm[c][0], ss[c]->noise_rms_mps2,
              "want [0, 1e3) m/s^2");
        CHECK(fabs(ss[c]->bias_mps2) < 1e3, nm[c][1], ss[c]->bias_mps2, "want |.| < 1e3 m/s^2");
        CHECK(ss[c]->scale_error > -0.5 && ss[c]->scale_error < 0.5, nm[c][2], ss[c]->scale_error, "want (-0.5, 0.5)");
        CHECK(ss[c]->range_mps2 > 0.0 && ss[c]->range_mps2 < 1e5, nm[c][3], ss[c]->range_mps2, "want (0, 1e5) m/s^2");
        CHECK(ss[c]->lsb_mps2 >= 0.0 && ss[c]->lsb_mps2 < ss[c]->range_mps2, nm[c][4], ss[c]->lsb_mps2,
              "want [0, range)");
        CHECK(!(ss[c]->bandwidth_Hz < 0.0) && ss[c]->bandwidth_Hz < 1e5 &&
                  (ss[c]->bandwidth_Hz <= 0.0 || ss[c]->bandwidth_Hz >= 1.0),
              c == 0 ? "sensor.sprung.bandwidth_Hz" : "sensor.unsprung.bandwidth_Hz", ss[c]->bandwidth_Hz,
              "want 0 (ideal) or [1, 1e5) Hz");
        CHECK((ss[c]->average_over_sample >= 0.0 && ss[c]->average_over_sample <= 0.0) ||
                  (ss[c]->average_over_sample >= 1.0 && ss[c]->average_over_sample <= 1.0 && ss[c]->bandwidth_Hz <= 0.0),
              c == 0 ? "sensor.sprung.average_over_sample" : "sensor.unsprung.average_over_sample",
              ss[c]->average_over_sample, "want 0, or 1 with bandwidth_Hz = 0");
    }
    CHECK(p->integrator.rtol >= 1e-12 && p->integrator.rtol <= 1e-3, "integrator.rtol", p->integrator.rtol,
          "want [1e-12, 1e-3]");
    if (p->integrator.max_substeps < 1u || p->integrator.max_substeps > 10000000u) {
        return bad(err, "integrator.max_substeps", (double)p->integrator.max_substeps, "want [1, 1e7]");
    }
    CHECK(p->dt_s >= 1e-4 && p->dt_s <= 1e-2, "sim.dt_s", p->dt_s, "want [1e-4, 1e-2] s");
    return 0;
}

static double zmax_of(double A, double beta, double gamma, double n)
{
    const double s = beta + gamma;
    return s > 0.0 ? pow(A / s, 1.0 / n) : 0.0;
}

double mrobs_plant_z_max_m(const mrobs_plant_params_t *p)
{
    if (p->model == MROBS_DAMPER_SPENCER) {
        return zmax_of(p->spencer.A, p->spencer.beta_per_m_n, p->spencer.gamma_per_m_n, p->spencer.n);
    }
    return zmax_of(p->bw.A, p->bw.beta_per_m_n, p->bw.gamma_per_m_n, p->bw.n);
}

/* Hysteresis law (2) for relative velocity w: returns zdot; *dz = d(zdot)/dz, *dw = d(zdot)/dw. */
static double bw_law(double z, double w, double A, double beta, double gamma, double n, double *dz, double *dw)
{
    const double az = fabs(z);
    double zn1, zn; /* |z|^(n-1), |z|^n */
    if (fabs(n - 2.0) < 1e-12) { /* fast path for the usual n = 2 (error <= 1e-12 relative) */
        zn1 = az;
        zn = az * az;
    } else {
        zn1 = pow(az, n - 1.0);
        zn = zn1 * az;
    }
    const double sz = (z > 0.0) ? 1.0 : ((z < 0.0) ? -1.0 : 0.0);
    const double sw = (w > 0.0) ? 1.0 : ((w < 0.0) ? -1.0 : 0.0);
    const double zdot = -gamma * fabs(w) * z * zn1 - beta * w * zn + A * w;
    if (dz) {
        *dz = -n * zn1 * (gamma * fabs(w) + beta * w * sz);
    }
    if (dw) {
        *dw = A - gamma * sw * z * zn1 - beta * zn;
    }
    return zdot;
}

/* Right-hand side. Returns the damper force F (N, eq. 1 / Spencer); dx may be NULL. */
#define G_MPS2 9.80665

static double rhs(const mrobs_plant_params_t *p, const double x[MROBS_PLANT_NX], double zr, double zrd, double u,
                  double dx[MROBS_PLANT_NX], double *dzdz, double *tyre_N, int *airborne)
{
    const mrobs_vehicle_params_t *v = &p->vehicle;
    const double xr = x[XS] - x[XU];
    const double vr = x[VS] - x[VU];
    const double i = x[IC];
    const double z = x[ZH];
    double F, zdot, ydot = 0.0, dz = 0.0;
    if (p->model == MROBS_DAMPER_SPENCER) {
        const mrobs_spencer_params_t *s = &p->spencer;
        const double c0 = s->c0a_Ns_per_m + s->c0b_Ns_per_mA * i;
        const double c1 = s->c1a_Ns_per_m + s->c1b_Ns_per_mA * i;
        const double al = s->alpha_a_N_per_m + s->alpha_b_N_per_mA * i;
        ydot = (al * z + c0 * vr + s->k0_N_per_m * (xr - x[YS])) / (c0 + c1);
        double dw = 0.0;
        zdot = bw_law(z, vr - ydot, s->A, s->beta_per_m_n, s->gamma_per_m_n, s->n, &dz, &dw);
        dz += dw * (-al / (c0 + c1)); /* z also acts through ydot */
        F = c1 * ydot + s->k1_N_per_m * xr;
    } else {
        const mrobs_bouc_wen_params_t *b = &p->bw;
        const double c0 = b->c0a_Ns_per_m + b->c0b_Ns_per_mA * i;                /* (4) */
        const double al = b->alpha_a_N_per_m + b->alpha_b_N_per_mA * i;          /* (3) */
        zdot = bw_law(z, vr, b->A, b->beta_per_m_n, b->gamma_per_m_n, b->n, &dz, NULL); /* (2) */
        F = c0 * vr + b->k0_N_per_m * xr + al * z;                               /* (1) */
    }
    double Ft = v->k_t_N_per_m * (x[XU] - zr) + v->c_t_Ns_per_m * (x[VU] - zrd);
    const double load = (v->m_s_kg + v->m_u_kg) * G_MPS2; /* static wheel load */
    int air = 0;
    if (v->tyre_lift_off && Ft > load) {
        Ft = load; /* contact force (m_s + m_u) g - Ft would be negative: wheel in the air */
        air = 1;
    }
    if (airborne) {
        *airborne = air;
    }
    if (dx) {
        dx[XS] = x[VS];
        dx[VS] = (-v->k_s_N_per_m * xr - F) / v->m_s_kg;                         /* (6) */
        dx[XU] = x[VU];
        dx[VU] = (v->k_s_N_per_m * xr + F - Ft) / v->m_u_kg;                     /* (7) */
        dx[ZH] = zdot;
        dx[YS] = ydot;
        dx[IC] = -p->bw.eta_per_s * (i - u);                                     /* (5) */
        /* sensor bandwidth: a_f' = 2 pi f_c (a - a_f); identically 0 when the sensor is ideal */
        const double ws = 6.283185307179586476925 * p->sensor_sprung.bandwidth_Hz;
        const double wu = 6.283185307179586476925 * p->sensor_unsprung.bandwidth_Hz;
        dx[FS] = ws * (dx[VS] - x[FS]);
        dx[FU] = wu * (dx[VU] - x[FU]);
    }
    if (dzdz) {
        *dzdz = dz;
    }
    if (tyre_N) {
        *tyre_N = Ft;
    }
    return F;
}

double mrobs_plant_derivs(const mrobs_plant_params_t *p, const double x[MROBS_PLANT_NX], double z_r_m,
                          double zdot_r_mps, double cmd_A, double dx[MROBS_PLANT_NX])
{
    return rhs(p, x, z_r_m, zdot_r_mps, cmd_A, dx, NULL, NULL, NULL);
}

/* ------------------------------------------------------------------ sensors */
static double sense(const mrobs_sensor_params_t *sp, mrobs_rng_t *rng, double a_true, int *sat)
{
    const double noise = sp->noise_rms_mps2 * mrobs_rng_normal(rng); /* drawn always: streams stay aligned */
    double a = (1.0 + sp->scale_error) * a_true + sp->bias_mps2 + noise;
    double lim = sp->range_mps2;
    if (sp->lsb_mps2 > 0.0) {
        lim = floor(sp->range_mps2 / sp->lsb_mps2) * sp->lsb_mps2; /* largest code inside the range */
    }
    *sat = 0;
    if (!(a < lim)) { /* also catches NaN (never expected: the state is checked finite) */
        a = lim;
        *sat = 1;
    } else if (a <= -lim) {
        a = -lim;
        *sat = 1;
    }
    if (sp->lsb_mps2 > 0.0) {
        a = round(a / sp->lsb_mps2) * sp->lsb_mps2;
    }
    return a;
}

static void make_sample(mrobs_plant_t *s, uint32_t substeps, uint32_t status)
{
    mrobs_plant_output_t *o = &s->last;
    double zr, zrd, dx[MROBS_PLANT_NX], dzdz, Ft;
    int air = 0;
    mrobs_road_eval(&s->road, s->t_s, &zr, &zrd);
    const double F = rhs(&s->p, s->x, zr, zrd, s->last_cmd_A, dx, &dzdz, &Ft, &air);
    if (air) {
        status |= MROBS_SIM_WHEEL_AIRBORNE;
    }
    o->t_s = s->t_s;
    o->accel_sprung_true_mps2 = dx[VS];
    o->accel_unsprung_true_mps2 = dx[VU];
    int sat_s, sat_u;
    double as = s->p.sensor_sprung.bandwidth_Hz > 0.0 ? s->x[FS] : dx[VS];
    double au = s->p.sensor_unsprung.bandwidth_Hz > 0.0 ? s->x[FU] : dx[VU];
    if (s->k > 0u) { /* integrate-and-dump: the mean over the sample period just ended */
        if (s->p.sensor_sprung.average_over_sample > 0.5) {
            as = (s->x[VS] - s->zdot_s_prev_mps) / s->p.dt_s;
        }
        if (s->p.sensor_unsprung.average_over_sample > 0.5) {
            au = (s->x[VU] - s->zdot_u_prev_mps) / s->p.dt_s;
        }
    }
    s->zdot_s_prev_mps = s->x[VS];
    s->zdot_u_prev_mps = s->x[VU];
    o->accel_sprung_mps2 = sense(&s->s_sprung, &s->rng_sprung, as, &sat_s);
    o->accel_unsprung_mps2 = sense(&s->s_unsprung, &s->rng_unsprung, au, &sat_u);
    o->v_rel_true_mps = s->x[VS] - s->x[VU];
    o->x_rel_true_m = s->x[XS] - s->x[XU];
    o->z_bw_true = s->x[ZH];
    o->current_true_A = s->x[IC];
    o->current_cmd_prev_A = s->last_cmd_A;
    o->road_m = zr;
    o->z_s_m = s->x[XS];
    o->zdot_s_mps = s->x[VS];
    o->z_u_m = s->x[XU];
    o->zdot_u_mps = s->x[VU];
    o->damper_force_N = F;
    o->tyre_force_N = Ft;
    o->dzdot_dz_per_s = dzdz;
    o->substeps = substeps;
    if (sat_s) {
        status |= MROBS_SIM_SAT_SPRUNG;
    }
    if (sat_u) {
        status |= MROBS_SIM_SAT_UNSPRUNG;
    }
    if (s->failed) {
        status |= MROBS_SIM_INTEGRATOR_FAIL;
    }
    o->status = status;
    s->status_sticky |= status;
    if (fabs(dzdz) > s->stiffness_max_per_s) {
        s->stiffness_max_per_s = fabs(dzdz);
    }
}

/* ------------------------------------------------------------------ init / schedule */
int mrobs_plant_init(mrobs_plant_t *s, const mrobs_plant_params_t *p, const mrobs_scenario_t *sc, mrobs_err_t *err)
{
    memset(s, 0, sizeof *s);
    if (mrobs_plant_params_validate(p, err) != 0 || mrobs_scenario_validate(sc, err) != 0) {
        return -1;
    }
    const mrobs_current_spec_t *c = &sc->current;
    if (c->i0_A > p->i_max_A || c->i1_A > p->i_max_A) {
        snprintf(err->msg, sizeof err->msg, "current schedule %g/%g A exceeds driver.i_max_A = %g A", c->i0_A, c->i1_A,
                 p->i_max_A);
        return -1;
    }
    s->p = *p;
    s->sc = *sc;
    if (mrobs_road_init(&s->road, &sc->road, p->dt_s, sc->seed, err) != 0) {
        return -1;
    }
    if (sc->road.type == MROBS_ROAD_CSV) {
        const double scale = s->road.csv_spatial ? sc->road.speed_mps : 1.0;
        const double end_t = s->road.csv_x[s->road.csv_n - 1] / scale;
        if (sc->duration_s <= 0.0) {
            s->sc.duration_s = end_t; /* csv without a duration: the whole profile */
        } else if (end_t < sc->duration_s) {
            snprintf(err->msg, sizeof err->msg, "road CSV %s: profile ends at t = %.3f s, scenario lasts %.3f s",
                     sc->road.csv_path, end_t, sc->duration_s);
            mrobs_road_free(&s->road);
            return -1;
        }
    }
    mrobs_rng_seed(&s->rng_sprung, sc->seed, 2u);
    mrobs_rng_seed(&s->rng_unsprung, sc->seed, 3u);
    s->s_sprung = p->sensor_sprung;
    s->s_unsprung = p->sensor_unsprung;
    s->h_s = p->dt_s;
    s->err_old = 1e-4;
    s->last_cmd_A = 0.0;
    /* Start at static equilibrium on the road's initial height (0 for every built-in road). */
    double zr0, zrd0; /* sampled roads start at their first sample (t0 = t1 = 0 after road init) */
    mrobs_road_eval(&s->road, 0.0, &zr0, &zrd0);
    s->x[XS] = zr0;
    s->x[XU] = zr0;
    make_sample(s, 0u, 0u);
    return 0;
}

void mrobs_plant_free(mrobs_plant_t *s) { mrobs_road_free(&s->road); }

static double clampd(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

double mrobs_plant_scheduled_current(const mrobs_plant_t *s)
{
    const mrobs_current_spec_t *c = &s->sc.current;
    const double t = (double)s->k * s->p.dt_s;
    const double eps = 1e-9 * s->p.dt_s;
    switch (c->type) {
    case MROBS_CURRENT_CONST:
        return c->i0_A;
    case MROBS_CURRENT_STEP:
        return (t >= c->t_step_s - eps) ? c->i1_A : c->i0_A;
    case MROBS_CURRENT_PWM: {
        const double ph = fmod(t + eps, c->period_s);
        return (ph < c->duty * c->period_s - eps) ? c->i1_A : c->i0_A;
    }
    case MROBS_CURRENT_SKYHOOK: {
        /* Skyhook on the TRUE sprung and relative velocities (a reference controller, not the
         * observer's): the wanted damper force is c_sky zdot_s when zdot_s v > 0 (the damper can
         * only dissipate), else the softest setting. The current comes from interpolating the
         * model's own force between i = i0 and i = i1 at the present state (exact for Bouc-Wen,
         * whose F is affine in i; a secant for Spencer), clamped to [i0, i1]. */
        const double v = s->x[VS] - s->x[VU];
        const double fdes = c->c_sky_Ns_per_m * s->x[VS];
        if (!(s->x[VS] * v > 0.0)) {
            return c->i0_A;
        }
        double xa[MROBS_PLANT_NX];
        memcpy(xa, s->x, sizeof xa);
        double zr, zrd;
        mrobs_road_eval(&s->road, s->t_s, &zr, &zrd);
        xa[IC] = c->i0_A;
        const double f0 = rhs(&s->p, xa, zr, zrd, 0.0, NULL, NULL, NULL, NULL);
        xa[IC] = c->i1_A;
        const double f1 = rhs(&s->p, xa, zr, zrd, 0.0, NULL, NULL, NULL, NULL);
        if (!(fabs(f1 - f0) > 1e-9)) {
            return c->i0_A;
        }
        return clampd(c->i0_A + (c->i1_A - c->i0_A) * (fdes - f0) / (f1 - f0), c->i0_A, c->i1_A);
    }
    }
    return 0.0;
}

/* ------------------------------------------------------------------ integrator */
/* Dormand-Prince 5(4) tableau (Hairer, Norsett & Wanner, Solving ODEs I, table 5.2). */
static const double C2 = 1.0 / 5, C3 = 3.0 / 10, C4 = 4.0 / 5, C5 = 8.0 / 9;
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561, A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247, A64 = 49.0 / 176,
                    A65 = -5103.0 / 18656;
static const double B1 = 35.0 / 384, B3 = 500.0 / 1113, B4 = 125.0 / 192, B5 = -2187.0 / 6784, B6 = 11.0 / 84;
static const double E1 = 71.0 / 57600, E3 = -71.0 / 16695, E4 = 71.0 / 1920, E5 = -17253.0 / 339200,
                    E6 = 22.0 / 525, E7 = -1.0 / 40;

static void f_at(const mrobs_plant_t *s, double t, const double *x, double u, double *dx)
{
    double zr, zrd;
    mrobs_road_eval(&s->road, t, &zr, &zrd);
    (void)rhs(&s->p, x, zr, zrd, u, dx, NULL, NULL, NULL);
}

int mrobs_plant_step(mrobs_plant_t *s, double cmd_A, mrobs_plant_output_t *out)
{
    uint32_t status = 0;
    double u = cmd_A;
    if (!isfinite(u)) {
        u = s->last_cmd_A;
        status |= MROBS_SIM_CMD_NONFINITE;
    } else if (u < 0.0 || u > s->p.i_max_A) {
        u = clampd(u, 0.0, s->p.i_max_A);
        status |= MROBS_SIM_CMD_CLAMPED;
    }
    const double dt = s->p.dt_s;
    const double t0 = s->t_s;
    const double t1 = (double)(s->k + 1u) * dt; /* no drift: t_k = k dt exactly as a product */
    mrobs_road_begin_step(&s->road, t0, t1 - t0);
    uint32_t nacc = 0;
    if (!s->failed) {
        const double rtol = s->p.integrator.rtol;
        const double zs = mrobs_plant_z_max_m(&s->p);
        const double scale[MROBS_PLANT_NX] = {1e-2, 1e-1, 1e-2, 1e-1, zs > 0.0 ? zs : 1e-2, 1e-2, 1.0, 1.0, 1.0};
        /* error norm over the states in use (an ideal sensor's filter state stays 0) */
        const double n_active = 7.0 + (s->p.sensor_sprung.bandwidth_Hz > 0.0 ? 1.0 : 0.0) +
                                (s->p.sensor_unsprung.bandwidth_Hz > 0.0 ? 1.0 : 0.0);
        double x[MROBS_PLANT_NX], k1[MROBS_PLANT_NX], k2[MROBS_PLANT_NX], k3[MROBS_PLANT_NX], k4[MROBS_PLANT_NX],
            k5[MROBS_PLANT_NX], k6[MROBS_PLANT_NX], k7[MROBS_PLANT_NX], xt[MROBS_PLANT_NX], xn[MROBS_PLANT_NX];
        memcpy(x, s->x, sizeof x);
        double t = t0;
        double h = s->h_s; /* proposed step size, carried between output steps */
        f_at(s, t, x, u, k1); /* fresh at every step: the command and sampled roads change here */
        uint32_t ntry = 0;
        int ok = 1;
        while (t < t1) {
            if (++ntry > s->p.integrator.max_substeps || h < 1e-12 * dt) {
                ok = 0;
                break;
            }
            int last = 0;
            double hs = h;
            if (t + hs >= t1 - 1e-12 * dt) {
                hs = t1 - t; /* cut to land on the output instant */
                last = 1;
            }
            int j;
            for (j = 0; j < MROBS_PLANT_NX; ++j) xt[j] = x[j] + hs * A21 * k1[j];
            f_at(s, t + C2 * hs, xt, u, k2);
            for (j = 0; j < MROBS_PLANT_NX; ++j) xt[j] = x[j] + hs * (A31 * k1[j] + A32 * k2[j]);
            f_at(s, t + C3 * hs, xt, u, k3);
            for (j = 0; j < MROBS_PLANT_NX; ++j) xt[j] = x[j] + hs * (A41 * k1[j] + A42 * k2[j] + A43 * k3[j]);
            f_at(s, t + C4 * hs, xt, u, k4);
            for (j = 0; j < MROBS_PLANT_NX; ++j)
                xt[j] = x[j] + hs * (A51 * k1[j] + A52 * k2[j] + A53 * k3[j] + A54 * k4[j]);
            f_at(s, t + C5 * hs, xt, u, k5);
            for (j = 0; j < MROBS_PLANT_NX; ++j)
                xt[j] = x[j] + hs * (A61 * k1[j] + A62 * k2[j] + A63 * k3[j] + A64 * k4[j] + A65 * k5[j]);
            const double tn = last ? t1 : t + hs;
            f_at(s, tn, xt, u, k6);
            for (j = 0; j < MROBS_PLANT_NX; ++j)
                xn[j] = x[j] + hs * (B1 * k1[j] + B3 * k3[j] + B4 * k4[j] + B5 * k5[j] + B6 * k6[j]);
            f_at(s, tn, xn, u, k7);
            double e2 = 0.0;
            int finite = 1;
            for (j = 0; j < MROBS_PLANT_NX; ++j) {
                const double ej =
                    hs * (E1 * k1[j] + E3 * k3[j] + E4 * k4[j] + E5 * k5[j] + E6 * k6[j] + E7 * k7[j]);
                const double sc = rtol * (scale[j] + fmax(fabs(x[j]), fabs(xn[j])));
                e2 += (ej / sc) * (ej / sc);
                if (!isfinite(xn[j]) || !isfinite(k7[j])) {
                    finite = 0;
                }
            }
            double en = sqrt(e2 / n_active);
            if (!finite || !isfinite(en)) {
                en = 1e10; /* reject and shrink hard */
            }
            if (en <= 1.0) {
                t = tn;
                memcpy(x, xn, sizeof x);
                memcpy(k1, k7, sizeof k1); /* FSAL */
                ++nacc;
                /* PI step-size control (Hairer, Norsett & Wanner I, IV.2, beta = 0.08): damps the
                 * accept/reject cycling of an explicit method at its stability limit */
                const double e_now = fmax(en, 1e-10);
                const double fac = fmin(5.0, fmax(0.2, 0.9 * pow(e_now, -0.2 + 0.75 * 0.08) * pow(s->err_old, 0.08)));
                s->err_old = fmax(en, 1e-4);
                /* a step cut short to land on t1 says little about the free step size */
                h = last ? fmax(h, hs * fac) : hs * fac;
                if (h > dt) {
                    h = dt;
                }
            } else {
                ++s->rejected_total;
                h = hs * fmax(0.1, 0.9 * pow(en, -0.2));
            }
        }
        s->h_s = h;
        if (ok) {
            memcpy(s->x, x, sizeof x);
        } else {
            s->failed = 1;
            status |= MROBS_SIM_INTEGRATOR_FAIL;
        }
    }
    s->k += 1u;
    s->t_s = t1;
    s->last_cmd_A = u;
    s->substeps_total += nacc;
    if (nacc > s->substeps_max) {
        s->substeps_max = nacc;
    }
    make_sample(s, nacc, status);
    if (out) {
        *out = s->last;
    }
    return s->failed ? -1 : 0;
}

void mrobs_plant_output(mrobs_plant_t *s, mrobs_plant_output_t *out) { *out = s->last; }
