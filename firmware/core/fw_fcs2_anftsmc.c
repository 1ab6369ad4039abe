/* FCS2 of the paper's Table 2: adaptive nonsingular fast terminal sliding mode control (ANFTSMC),
 * the paper's ref. [53], for the position and the attitude loops
 * (firmware_stub/fcs/fcs2_anftsmc.py, line by line; "L(n)" are that paper's equations as the
 * Python reads them, docs/fcs2_fcs3.md). Per channel q with e = q - q_d:
 *   sigma = e + b1 [e]^alpha + b2 [e']^beta                                     L(26), L(56)
 *   u_eq  = q_d'' - f - (1/(beta b2)) [e']^(2-beta) (1 + alpha b1 |e|^(alpha-1))   L(28)
 *   u_sw  = -c sigma - K sw(sigma),  K = a0^ + a1^ |e| + a2^ |e'| + h            L(29)
 * with the adaptive laws L(44)-(46), L(60)-(62) stopped inside |sigma| < sigma_dz and held in
 * [0, a_max]; sw = sign, or sat(sigma/bl) with bl > 0. Position -> eq. (80) -> attitude. */
#include <math.h>
#include <string.h>

#include "fw_attitude_reference.h"
#include "fw_fcs_table.h"
#include "fw_params.h"
#include "fw_scalar.h"

typedef struct {
    fw_cascade cascade;
    float dt, jxx, jyy, jzz;
    float b1[6], b2[6], c[6], alpha[6], beta[6], h[6], mu0[6], mu1[6], mu2[6], a_max[6];
    float sigma_dz[6], bl[6];
    float a0[6], a1[6], a2[6], sigma[6], K[6];
} fcs2_state;

FW_FCS_FITS(fcs2_state, FCS2_N_PARAMS, FCS2_N_INTERNALS);

/* sign(x) if bl <= 0, else the boundary-layer saturation sat(x / bl). */
static float switching(float x, float bl)
{
    float y;
    if (bl <= 0.0)
        return fw_sign(x);
    y = x / bl;
    if (y > 1.0)
        return 1.0;
    if (y < -1.0)
        return -1.0;
    return y;
}

/* One channel: returns u_eq + u_sw (acceleration units) and steps the gains. */
static float channel(void *state, int i, float e, float ed, float qdd_d, float f)
{
    fcs2_state *s = state;
    float b1 = s->b1[i], b2 = s->b2[i], al = s->alpha[i], be = s->beta[i];
    float ae = fabsf(e), aed = fabsf(ed);
    float sg = e + b1 * fw_spow(e, al) + b2 * fw_spow(ed, be);                   /* L(26)/(56) */
    float k = s->a0[i] + s->a1[i] * ae + s->a2[i] * aed + s->h[i];               /* L(29) */
    float u_eq = (qdd_d - f - (1.0 / (be * b2)) * fw_spow(ed, 2.0 - be)
                  * (1.0 + al * b1 * powf(ae, al - 1.0)));                     /* L(28) */
    float u_sw = -s->c[i] * sg - k * switching(sg, s->bl[i]);                    /* L(29) */
    float abs_s = fabsf(sg);
    s->sigma[i] = sg;
    s->K[i] = k;
    /* Adaptive laws, explicit Euler (L(44)-(46), L(60)-(62)), dead zone and bound. */
    if (abs_s > s->sigma_dz[i]) {
        float edb1 = powf(aed, be - 1.0);
        float dt = s->dt;
        float amax = s->a_max[i];
        float a = s->a0[i] + dt * s->mu0[i] * abs_s * edb1;
        s->a0[i] = a > amax ? amax : a;
        a = s->a1[i] + dt * s->mu1[i] * abs_s * ae * edb1;
        s->a1[i] = a > amax ? amax : a;
        a = s->a2[i] + dt * s->mu2[i] * abs_s * aed * edb1;
        s->a2[i] = a > amax ? amax : a;
    }
    return u_eq + u_sw;
}

/* Attitude loop on model (20)-(21): fills out->u_phi, u_theta, u_psi (N m); g^-1 = J. */
static void attitude(void *state, const fw_estimate *est, float phi_d, float theta_d,
                     float psi_d, float phi_rd, float theta_rd, float psi_rd, float phi_ad,
                     float theta_ad, float psi_ad, fw_wrench *out)
{
    fcs2_state *s = state;
    float jxx = s->jxx, jyy = s->jyy, jzz = s->jzz;
    float pd = est->phi_dot, td = est->theta_dot, sd = est->psi_dot;
    float f[3];
    fw_euler_coupling(jxx, jyy, jzz, est, f); /* (21) */
    out->u_phi = jxx * channel(s, FW_PHI, est->phi - phi_d, pd - phi_rd, phi_ad, f[0]);
    out->u_theta = jyy * channel(s, FW_THETA, est->theta - theta_d, td - theta_rd, theta_ad,
                                 f[1]);
    out->u_psi = jzz * channel(s, FW_PSI, fw_wrap_pi(est->psi - psi_d), sd - psi_rd, psi_ad,
                               f[2]);
}

static void fcs2_reset(void *state)
{
    fcs2_state *s = state;
    int i;
    for (i = 0; i < 6; i++) {
        s->a0[i] = 0.0;
        s->a1[i] = 0.0;
        s->a2[i] = 0.0;
        s->sigma[i] = 0.0;
        s->K[i] = s->h[i];
    }
    fw_angle_ref_reset(&s->cascade.angle_ref);
    s->cascade.phi_d = 0.0;
    s->cascade.theta_d = 0.0;
}

static int fcs2_init(void *state, const fw_airframe *af, float dt, const float *k, char *err,
                     int err_len)
{
    static const int b1[] = FW_CHANNEL_GROUPS(FCS2, b1), b2[] = FW_CHANNEL_GROUPS(FCS2, b2),
                     c[] = FW_CHANNEL_GROUPS(FCS2, c), alpha[] = FW_CHANNEL_GROUPS(FCS2, alpha),
                     beta[] = FW_CHANNEL_GROUPS(FCS2, beta), h[] = FW_CHANNEL_GROUPS(FCS2, h),
                     mu0[] = FW_CHANNEL_GROUPS(FCS2, mu0), mu1[] = FW_CHANNEL_GROUPS(FCS2, mu1),
                     mu2[] = FW_CHANNEL_GROUPS(FCS2, mu2),
                     a_max[] = FW_CHANNEL_GROUPS(FCS2, a_max),
                     sigma_dz[] = FW_CHANNEL_GROUPS(FCS2, sigma_dz),
                     bl[] = FW_CHANNEL_GROUPS(FCS2, bl);
    fcs2_state *s = state;
    int i;
    memset(s, 0, sizeof *s);
    fw_channel_gains(s->b1, k, b1);
    fw_channel_gains(s->b2, k, b2);
    fw_channel_gains(s->c, k, c);
    fw_channel_gains(s->alpha, k, alpha);
    fw_channel_gains(s->beta, k, beta);
    fw_channel_gains(s->h, k, h);
    fw_channel_gains(s->mu0, k, mu0);
    fw_channel_gains(s->mu1, k, mu1);
    fw_channel_gains(s->mu2, k, mu2);
    fw_channel_gains(s->a_max, k, a_max);
    fw_channel_gains(s->sigma_dz, k, sigma_dz);
    fw_channel_gains(s->bl, k, bl);
    for (i = 0; i < 6; i++) {
        const char ch[] = {(char)('0' + i), ')', '\0'};
        if (!(1.0 < s->beta[i] && s->beta[i] < 2.0 && s->alpha[i] > s->beta[i]))
            return fw_fail(err, err_len, "fcs2",
                           "need 1 < beta < 2 and alpha > beta (channel ", ch, NULL);
        if (s->b2[i] <= 0.0 || s->c[i] < 0.0)
            return fw_fail(err, err_len, "fcs2", "b2 must be > 0 and c >= 0 (channel ", ch,
                           NULL);
    }
    s->dt = dt;
    s->jxx = af->jxx;
    s->jyy = af->jyy;
    s->jzz = af->jzz;
    fw_cascade_init(&s->cascade, af, dt, k[FCS2_tilt_max_deg], k[FCS2_w_min], k[FCS2_td_omega],
                    channel, attitude);
    fcs2_reset(s);
    return 0;
}

/* Position loop: virtual accelerations (NED), model (11) with f = 0; errors measured - reference. */
static void fcs2_update(void *state, const fw_estimate *est, const fw_setpoint *sp,
                        fw_wrench *out)
{
    fcs2_state *s = state;
    fw_cascade_update(&s->cascade, s, est, sp, out, 1.0);
}

static void fcs2_internal_values(const void *state, float *out)
{
    const fcs2_state *s = state;
    out[FCS2_INT_sigma_x] = s->sigma[FW_X];
    out[FCS2_INT_sigma_y] = s->sigma[FW_Y];
    out[FCS2_INT_sigma_z] = s->sigma[FW_Z];
    out[FCS2_INT_sigma_phi] = s->sigma[FW_PHI];
    out[FCS2_INT_sigma_theta] = s->sigma[FW_THETA];
    out[FCS2_INT_sigma_psi] = s->sigma[FW_PSI];
    out[FCS2_INT_K_x] = s->K[FW_X];
    out[FCS2_INT_K_y] = s->K[FW_Y];
    out[FCS2_INT_K_z] = s->K[FW_Z];
    out[FCS2_INT_K_phi] = s->K[FW_PHI];
    out[FCS2_INT_K_theta] = s->K[FW_THETA];
    out[FCS2_INT_K_psi] = s->K[FW_PSI];
    out[FCS2_INT_phi_d] = s->cascade.phi_d;
    out[FCS2_INT_theta_d] = s->cascade.theta_d;
}

const fw_fcs fw_fcs2 = {
    "fcs2",
    FCS2_N_PARAMS, fw_fcs2_param_names,
    FCS2_N_SETS, fw_fcs2_set_names, fw_fcs2_set_values, FCS2_DEFAULT_SET,
    FCS2_N_INTERNALS, fw_fcs2_internal_names,
    fcs2_init, fcs2_reset, fcs2_update, fw_fcs_ignore_allocation, fcs2_internal_values,
};
