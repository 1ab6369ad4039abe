/* FCS4's own blocks (firmware_stub/fcs/fcs4.py), declared for the controller and for the tests
 * that hold each to its Python twin: the sampled flow of the reaching law (37), the attitude
 * loop CNTSMC + FTO (§3.1.2-3.1.3) and one BSITSMC position axis (§3.2.2). Parameters are the
 * controller's vector, indexed by the generated FCS4_* names. */
#ifndef FW_FCS4_H
#define FW_FCS4_H

#include "fw_core.h"
#include "fw_differentiators.h"
#include "fw_observers.h"

/* s after dt along (37), s' = -lam [s]^xi - mu [s]^eps, by Strang splitting of the exact flows
 * of its two terms: second-order accurate, never changes the sign of s nor grows |s|. */
float fw_reaching_flow(float s, float lam, float xi, float mu, float eps, float dt);

/* (a_11, a_21, a_12, a_22) of (28) from alpha_bar (Remark 13, ERRATA 3); NULL, or the reason. */
const char *fw_surface_exponents(float ab, float out[4]);

/* §3.1.2-3.1.3, three axes: FTO (22), surface (28), law (33), reaching law (32). The caller
 * fills ref = [eta_d(3), eta_d'(3), eta_d''(3)] and tau_max, then calls update; torques in u. */
typedef struct {
    float dt, jxx, jyy, jzz;
    float inv_g[3], gain[3], k1[3], k2[3];
    float a11, a21, a12, a22, lam, mu, xi, eps, ur_max;
    int ddot_source, reach_disc;
    fw_fto fto[3];
    float ref[9], tau_max[3];
    float u[3], ur[3], s[3], dhat[3], rate_prev[3];
    float f[3]; /* f_eta (21) at t_k, for the model input f + g u */
    int started;
} fw_cntsmc;

/* NULL on success, else the reason. */
const char *fw_cntsmc_init(fw_cntsmc *a, const fw_airframe *af, float dt, const float *params);
void fw_cntsmc_reset(fw_cntsmc *a);
/* model_in: f_eta + g_eta u over the interval that ends now, one per axis. */
void fw_cntsmc_update(fw_cntsmc *a, const fw_estimate *est, const float model_in[3]);

/* §3.2.2, one position axis: (54), (61), (64), (67)-(69), (72), (77) with ERRATA 8-9. */
typedef struct {
    float dt, k1, k2, alpha, xi1, xi2, lam1, lam2, int_max, tsm_delta;
    int dphi1_source, s2dot_exact;
    fw_smbf smbf;
    float ie, w1, w2; /* integrals of (54), (64), (72) */
    float s1, s2, phi1, e1;
} fw_bsitsmc;

const char *fw_bsitsmc_init(fw_bsitsmc *x, float dt, float k1, float k2, const float *params);
void fw_bsitsmc_reset(fw_bsitsmc *x);
/* e = P - P_d, ev = v^ - v_d, acc_d = P_d'', dhat = FXESO Gamma_3: returns F^d of (77) (m/s^2,
 * NED, including g on z). */
float fw_bsitsmc_update(fw_bsitsmc *x, float e, float ev, float acc_d, float dhat);

#endif
