// Independent double-precision reference of the mrobs observer (MROBS_FORM_DMVT_BLENDED), written
// from the equations of gain_table.h and the paper (eqs. 1-7), with Eigen: the state is a vector,
// the vertex gains a 4x8 matrix, the memberships a Kronecker product, the output a row vector.
// It shares no code with firmware/core; only the table's numbers are read from the C struct.
#pragma once

#include <Eigen/Dense>
#include <cmath>

#include "mrobs/gain_table.h"

namespace mrobs_ref {

using Vec4 = Eigen::Vector4d;
using Vec3 = Eigen::Vector3d;
using Vec8 = Eigen::Matrix<double, 8, 1>;

// Bouc-Wen law, eq. 2 with n = 2: dz/dt = g(v, z) = A v - gamma |v| z |z| - beta v z^2.
struct BoucWen {
    double A, beta, gamma;
    double g(double v, double z) const { return A * v - gamma * std::abs(v) * z * std::abs(z) - beta * v * z * z; }
    // Jacobian entries (the DMVT premises): dg/dv and dg/dz
    double dg_dv(double v, double z) const { return A - gamma * sgn(v) * z * std::abs(z) - beta * z * z; }
    double dg_dz(double v, double z) const { return -2.0 * gamma * std::abs(v) * std::abs(z) - 2.0 * beta * v * z; }
    static double sgn(double x) { return (x > 0.0) - (x < 0.0); }
    // Implicit Euler z+ = z + Ts g(v, z+) (form 2), solved by safeguarded Newton iteration on
    // r(w) = w - z - Ts g(v, w) in double: a different method from the core's closed form.
    double implicit_euler(double v, double z, double Ts) const;
};

struct Output {
    Vec4 x;
    double current_A;
    Vec3 premise;
    Vec8 h;
    double innovation;
};

class Observer {
public:
    explicit Observer(const mrobs_gain_table_t &t);
    // Length of the Kalman acquisition [s] (mrobs_observer_set_acquisition); 0 turns it off.
    void set_acquisition(double acq_s) { acq_kf_ = std::lround(acq_s / Ts_); }
    // Window of the start-up bias estimate [s] (mrobs_observer_set_bias_estimate); 0 turns it off.
    void set_bias_estimate(double window_s);
    bool bias_estimate_applied() const { return ls_applied_; }
    double bias_estimate_mps2() const { return ls_d_; }
    // One sample. An input that is not finite (or an accelerometer beyond accel_limit) is
    // rejected as gain_table.h's clarifications say: command held, sprung sample replaced by the
    // model plus the last trusted residual, unsprung sample held, no correction without the
    // sprung sample; invalid_after consecutive rejections give zero outputs and, on the next clean
    // sample, a restart from x = 0 with the bias state kept and held for MROBS_RESTART_HOLD_S
    // (the golden fault trace exercises every one of these paths).
    Output step(double accel_sprung, double accel_unsprung, double current_cmd);

    // Memberships of a premise vector: h = [lo2 hi2] (x) [lo1 hi1] (x) [lo0 hi0], so that vertex j
    // has bit0 -> premise 0 hi, bit1 -> premise 1 hi, bit2 -> premise 2 hi.
    Vec8 memberships(const Vec3 &theta_clamped) const;

    const BoucWen &bw() const { return bw_; }

private:
    int n_;
    bool implicit_z_; // form MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z
    double Ts_, m_s_, k_s_, k0_, c0a_, c0b_, aa_, ab_, lag_, i_max_;
    BoucWen bw_;
    Vec3 pmin_, pmax_;
    Vec4 smin_, smax_;
    Eigen::Matrix<double, 4, 8> K_;    // column j = gain of vertex j
    Eigen::Matrix<double, 4, 8> Kacq_; // acquisition phase (first acq_ steps after init)
    long acq_ = 0;
    long k_ = 0; // steps since init
    Vec4 x_ = Vec4::Zero();
    double i_ = 0.0;
    double am_prev_ = 0.0;
    bool have_prev_ = false;
    double accel_limit_, u_hold_ = 0.0, res_hold_ = 0.0, au_hold_ = 0.0;
    unsigned invalid_after_, consecutive_ = 0;
    unsigned au_gap_ = 0;      // rejected unsprung samples since the last trusted one
    bool au_hold_ok_ = false;  // au_hold_ is a trusted sample since (re)init
    unsigned sprung_fill_max_, consecutive_uc_ = 0; // schema 3: sprung-only outage limit, its own run
    bool invalid_ = false;
    long hold_steps_ = 0; // round(MROBS_RESTART_HOLD_S / Ts): b held this long after an outage re-init
    long bias_hold_ = 0;  // hold of the current (re)initialisation (0 after init)
    bool clean_ = false;  // a sample with every input accepted since (re)init
    bool hold_on_return_ = false;
    // Kalman acquisition (observer.h): the first acq_kf_ steps after a (re)initialisation use the
    // Kalman gain of the step, for (x1, v, z); b is not corrected then. Its covariance:
    long acq_kf_ = 0;
    Eigen::Matrix3d P_ = Eigen::Matrix3d::Zero();
    Eigen::Matrix3d P0_ = Eigen::Matrix3d::Zero();
    double zb_ = 0.0; // z bound: P0_zz = (zb / 2)^2, random walk zb^2 Ts per step
    // start-up bias estimate (observer.h): S = dx/db0 through the finite-difference Jacobians of
    // the prediction and the gain each step applied; block sums of phi r and phi^2
    long ls_block_ = 0;
    bool ls_active_ = false, ls_applied_ = false;
    Vec4 ls_S_ = Vec4::Zero();
    double ls_a_ = 0.0, ls_b_ = 0.0, ls_d_ = 0.0;
    Eigen::Matrix<double, 5, 1> ls_sum_ = Eigen::Matrix<double, 5, 1>::Zero(); // A, B, A^2, AB, B^2
    long ls_clean_ = 0;
    void ls_arm();
    // the prediction of (x1, v, z) from x with mean relative acceleration a_mean (bias-corrected)
    Vec3 predict3(const Vec3 &x, double a_mean) const;
    // d predict3 / d x by central differences of predict3 itself (not the core's closed forms)
    Eigen::Matrix3d jacobian_x(const Vec3 &x3, double a_mean) const;
    void restart(bool keep_bias);
};

} // namespace mrobs_ref
