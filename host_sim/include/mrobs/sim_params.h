/* Loading host_sim plant parameters.
 *
 * 1. `key = value` files (mrobs-sim --params): one assignment a line, `#` starts a comment,
 *    keys as printed by mrobs_params_write (e.g. `vehicle.m_s_kg = 400`, `damper.model =
 *    spencer`). Strict: unknown or repeated keys, non-finite or malformed numbers are errors
 *    naming FILE:LINE. Keys not given keep their previous value (defaults or an earlier file).
 *    `sensor.<ch>.noise_density_mps2_per_rtHz` sets noise_rms = density * sqrt(1 / (2 dt)).
 * 2. gains/<name>/design.json (--design): objects "damper" (c0a_Ns_per_m, c0b_Ns_per_mA,
 *    k0_N_per_m, alpha_a_N_per_m, alpha_b_N_per_mA, A, beta_per_m_n, gamma_per_m_n, n, eta_per_s)
 *    and "vehicle" (m_s_kg, m_u_kg, k_s_N_per_m, k_t_N_per_m; optional c_t_Ns_per_m). Every key
 *    listed is required; other keys are ignored (the file belongs to the synthesis tool).
 * 3. gains/fit/damper_fit.json (--spencer-fit): object "spencer" -> "params" with c0a_Ns_per_m,
 *    c0b_Ns_per_mA, k0_N_per_m, c1a_Ns_per_m, c1b_Ns_per_mA, k1_N_per_m, x0_m, alpha_a_N_per_m,
 *    alpha_b_N_per_mA, A, beta_per_m_n, gamma_per_m_n, n (SI, z in m, current in A); required.
 *    A set fitted against a command voltage (keys c0b_Ns_per_mV, c1b_Ns_per_mV, alpha_b_N_per_mV)
 *    is accepted and read as per ampere. Other keys (f0_N, eta_per_s, stderr, ...) are ignored:
 *    the force offset is static and the driver lag is damper.eta_per_s.
 * All loaders return 0, or -1 with a one-line err naming the file and the line or field; on error
 * *p may be partly updated (callers exit). The caller validates the final set
 * (mrobs_plant_params_validate). */
#ifndef MROBS_HOST_SIM_PARAMS_H
#define MROBS_HOST_SIM_PARAMS_H

#include <stdio.h>

#include "mrobs/plant.h"

#ifdef __cplusplus
extern "C" {
#endif

int mrobs_params_load_kv(const char *path, mrobs_plant_params_t *p, mrobs_err_t *err);
int mrobs_params_load_design_json(const char *path, mrobs_plant_params_t *p, mrobs_err_t *err);
int mrobs_params_load_spencer_json(const char *path, mrobs_plant_params_t *p, mrobs_err_t *err);
/* Write every key in `key = value` form (%.17g: reloading gives identical doubles). */
void mrobs_params_write(FILE *f, const mrobs_plant_params_t *p);

#ifdef __cplusplus
}
#endif

#endif
