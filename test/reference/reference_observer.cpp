#include "reference_observer.hpp"

#include "mrobs/observer.h" // MROBS_RESTART_HOLD_S, MROBS_ACQ_*, MROBS_BIAS_LS_* only (documented constants, no code)

#include <algorithm>
#include <cmath>

namespace mrobs_ref {

double BoucWen::implicit_euler(double v, double z, double Ts) const
{
    // r(w) = w - z - Ts g(v, w) is increasing in w (dr/dw = 1 - Ts dg/dz >= 1 for gamma >= |beta|):
    // bracket the root, then Newton steps that fall outside the bracket are replaced by bisection.
    auto r = [&](double w) { return w - z - Ts * g(v, w); };
    const double step = Ts * std::abs(A * v) + 1e-300;
    double lo = z - step, hi = z + step;
    while (r(lo) > 0.0) {
        lo -= 2.0 * (hi - lo);
    }
    while (r(hi) < 0.0) {
        hi += 2.0 * (hi - lo);
    }
    double w = z;
    for (int it = 0; it < 200; ++it) {
        const double rw = r(w);
        if (rw == 0.0) {
            break;
        }
        (rw < 0.0 ? lo : hi) = w;
        double wn = w - rw / (1.0 - Ts * dg_dz(v, w));
        if (!(wn > lo && wn < hi)) {
            wn = 0.5 * (lo + hi);
        }
        if (std::abs(wn - w) <= 1e-17 * (1.0 + std::abs(w))) {
            w = wn;
            break;
        }
        w = wn;
    }
    return w;
}

Observer::Observer(const mrobs_gain_table_t &t)
    : n_(static_cast<int>(t.n_states)), implicit_z_(t.form == MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z), Ts_(t.Ts_s), m_s_(t.m_s_kg), k_s_(t.k_s_N_per_m), k0_(t.k0_N_per_m),
      c0a_(t.c0a_Ns_per_m), c0b_(t.c0b_Ns_per_mA), aa_(t.alpha_a_N_per_m), ab_(t.alpha_b_N_per_mA),
      lag_(t.current_lag), i_max_(t.current_max_A), bw_{t.A, t.beta_per_m2, t.gamma_per_m2}
{
    acq_ = static_cast<long>(t.acq_samples);
    hold_steps_ = std::lround(double(MROBS_RESTART_HOLD_S) / Ts_); // the documented constant of observer.h
    acq_kf_ = std::lround(double(MROBS_ACQ_S) / Ts_);
    ls_block_ = std::lround(double(MROBS_BIAS_LS_S) / Ts_ / double(MROBS_BIAS_LS_BLOCKS));
    zb_ = std::max(double(t.state_max[2]), -double(t.state_min[2]));
    P0_.diagonal() << double(MROBS_ACQ_P0_X1_M) * double(MROBS_ACQ_P0_X1_M),
        double(MROBS_ACQ_P0_V_MPS) * double(MROBS_ACQ_P0_V_MPS), 0.25 * zb_ * zb_;
    P_ = P0_;
    accel_limit_ = t.accel_limit_mps2;
    invalid_after_ = t.invalid_after_samples;
    sprung_fill_max_ = t.sprung_fill_max_samples;
    for (int p = 0; p < 3; ++p) {
        pmin_(p) = t.premise_min[p];
        pmax_(p) = t.premise_max[p];
    }
    for (int s = 0; s < 4; ++s) {
        smin_(s) = t.state_min[s];
        smax_(s) = t.state_max[s];
        for (int j = 0; j < 8; ++j) {
            K_(s, j) = (s < n_) ? double(t.gain[j][s]) : 0.0;
            Kacq_(s, j) = (s < n_) ? double(t.gain_acq[j][s]) : 0.0;
        }
    }
    ls_arm();
}

Vec8 Observer::memberships(const Vec3 &theta) const
{
    const Vec3 lo = (pmax_ - theta).cwiseQuotient(pmax_ - pmin_);
    Eigen::Vector2d m0(lo(0), 1.0 - lo(0)), m1(lo(1), 1.0 - lo(1)), m2(lo(2), 1.0 - lo(2));
    Eigen::Vector4d m10;
    for (int a = 0; a < 2; ++a) {
        m10.segment<2>(2 * a) = m1(a) * m0;
    }
    Vec8 h;
    for (int a = 0; a < 2; ++a) {
        h.segment<4>(4 * a) = m2(a) * m10;
    }
    return h;
}

void Observer::set_bias_estimate(double window_s)
{
    ls_block_ = std::lround(window_s / Ts_ / double(MROBS_BIAS_LS_BLOCKS));
    ls_arm();
}

// observer.h "Start-up bias estimate": armed by a (re)initialisation that starts with b = 0
void Observer::ls_arm()
{
    ls_active_ = ls_block_ > 0 && bias_hold_ == 0 && n_ == 4;
    ls_applied_ = false;
    ls_S_ << 0.0, 0.0, 0.0, 1.0;
    ls_a_ = ls_b_ = ls_d_ = 0.0;
    ls_sum_.setZero();
    ls_clean_ = 0;
}

void Observer::restart(bool keep_bias)
{
    // observer.h "Restart after an outage": b survives an outage re-initialisation and is held
    const double b = x_(3);
    x_.setZero();
    keep_bias = keep_bias && n_ == 4; // a 3-state table has no b: nothing to hold
    if (keep_bias) {
        x_(3) = b;
    }
    bias_hold_ = keep_bias ? hold_steps_ : 0;
    clean_ = false;
    k_ = 0;
    have_prev_ = false;
    am_prev_ = res_hold_ = au_hold_ = 0.0;
    au_gap_ = 0;
    au_hold_ok_ = false;
    P_ = P0_;
    ls_arm();
}

Eigen::Matrix3d Observer::jacobian_x(const Vec3 &x3, double a_mean) const
{
    const Vec3 hstep(1e-7, 1e-7, 1e-6 * zb_ + 1e-12);
    Eigen::Matrix3d F;
    for (int c = 0; c < 3; ++c) {
        Vec3 xa = x3, xb = x3;
        xa(c) += hstep(c);
        xb(c) -= hstep(c);
        F.col(c) = (predict3(xa, a_mean) - predict3(xb, a_mean)) / (2.0 * hstep(c));
    }
    return F;
}

Vec3 Observer::predict3(const Vec3 &x, double a_mean) const
{
    Vec3 p;
    p(1) = x(1) + Ts_ * a_mean;
    p(0) = x(0) + Ts_ * 0.5 * (x(1) + p(1));
    const double vm = 0.5 * (x(1) + p(1));
    if (implicit_z_) {
        p(2) = bw_.implicit_euler(vm, x(2), Ts_);
    } else {
        p(2) = x(2) + Ts_ * bw_.g(vm, x(2)) / (1.0 - Ts_ * bw_.dg_dz(vm, x(2)));
    }
    return p;
}

Output Observer::step(double as, double au, double u)
{
    const bool as_ok = std::isfinite(as) && std::abs(as) <= accel_limit_;
    const bool au_ok = std::isfinite(au) && std::abs(au) <= accel_limit_;
    const bool cmd_ok = std::isfinite(u);
    // eq. 5, first-order driver lag, exact discretisation; a rejected command is held
    if (cmd_ok) {
        u_hold_ = std::clamp(u, 0.0, i_max_);
    }
    i_ += lag_ * (u_hold_ - i_);

    const bool rejected = !as_ok || !au_ok || !cmd_ok;
    consecutive_ = rejected ? consecutive_ + 1 : 0;
    // schema 3: a sprung-only gap has its own, longer limit (it runs on the model fill)
    consecutive_uc_ = (!au_ok || !cmd_ok) ? consecutive_uc_ + 1 : 0;
    if (invalid_) {
        if (rejected) {
            return Output{Vec4::Zero(), i_, Vec3::Zero(), Vec8::Zero(), 0.0};
        }
        invalid_ = false;
        restart(hold_on_return_);
    } else if (consecutive_uc_ >= invalid_after_ || consecutive_ >= sprung_fill_max_) {
        invalid_ = true;
        // an outage of a running estimate or of a hold, not the wait for the first data after init
        hold_on_return_ = clean_ || bias_hold_ > 0;
        restart(hold_on_return_);
        return Output{Vec4::Zero(), i_, Vec3::Zero(), Vec8::Zero(), 0.0};
    }

    clean_ = clean_ || !rejected;

    // the measured relative acceleration is the model input (v' = zs'' - zu''), bias-corrected.
    // Gap fill: the model's sprung acceleration (eq. 6) at the previous estimate plus the residual
    // of the last trusted sprung sample; the last trusted unsprung sample.
    // Gap closure (gain_table.h): back after n rejected unsprung samples, the held values are
    // replaced by the line to this sample. Written here as the sums the trapezoids would have
    // integrated (not the core's closed forms): e_j = d j / (n + 1) for j = 1..n.
    if (au_ok && au_gap_ > 0 && au_hold_ok_) {
        const double d = au - au_hold_;
        double dv = 0.0, dx1 = 0.0, e_prev = 0.0;
        for (unsigned j = 1; j <= au_gap_; ++j) {
            const double e = d * j / (au_gap_ + 1.0);
            const double dv_next = dv + Ts_ * 0.5 * (e_prev + e);
            dx1 += Ts_ * 0.5 * (dv + dv_next);
            dv = dv_next;
            e_prev = e;
        }
        x_(1) -= dv;
        x_(0) -= dx1;
        am_prev_ -= e_prev;
    }
    au_gap_ = au_ok ? 0 : au_gap_ + 1;
    au_hold_ok_ = au_hold_ok_ || au_ok;

    Eigen::RowVector4d C;
    C << -(k_s_ + k0_), -(c0a_ + c0b_ * i_), -(aa_ + ab_ * i_), 0.0;
    C /= m_s_;
    const double y_prev = C * x_;
    if (as_ok) {
        res_hold_ = as - y_prev;
    }
    if (au_ok) {
        au_hold_ = au;
    }
    const double am = (as_ok ? as : y_prev + res_hold_) - (au_ok ? au : au_hold_);
    if (!have_prev_) {
        am_prev_ = am;
        have_prev_ = true;
    }
    const double b = (n_ == 4) ? x_(3) : 0.0;
    const double a_mean = 0.5 * ((am_prev_ - b) + (am - b));
    am_prev_ = am;

    // prediction (predict3): trapezoidal integration of v and x1; Bouc-Wen z by linearly implicit
    // Euler (form 1) or implicit Euler (form 2); b is constant
    Vec4 xp = x_;
    xp.head<3>() = predict3(x_.head<3>(), a_mean);

    // unmeasured premises from the predicted states, clamped to the sectors
    Vec3 theta(i_, bw_.dg_dv(xp(1), xp(2)), bw_.dg_dz(xp(1), xp(2)));
    theta = theta.cwiseMax(pmin_).cwiseMin(pmax_);
    const Vec8 h = memberships(theta);

    // measurement: sprung-mass acceleration, eq. 6 with F of eq. 1 and eqs. 3-4 (same C: i_ is
    // this step's current); no correction while the sprung sample is rejected
    const double r = as_ok ? as - C * xp : 0.0;

    // blended gain K(h) = sum_j h_j K_j
    const Eigen::Matrix<double, 4, 8> &K = (k_ < acq_) ? Kacq_ : K_;
    Vec4 kvec = K * h; // the gain this step applies (b's row 0 while held or acquiring)
    if (k_ < bias_hold_) {
        kvec(3) = 0.0; // bias held after an outage re-initialisation
    }
    Vec4 dx = kvec * r;
    // start-up bias estimate: S- = dx-/dx S + dx-/db S_b, by central differences of the prediction
    Vec4 ls_Sm = ls_S_;
    if (ls_active_) {
        const Vec3 x3 = x_.head<3>();
        const Eigen::Matrix3d F = jacobian_x(x3, a_mean);
        const double hb = 1e-5; // a_mean = mean - b
        const Vec3 Gb = (predict3(x3, a_mean - hb) - predict3(x3, a_mean + hb)) / (2.0 * hb);
        ls_Sm.head<3>() = F * ls_S_.head<3>() + Gb * ls_S_(3);
    }
    if (k_ < acq_kf_) {
        // Kalman acquisition. Jacobians by central differences of the prediction itself (not the
        // core's closed forms): F = d x-/d x, G = d x-/d w for an input noise w added to the mean
        // acceleration over the step (both accelerometers), Gk = G / 2 = d x-/d a_k (the sprung
        // noise of this sample is also in the measurement: cross-covariance S = -sn^2 Gk)
        const Vec3 x3 = x_.head<3>();
        const Eigen::Matrix3d F = jacobian_x(x3, a_mean);
        const double hw = 1e-5;
        const Vec3 G = (predict3(x3, a_mean + hw) - predict3(x3, a_mean - hw)) / (2.0 * hw);
        const double sn2 = double(MROBS_ACQ_NOISE_MPS2) * double(MROBS_ACQ_NOISE_MPS2);
        Eigen::Matrix3d Pm = F * P_ * F.transpose() + 2.0 * sn2 * G * G.transpose();
        Pm(2, 2) += zb_ * zb_ * Ts_;
        if (as_ok) {
            const Eigen::RowVector3d H = C.head<3>();
            const Vec3 S = -sn2 * 0.5 * G;
            const Vec3 pxy = Pm * H.transpose() + S;
            const double pyy = H * Pm * H.transpose() + 2.0 * H.dot(S) + sn2;
            const Vec3 Kk = pxy / pyy;
            Pm -= Kk * pxy.transpose();
            kvec.head<3>() = Kk;
        } else {
            kvec.head<3>().setZero();
        }
        kvec(3) = 0.0;
        dx = kvec * r;
        // the core's guard rails: variances in [1e-24, 100 P0], |P_ij| <= sqrt(P_ii P_jj)
        Pm = 0.5 * (Pm + Pm.transpose());
        for (int d = 0; d < 3; ++d) {
            Pm(d, d) = std::clamp(Pm(d, d), 1e-24, 100.0 * P0_(d, d));
        }
        for (int a = 0; a < 3; ++a) {
            for (int c = a + 1; c < 3; ++c) {
                const double lim = Pm(a, a) * Pm(c, c);
                if (Pm(a, c) * Pm(a, c) > lim) {
                    Pm(a, c) = Pm(c, a) = lim / Pm(a, c);
                }
            }
        }
        P_ = Pm;
    }
    ++k_;
    Vec4 xn = xp + dx;
    if (ls_active_) {
        if (as_ok) {
            const double phi = C * ls_Sm; // C has 0 on b
            ls_S_ = ls_Sm - kvec * phi;
            if (!rejected) {
                ls_a_ += phi * r;
                ls_b_ += phi * phi;
                ++ls_clean_;
            }
        } else {
            ls_S_ = ls_Sm;
        }
        if (k_ % ls_block_ == 0) {
            const double a = ls_a_, b = ls_b_;
            ls_sum_ += (Eigen::Matrix<double, 5, 1>() << a, b, a * a, a * b, b * b).finished();
            ls_a_ = ls_b_ = 0.0;
            const long window = ls_block_ * long(MROBS_BIAS_LS_BLOCKS);
            if (k_ >= window) {
                ls_active_ = false;
                if (2 * ls_clean_ >= window && ls_sum_(1) > 0.0) {
                    // d and its cluster-robust variance over the blocks (written from the sums'
                    // definition: sum over blocks of (A_j - d B_j)^2 / (sum B)^2, M / (M - 1))
                    const double M = double(MROBS_BIAS_LS_BLOCKS);
                    const double d = ls_sum_(0) / ls_sum_(1);
                    const double var = (ls_sum_(2) - 2.0 * d * ls_sum_(3) + d * d * ls_sum_(4)) /
                                       (ls_sum_(1) * ls_sum_(1)) * M / (M - 1.0);
                    ls_d_ = d;
                    if (d * d > double(MROBS_BIAS_LS_T) * double(MROBS_BIAS_LS_T) * var) {
                        xn += ls_S_ * d;
                        ls_applied_ = true;
                    }
                }
            }
        }
    }
    x_ = xn.cwiseMax(smin_).cwiseMin(smax_);
    return Output{x_, i_, theta, h, r};
}

} // namespace mrobs_ref
