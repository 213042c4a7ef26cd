/* Test gain tables: parameters of the notes' reference quarter car and per-vertex Kalman gains.
 * The gains come from the linearisation of the step in gain_table.h (not from tools/synth), so
 * the unit tests do not depend on the synthesis being right. */
#include "test_table.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "mrobs/observer.h"

void test_table_seal(mrobs_gain_table_t *t)
{
    t->crc32 = mrobs_crc32(t, (uint32_t)offsetof(mrobs_gain_table_t, crc32));
}

#define N 4

static void matmul(int n, const double A[N][N], const double B[N][N], double C[N][N])
{
    int r, c, k;
    for (r = 0; r < n; ++r) {
        for (c = 0; c < n; ++c) {
            double acc = 0.0;
            for (k = 0; k < n; ++k) {
                acc += A[r][k] * B[k][c];
            }
            C[r][c] = acc;
        }
    }
}

/* Gauss-Jordan inverse with partial pivoting (W = I + G H is well conditioned here). */
static void matinv(int n, const double W[N][N], double X[N][N])
{
    double M[N][2 * N];
    int r, c, k;
    for (r = 0; r < n; ++r) {
        for (c = 0; c < n; ++c) {
            M[r][c] = W[r][c];
            M[r][n + c] = (r == c) ? 1.0 : 0.0;
        }
    }
    for (k = 0; k < n; ++k) {
        int piv = k;
        double d;
        for (r = k + 1; r < n; ++r) {
            if (fabs(M[r][k]) > fabs(M[piv][k])) {
                piv = r;
            }
        }
        for (c = 0; c < 2 * n; ++c) {
            const double tmp = M[k][c];
            M[k][c] = M[piv][c];
            M[piv][c] = tmp;
        }
        d = M[k][k];
        for (c = 0; c < 2 * n; ++c) {
            M[k][c] /= d;
        }
        for (r = 0; r < n; ++r) {
            if (r != k) {
                const double f = M[r][k];
                for (c = 0; c < 2 * n; ++c) {
                    M[r][c] -= f * M[k][c];
                }
            }
        }
    }
    for (r = 0; r < n; ++r) {
        for (c = 0; c < n; ++c) {
            X[r][c] = M[r][n + c];
        }
    }
}

/* Steady-state gain of x+ = F x + w (cov diag Q), y = H x + v (var R), filter form
 * K = P H' / (H P H' + R), P the a-priori covariance: the DARE P = F P F' - F P H'(H P H' + R)^-1
 * H P F' + Q solved with the structure-preserving doubling algorithm (Chu, Fan & Lin 2005) on
 * its dual A = F', B = H': quadratic convergence, so it is cheap even in soft double on the M4. */
static void kalman_gain(int n, const double F[N][N], const double H[N], const double Q[N],
                        double R, double K[N])
{
    double A[N][N], G[N][N], X[N][N], W[N][N], Wi[N][N], T1[N][N], T2[N][N], At[N][N];
    double PH[N];
    double S = R;
    int it, r, c;
    memset(A, 0, sizeof A);
    memset(G, 0, sizeof G);
    memset(X, 0, sizeof X);
    for (r = 0; r < n; ++r) {
        for (c = 0; c < n; ++c) {
            A[r][c] = F[c][r];
            G[r][c] = H[r] * H[c] / R;
        }
        X[r][r] = Q[r];
    }
    for (it = 0; it < 60; ++it) {
        double dmax = 0.0;
        matmul(n, (const double(*)[N])G, (const double(*)[N])X, W);
        for (r = 0; r < n; ++r) {
            W[r][r] += 1.0;
        }
        matinv(n, (const double(*)[N])W, Wi);
        for (r = 0; r < n; ++r) {
            for (c = 0; c < n; ++c) {
                At[r][c] = A[c][r];
            }
        }
        /* X += A' X W^-1 A */
        matmul(n, (const double(*)[N])X, (const double(*)[N])Wi, T1);
        matmul(n, (const double(*)[N])At, (const double(*)[N])T1, T2);
        matmul(n, (const double(*)[N])T2, (const double(*)[N])A, T1);
        for (r = 0; r < n; ++r) {
            for (c = 0; c < n; ++c) {
                const double d = fabs(T1[r][c]) / (fabs(X[r][c]) + 1e-300);
                dmax = d > dmax ? d : dmax;
                X[r][c] += T1[r][c];
            }
        }
        /* G += A W^-1 G A' */
        matmul(n, (const double(*)[N])Wi, (const double(*)[N])G, T1);
        matmul(n, (const double(*)[N])A, (const double(*)[N])T1, T2);
        matmul(n, (const double(*)[N])T2, (const double(*)[N])At, T1);
        for (r = 0; r < n; ++r) {
            for (c = 0; c < n; ++c) {
                G[r][c] += T1[r][c];
            }
        }
        /* A = A W^-1 A */
        matmul(n, (const double(*)[N])Wi, (const double(*)[N])A, T1);
        matmul(n, (const double(*)[N])A, (const double(*)[N])T1, T2);
        memcpy(A, T2, sizeof A);
        if (dmax < 1e-15) {
            break;
        }
    }
    for (r = 0; r < n; ++r) {
        PH[r] = 0.0;
        for (c = 0; c < n; ++c) {
            PH[r] += X[r][c] * H[c];
        }
        S += H[r] * PH[r];
    }
    for (r = 0; r < n; ++r) {
        K[r] = PH[r] / S;
    }
}

void test_table_make(mrobs_gain_table_t *t, uint32_t n_states)
{
    const double Ts = 1e-3;
    const double sigma = 0.02; /* m/s^2 RMS per accelerometer */
    int j, s;
    memset(t, 0, sizeof *t);
    t->schema_version = MROBS_GAIN_SCHEMA_VERSION;
    t->form = MROBS_FORM_DMVT_BLENDED;
    t->n_states = n_states;
    t->n_vertices = MROBS_N_VERTICES;
    t->invalid_after_samples = 50u;
    t->sprung_fill_max_samples = 50u; /* schema-2 behaviour; test_core sets its own to test the split */
    t->Ts_s = (float)Ts;
    t->m_s_kg = 400.0f;
    t->k_s_N_per_m = 30000.0f;
    t->c0a_Ns_per_m = 1000.0f;
    t->c0b_Ns_per_mA = 1500.0f;
    t->k0_N_per_m = 500.0f;
    t->alpha_a_N_per_m = 200.0f;
    t->alpha_b_N_per_mA = 700.0f;
    t->A = 150.0f;
    t->beta_per_m2 = 75.0f;
    t->gamma_per_m2 = 75.0f;
    t->current_lag = (float)(1.0 - exp(-100.0 * Ts));
    t->current_max_A = 1.0f;
    t->accel_limit_mps2 = 100.0f;
    /* z_ult = sqrt(A / (gamma + beta)) = 1; bounds 1.2 z_ult, |v| <= 2 m/s */
    t->state_min[MROBS_X_X1] = -0.15f;
    t->state_max[MROBS_X_X1] = 0.15f;
    t->state_min[MROBS_X_V] = -2.0f;
    t->state_max[MROBS_X_V] = 2.0f;
    t->state_min[MROBS_X_Z] = -1.2f;
    t->state_max[MROBS_X_Z] = 1.2f;
    if (n_states == 4u) {
        t->state_min[MROBS_X_B] = -2.0f;
        t->state_max[MROBS_X_B] = 2.0f;
    }
    t->premise_min[MROBS_P_CURRENT] = 0.0f;
    t->premise_max[MROBS_P_CURRENT] = 1.0f;
    /* J1 in [A - (gamma + beta) z_max^2, A + (gamma - beta) z_max^2] */
    t->premise_min[MROBS_P_J1] = 150.0f - 150.0f * 1.44f;
    t->premise_max[MROBS_P_J1] = 150.0f;
    /* J2 in [-2 (gamma + beta) v_max z_max, 0] */
    t->premise_min[MROBS_P_J2] = -2.0f * 150.0f * 2.0f * 1.2f;
    t->premise_max[MROBS_P_J2] = 0.0f;

    for (j = 0; j < (int)MROBS_N_VERTICES; ++j) {
        const int n = (int)n_states;
        const double i = (j & 1) ? t->premise_max[0] : t->premise_min[0];
        const double J1 = (j & 2) ? t->premise_max[1] : t->premise_min[1];
        /* J2's upper bound 0 leaves the vertex undetectable: design at 5 % of |J2_min| */
        const double J2 = (j & 4) ? -0.05 * fabs((double)t->premise_min[2]) : t->premise_min[2];
        double F[N][N];
        double H[N];
        double Q[N];
        double K[N];
        memset(F, 0, sizeof F);
        memset(H, 0, sizeof H);
        /* Jacobian of step 2 (x1, v, z, b) */
        F[0][0] = 1.0;
        F[0][1] = Ts;
        F[1][1] = 1.0;
        F[2][1] = Ts * J1;
        F[2][2] = 1.0 / (1.0 - Ts * J2);
        if (n == 4) {
            F[0][3] = -Ts * Ts / 2.0;
            F[1][3] = -Ts;
            F[2][3] = -Ts * Ts * J1 / 2.0;
            F[3][3] = 1.0;
        }
        H[0] = -(30000.0 + 500.0) / 400.0;
        H[1] = -(1000.0 + 1500.0 * i) / 400.0;
        H[2] = -(200.0 + 700.0 * i) / 400.0;
        Q[0] = pow(Ts * Ts / 2.0 * sigma * 1.4142, 2.0);
        Q[1] = pow(Ts * sigma * 1.4142, 2.0);
        Q[2] = pow(1e-3, 2.0);
        Q[3] = pow(1e-5, 2.0);
        kalman_gain(n, (const double(*)[N])F, H, Q, sigma * sigma, K);
        for (s = 0; s < n; ++s) {
            t->gain[j][s] = (float)K[s];
        }
    }
    test_table_seal(t);
}
