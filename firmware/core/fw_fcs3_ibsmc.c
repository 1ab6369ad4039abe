/* FCS3 of the paper's Table 2: integral backstepping sliding mode control (IBSMC), the paper's
 * ref. [29], with the discontinuous sign() switching term (firmware_stub/fcs/fcs3_ibsmc.py,
 * line by line; "J(n)" marks the step of the construction, docs/fcs2_fcs3.md). Per channel q:
 *   e1 = q_d - q, chi' = e1                                                      J(1)
 *   e2 = e1' + c1 e1 + lam chi = s                                               J(3)
 *   s' = -e1 - k1 sign(s) - k2 s                                                 J(4)
 *   u  = g^-1 [(1 - c1^2 + lam) e1 + c1 e2 - c1 lam chi + q_d'' - f + k1 sign(s) + k2 s]  J(5)
 * with chi held in [-chi_max, chi_max]. Position -> eq. (80) -> attitude. */
#include <math.h>
#include <string.h>

#include "fw_attitude_reference.h"
#include "fw_fcs_table.h"
#include "fw_params.h"
#include "fw_scalar.h"

typedef struct {
    fw_cascade cascade;
    float dt, jxx, jyy, jzz;
    float c1[6], lam[6], k1[6], k2[6], chi_max[6];
    float chi[6], s[6], u_sw[6];
} fcs3_state;

FW_FCS_FITS(fcs3_state, FCS3_N_PARAMS, FCS3_N_INTERNALS);

/* One channel; e1 = q_d - q, e1d = q_d' - q'. Returns g u (acceleration units). */
static float channel(void *state, int i, float e1, float e1d, float qdd_d, float f)
{
    fcs3_state *st = state;
    float c1 = st->c1[i], lam = st->lam[i], chi = st->chi[i], cm = st->chi_max[i];
    float e2 = e1d + c1 * e1 + lam * chi;                                       /* J(3) */
    float sw = st->k1[i] * fw_sign(e2);                                         /* J(4) */
    float v = ((1.0 - c1 * c1 + lam) * e1 + c1 * e2 - c1 * lam * chi + qdd_d - f + sw
               + st->k2[i] * e2);                                               /* J(5) */
    st->s[i] = e2;
    st->u_sw[i] = sw;
    /* chi' = e1, explicit Euler, with the anti-windup bound. */
    chi += st->dt * e1;                                                         /* J(1) */
    if (chi > cm)
        chi = cm;
    else if (chi < -cm)
        chi = -cm;
    st->chi[i] = chi;
    return v;
}

/* Attitude loop on model (20)-(21): fills out->u_phi, u_theta, u_psi (N m). */
static void attitude(void *state, const fw_estimate *est, float phi_d, float theta_d,
                     float psi_d, float phi_rd, float theta_rd, float psi_rd, float phi_ad,
                     float theta_ad, float psi_ad, fw_wrench *out)
{
    fcs3_state *s = state;
    float jxx = s->jxx, jyy = s->jyy, jzz = s->jzz;
    float pd = est->phi_dot, td = est->theta_dot, sd = est->psi_dot;
    float f[3];
    fw_euler_coupling(jxx, jyy, jzz, est, f); /* (21) */
    out->u_phi = jxx * channel(s, FW_PHI, phi_d - est->phi, phi_rd - pd, phi_ad, f[0]);
    out->u_theta = jyy * channel(s, FW_THETA, theta_d - est->theta, theta_rd - td, theta_ad,
                                 f[1]);
    out->u_psi = jzz * channel(s, FW_PSI, fw_wrap_pi(psi_d - est->psi), psi_rd - sd, psi_ad,
                               f[2]);
}

static void fcs3_reset(void *state)
{
    fcs3_state *s = state;
    int i;
    for (i = 0; i < 6; i++) {
        s->chi[i] = 0.0;
        s->s[i] = 0.0;
        s->u_sw[i] = 0.0;
    }
    fw_angle_ref_reset(&s->cascade.angle_ref);
    s->cascade.phi_d = 0.0;
    s->cascade.theta_d = 0.0;
}

static int fcs3_init(void *state, const fw_airframe *af, float dt, const float *k, char *err,
                     int err_len)
{
    static const int c1[] = FW_CHANNEL_GROUPS(FCS3, c1), lam[] = FW_CHANNEL_GROUPS(FCS3, lam),
                     k1[] = FW_CHANNEL_GROUPS(FCS3, k1), k2[] = FW_CHANNEL_GROUPS(FCS3, k2),
                     chi_max[] = FW_CHANNEL_GROUPS(FCS3, chi_max);
    fcs3_state *s = state;
    int i;
    memset(s, 0, sizeof *s);
    fw_channel_gains(s->c1, k, c1);
    fw_channel_gains(s->lam, k, lam);
    fw_channel_gains(s->k1, k, k1);
    fw_channel_gains(s->k2, k, k2);
    fw_channel_gains(s->chi_max, k, chi_max);
    for (i = 0; i < 6; i++) {
        const char ch[] = {(char)('0' + i), ')', '\0'};
        if (s->c1[i] <= 0.0 || s->lam[i] < 0.0 || s->k1[i] < 0.0 || s->k2[i] < 0.0)
            return fw_fail(err, err_len, "fcs3", "need c1 > 0 and lam, k1, k2 >= 0 (channel ",
                           ch, NULL);
    }
    s->dt = dt;
    s->jxx = af->jxx;
    s->jyy = af->jyy;
    s->jzz = af->jzz;
    fw_cascade_init(&s->cascade, af, dt, k[FCS3_tilt_max_deg], k[FCS3_w_min], k[FCS3_td_omega],
                    channel, attitude);
    fcs3_reset(s);
    return 0;
}

/* Errors reference - measured, as the backstepping steps are written. */
static void fcs3_update(void *state, const fw_estimate *est, const fw_setpoint *sp,
                        fw_wrench *out)
{
    fcs3_state *s = state;
    fw_cascade_update(&s->cascade, s, est, sp, out, -1.0);
}

static void fcs3_internal_values(const void *state, float *out)
{
    const fcs3_state *s = state;
    out[FCS3_INT_s_x] = s->s[FW_X];
    out[FCS3_INT_s_y] = s->s[FW_Y];
    out[FCS3_INT_s_z] = s->s[FW_Z];
    out[FCS3_INT_s_phi] = s->s[FW_PHI];
    out[FCS3_INT_s_theta] = s->s[FW_THETA];
    out[FCS3_INT_s_psi] = s->s[FW_PSI];
    out[FCS3_INT_chi_x] = s->chi[FW_X];
    out[FCS3_INT_chi_y] = s->chi[FW_Y];
    out[FCS3_INT_chi_z] = s->chi[FW_Z];
    out[FCS3_INT_chi_phi] = s->chi[FW_PHI];
    out[FCS3_INT_chi_theta] = s->chi[FW_THETA];
    out[FCS3_INT_chi_psi] = s->chi[FW_PSI];
    out[FCS3_INT_phi_d] = s->cascade.phi_d;
    out[FCS3_INT_theta_d] = s->cascade.theta_d;
}

const fw_fcs fw_fcs3 = {
    "fcs3",
    FCS3_N_PARAMS, fw_fcs3_param_names,
    FCS3_N_SETS, fw_fcs3_set_names, fw_fcs3_set_values, FCS3_DEFAULT_SET,
    FCS3_N_INTERNALS, fw_fcs3_internal_names,
    fcs3_init, fcs3_reset, fcs3_update, fw_fcs_ignore_allocation, fcs3_internal_values,
};
