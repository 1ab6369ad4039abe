/* FCS4: the paper's TSMBAADC flight control system (Table 2), firmware_stub/fcs/fcs4.py line by
 * line. Attitude (§3.1): REDBTD (19) supplies phi_d, theta_d and their first two derivatives;
 * the FTO (22) estimates the lumped disturbance; the CNTSMC surface (28) and law (33) with the
 * reaching law (32) integrated so the torque is continuous. Position (§3.2): one FXESO (48)-(49)
 * per axis estimates velocity and disturbance from position only; the BSITSMC law (53)-(77)
 * with the SMBF (68); thrust and desired roll/pitch by (80). The model is the paper's
 * (10)-(11) in NED as printed. Every discretisation switch of the Python is ported; a value
 * outside the ones it documents is refused at init. The settling bounds are host-side theory
 * and stay in Python. */
#include "fw_fcs4.h"

#include <math.h>
#include <string.h>

#include "fw_attitude_reference.h"
#include "fw_fcs_table.h"
#include "fw_params.h"
#include "fw_scalar.h"

/* firmware_stub's defaults for the observers' firmware guards */
#define FTO_BOUND 1.0e3      /* |Gamma_1|, |Gamma_2| (rad/s^2, rad/s^3) */
#define FXESO_INNOV_MAX 2.0  /* m: innovation gate */
#define FXESO_V_MAX 50.0     /* m/s */
#define FXESO_D_MAX 50.0     /* m/s^2 */

/* ---------------------------------------------------------------- reaching law (37) */

/* |s| after h along s' = -lam [s]^xi alone: |s|^(1-xi) grows by (xi-1) lam h. */
static float flow_lam(float a, float lam, float xi, float h)
{
    if (a == 0.0)
        return 0.0;
    return powf(powf(a, 1.0 - xi) + (xi - 1.0) * lam * h, -1.0 / (xi - 1.0));
}

/* |s| after h along s' = -mu [s]^eps alone: |s|^(1-eps) falls by (1-eps) mu h, floor 0. */
static float flow_mu(float a, float mu, float eps, float h)
{
    float r = a > 0.0 ? powf(a, 1.0 - eps) - (1.0 - eps) * mu * h : 0.0;
    if (r <= 0.0)
        return 0.0;
    return powf(r, 1.0 / (1.0 - eps));
}

/* mu for dt/2, lam for dt, mu for dt/2 */
float fw_reaching_flow(float s, float lam, float xi, float mu, float eps, float dt)
{
    float a = fabsf(s);
    a = flow_mu(a, mu, eps, 0.5 * dt);
    a = flow_lam(a, lam, xi, dt);
    a = flow_mu(a, mu, eps, 0.5 * dt);
    return fw_sign(s) * a;
}

/* Remark 13 with n = 2 (ERRATA 3), k = n - j: alpha_{1,n-k} = ab/(k(1-ab)+1),
 * alpha_{2,n-k} = (2-ab)/(k(ab-1)+1); on e (k = 1) and on e' (k = 0). */
const char *fw_surface_exponents(float ab, float out[4])
{
    if (!(0.0 < ab && ab < 1.0))
        return "alpha_bar must lie in (0, 1)";
    out[0] = ab / ((1.0 - ab) + 1.0);
    out[1] = (2.0 - ab) / ((ab - 1.0) + 1.0);
    out[2] = ab;
    out[3] = 2.0 - ab;
    return 0;
}

/* ---------------------------------------------------------------- attitude: CNTSMC + FTO */

const char *fw_cntsmc_init(fw_cntsmc *a, const fw_airframe *af, float dt, const float *p)
{
    float ex[4];
    const char *why;
    int i;
    memset(a, 0, sizeof *a);
    a->dt = dt;
    a->jxx = af->jxx;
    a->jyy = af->jyy;
    a->jzz = af->jzz;
    a->inv_g[0] = af->jxx; /* g_eta^-1, (21) */
    a->inv_g[1] = af->jyy;
    a->inv_g[2] = af->jzz;
    a->gain[0] = 1.0 / af->jxx; /* g_eta, (21) */
    a->gain[1] = 1.0 / af->jyy;
    a->gain[2] = 1.0 / af->jzz;
    a->k1[0] = p[FCS4_k1_phi];
    a->k1[1] = p[FCS4_k1_theta];
    a->k1[2] = p[FCS4_k1_psi];
    a->k2[0] = p[FCS4_k2_phi];
    a->k2[1] = p[FCS4_k2_theta];
    a->k2[2] = p[FCS4_k2_psi];
    if ((why = fw_surface_exponents(p[FCS4_alpha_bar], ex)) != 0)
        return why;
    a->a11 = ex[0];
    a->a21 = ex[1];
    a->a12 = ex[2];
    a->a22 = ex[3];
    a->lam = p[FCS4_lambda_eta];
    a->mu = p[FCS4_mu_eta];
    a->xi = p[FCS4_xi];
    a->eps = p[FCS4_eps];
    if (!(a->xi > 1.0 && 0.0 < a->eps && a->eps < 1.0))
        return "reaching law needs xi > 1 and 0 < eps < 1 (Lemma 4)";
    a->ddot_source = (int)p[FCS4_eta_ddot_source];
    a->reach_disc = (int)p[FCS4_reach_disc];
    a->ur_max = p[FCS4_ur_max];
    for (i = 0; i < 3; i++) {
        why = fw_fto_init(&a->fto[i], dt, p[FCS4_rho1_eta], p[FCS4_rho2_eta], p[FCS4_rho3_eta],
                          p[FCS4_l_eta], FTO_BOUND, p[FCS4_fto_disc] == 1.0);
        if (why)
            return why;
        a->tau_max[i] = 1.0e9;
    }
    fw_cntsmc_reset(a);
    return 0;
}

void fw_cntsmc_reset(fw_cntsmc *a)
{
    int i;
    for (i = 0; i < 3; i++) {
        fw_fto_reset(&a->fto[i]);
        a->u[i] = 0.0;
        a->ur[i] = 0.0;
        a->s[i] = 0.0;
        a->dhat[i] = 0.0;
        a->rate_prev[i] = 0.0;
        a->f[i] = 0.0;
    }
    a->started = 0;
}

void fw_cntsmc_update(fw_cntsmc *a, const fw_estimate *est, const float model_in[3])
{
    float dt = a->dt;
    float pd = est->phi_dot, td = est->theta_dot, sd = est->psi_dot;
    const float ang[3] = {est->phi, est->theta, est->psi};
    const float rates[3] = {pd, td, sd};
    float *ref = a->ref;
    int i;
    fw_euler_coupling(a->jxx, a->jyy, a->jzz, est, a->f); /* (21): f_eta, nominal inertia */
    for (i = 0; i < 3; i++) {
        float rate = rates[i], f = a->f[i];
        fw_fto *fto = &a->fto[i];
        float dh, e1, e2, sig, ur, s, ur_next, ur_used, u, lim;
        /* (22): the step to t_k with the input of the interval just ended, innovation with the
         * newest rate; d^ = Gamma_1(t_k) (ERRATA 4). */
        dh = fw_fto_step(fto, rate, model_in[i]);
        a->dhat[i] = dh;
        /* (26): errors (yaw wrapped). */
        e1 = ang[i] - ref[i];
        if (i == 2)
            e1 = fw_wrap_pi(e1);
        e2 = rate - ref[3 + i];
        /* (28) sum term: k1([e1]^a11 + e1 + [e1]^a21) + k2([e2]^a12 + e2 + [e2]^a22). */
        sig = (a->k1[i] * (fw_spow(e1, a->a11) + e1 + fw_spow(e1, a->a21))
               + a->k2[i] * (fw_spow(e2, a->a12) + e2 + fw_spow(e2, a->a22)));
        ur = a->ur[i];
        /* (28) with ERRATA 1: s = eta'' - eta_d'' + sum; eta'' is not measured (ERRATA 13): */
        if (a->ddot_source == 1) {
            /* backward difference of the rate: the mean eta'' over the last interval. */
            float eta_dd = a->started ? (rate - a->rate_prev[i]) / dt : ref[6 + i] - sig;
            s = eta_dd - ref[6 + i] + sig;
        } else {
            /* the FTO's model, eta'' = Gamma_0' = Lambda_0 + f + g u_k (22), with u_k of (33)
             * substituted: s = u_r + (Lambda_0 - Gamma_1), i.e. (35) with the FTO's own estimate
             * of g d - d^ (formed with the unclamped u_k: a torque limit does not wind u_r up). */
            s = ur + (fto->lam0 - dh);
        }
        a->rate_prev[i] = rate;
        a->s[i] = s;
        /* (32): u_r' = -lambda [s]^xi - mu [s]^eps. */
        if (a->reach_disc == 1)
            /* Sampled flow of (37): the increment that takes s where (37) takes it in dt. */
            ur_next = ur + fw_reaching_flow(s, a->lam, a->xi, a->mu, a->eps, dt) - s;
        else
            /* Forward Euler of (32). */
            ur_next = ur + dt * (-a->lam * fw_spow(s, a->xi) - a->mu * fw_spow(s, a->eps));
        /* The u_r in u_k is the one s_k was formed with (u_r,k for the FTO reading); the
         * backward difference sees u_k only at k+1, so it gets u_r,k+1. */
        ur_used = a->ddot_source != 1 ? ur : ur_next;
        a->ur[i] = fw_clamp(ur_next, -a->ur_max, a->ur_max);
        /* (33) with ERRATA 2: u = g^-1 [-f - sum - d^ + eta_d'' + u_r]. */
        u = a->inv_g[i] * (-f - sig - dh + ref[6 + i] + ur_used);
        lim = a->tau_max[i];
        a->u[i] = fw_clamp(u, -lim, lim);
    }
    a->started = 1;
}

/* ---------------------------------------------------------------- position: BSITSMC */

const char *fw_bsitsmc_init(fw_bsitsmc *x, float dt, float k1, float k2, const float *p)
{
    const char *why;
    memset(x, 0, sizeof *x);
    if (!(k1 > 0.0 && k2 > 0.0 && p[FCS4_alpha] > 0.5))
        return "BSITSMC needs k1, k2 > 0 and alpha > 1/2 (Remark 17)";
    x->dt = dt;
    x->k1 = k1;
    x->k2 = k2;
    x->alpha = p[FCS4_alpha];
    x->xi1 = p[FCS4_xi1];
    x->xi2 = p[FCS4_xi2];
    x->lam1 = p[FCS4_lam1];
    x->lam2 = p[FCS4_lam2];
    x->int_max = p[FCS4_int_max];
    x->dphi1_source = (int)p[FCS4_dphi1_source];
    x->s2dot_exact = p[FCS4_s2dot_exact] == 1.0;
    x->tsm_delta = p[FCS4_tsm_fal_delta];
    if (x->s2dot_exact && !(x->tsm_delta > 0.0))
        return "s2dot_exact = 1 needs tsm_fal_delta > 0 (fal' is unbounded at 0)";
    why = fw_smbf_init(&x->smbf, dt, p[FCS4_smbf_L], p[FCS4_smbf_theta0], p[FCS4_smbf_theta1],
                       p[FCS4_smbf_theta2], p[FCS4_smbf_disc] == 1.0);
    if (why)
        return why;
    fw_bsitsmc_reset(x);
    return 0;
}

void fw_bsitsmc_reset(fw_bsitsmc *x)
{
    fw_smbf_reset(&x->smbf);
    x->ie = x->w1 = x->w2 = 0.0;
    x->s1 = x->s2 = x->phi1 = x->e1 = 0.0;
}

float fw_bsitsmc_update(fw_bsitsmc *x, float e, float ev, float acc_d, float dhat)
{
    float k1 = x->k1, k2 = x->k2, al = x->alpha, dz = x->tsm_delta;
    float ea = fw_fal(e, al, dz); /* [e]^alpha of (54), (61); linear zone only if dz > 0 */
    float s1 = k1 * e + k2 * x->ie;                    /* (54) */
    float s2 = k1 * ev + k2 * ea;                      /* (61): s2 = s1' with v^ */
    float phi1 = -x->xi1 * s1 - x->lam1 * x->w1;       /* (67): virtual control phi_1 = s2^d */
    float dphi1 = fw_smbf_update(&x->smbf, phi1);      /* (68): z1 -> phi_1' */
    float e1, tsm, fd, m = x->int_max, dt = x->dt;
    if (x->dphi1_source == 1)
        /* d/dt of (67) with (64) and (61): phi_1' = -xi1 s1' - lam1 w1' = -xi1 s2 - lam1 s1. */
        dphi1 = -x->xi1 * s2 - x->lam1 * s1;
    e1 = s2 - phi1; /* (69) */
    if (x->s2dot_exact)
        /* s2' = k1 e'' + k2 (d/de fal) e' exactly: the (62) term is -k2 fal'(e) v~. */
        tsm = -k2 * fw_fal_slope(e, al, dz) * ev;
    else
        tsm = (al * k2 * k2 / k1) * fw_spow(e, 2.0 * al - 1.0); /* (62)-(63), ERRATA 8 */
    /* (77) with ERRATA 8-9: F^d = -(d^ - P_d'') + (1/k1)(tsm + phi1' - xi2 e1 - s1 - lam2 w2). */
    fd = -(dhat - acc_d) + (1.0 / k1) * (tsm + dphi1 - x->xi2 * e1 - s1 - x->lam2 * x->w2);
    x->s1 = s1;
    x->s2 = s2;
    x->phi1 = phi1;
    x->e1 = e1;
    x->ie = fw_clamp(x->ie + dt * ea, -m, m); /* (54) integral, Euler */
    x->w1 = fw_clamp(x->w1 + dt * s1, -m, m); /* (64) */
    x->w2 = fw_clamp(x->w2 + dt * e1, -m, m); /* (72) */
    return fd;
}

/* ---------------------------------------------------------------- the controller */

typedef struct {
    float mass, g, ct, l_ct, cd, w2_max, tan_tilt, az_min, az_max;
    fw_cntsmc att;
    fw_redbtd td_phi, td_theta;
    fw_fxeso eso[3];
    fw_bsitsmc pos[3];
    int observer_input, torque_limit, att_ref_source, fp_attitude, velocity_source;
    /* Model inputs of the observers over the interval now running ([t_k, t_k+1]) and the one
     * before: f_eta + g_eta u (FTO, rad/s^2) and F_p (47) (FXESO, m/s^2). */
    float m_att[3], m_att_prev[3], f_model[3], f_prev[3];
    float cmd[4];  /* the wrench commanded at t_k */
    float trig[6]; /* cos/sin of the phi, theta, psi that (47) uses */
    int pending;   /* update() ran, allocated() not yet */
    float takeoff_height;
    int landed, has_ground;
    float z_ground; /* NED z of the first sample */
    float no_torque[3]; /* the FTO's model input on the ground: eta'' = 0 */
    float fd[3], u_z, phi_d_raw, theta_d_raw;
} fcs4_state;

FW_FCS_FITS(fcs4_state, FCS4_N_PARAMS, FCS4_N_INTERNALS);

/* The switches and the values firmware_stub documents for each: anything else is refused. */
static const struct {
    int index;
    const char *name, *values;
    int max;
} switches[] = {
    {FCS4_eta_ddot_source, "eta_ddot_source", "0 (FTO model) or 1 (backward difference)", 1},
    {FCS4_reach_disc, "reach_disc", "0 (forward Euler) or 1 (sampled flow of (37))", 1},
    {FCS4_dphi1_source, "dphi1_source", "0 (SMBF z1) or 1 (closed form)", 1},
    {FCS4_observer_input, "observer_input", "0 (previous), 1 (commanded), 2 (achieved)", 2},
    {FCS4_torque_limit, "torque_limit", "0 (mixer only) or 1 (rotor headroom)", 1},
    {FCS4_fto_disc, "fto_disc", "0 (explicit) or 1 (implicit Euler)", 1},
    {FCS4_td_disc, "td_disc", "0 (explicit) or 1 (implicit Euler)", 1},
    {FCS4_smbf_disc, "smbf_disc", "0 (explicit) or 1 (implicit Euler)", 1},
    {FCS4_eso_disc, "eso_disc", "0 (explicit), 1 (predictor-corrector), 2 (linearly implicit)",
     2},
    {FCS4_att_ref_source, "att_ref_source", "0 (REDBTD z0) or 1 (the (80) angle)", 1},
    {FCS4_fp_attitude, "fp_attitude", "0 (measured) or 1 (desired (80))", 1},
    {FCS4_velocity_source, "velocity_source", "0 (FXESO Gamma_2) or 1 (GPS velocity)", 1},
    {FCS4_s2dot_exact, "s2dot_exact", "0 ((62) as printed) or 1 (exact)", 1},
};

static void fcs4_reset(void *state)
{
    fcs4_state *s = state;
    int i;
    fw_cntsmc_reset(&s->att);
    fw_redbtd_reset(&s->td_phi);
    fw_redbtd_reset(&s->td_theta);
    for (i = 0; i < 3; i++) {
        fw_fxeso_reset(&s->eso[i]);
        fw_bsitsmc_reset(&s->pos[i]);
        s->fd[i] = 0.0;
        s->f_model[i] = 0.0;
        s->f_prev[i] = 0.0;
        s->m_att[i] = 0.0;
        s->m_att_prev[i] = 0.0;
    }
    s->pending = 0;
    s->landed = s->takeoff_height > 0.0;
    s->has_ground = 0;
    s->u_z = 0.0;
    s->phi_d_raw = 0.0;
    s->theta_d_raw = 0.0;
}

static int fcs4_init(void *state, const fw_airframe *af, float dt, const float *p, char *err,
                     int err_len)
{
    static const char *const axis[3] = {"x", "y", "z"};
    static const int k1[3] = {FCS4_k1_x, FCS4_k1_y, FCS4_k1_z};
    static const int k2[3] = {FCS4_k2_x, FCS4_k2_y, FCS4_k2_z};
    static const int rho1[3] = {FCS4_rho1_x, FCS4_rho1_y, FCS4_rho1_z};
    static const int rho2[3] = {FCS4_rho2_x, FCS4_rho2_y, FCS4_rho2_z};
    static const int rho3[3] = {FCS4_rho3_x, FCS4_rho3_y, FCS4_rho3_z};
    static const int rhobar[3] = {FCS4_rhobar_x, FCS4_rhobar_y, FCS4_rhobar_z};
    fcs4_state *s = state;
    const char *why;
    int i;
    memset(s, 0, sizeof *s);
    for (i = 0; i < (int)(sizeof switches / sizeof switches[0]); i++) {
        float v = p[switches[i].index];
        if (!(v >= 0.0 && v <= (float)switches[i].max && v == floorf(v)))
            return fw_fail(err, err_len, "fcs4", switches[i].name, " must be ",
                           switches[i].values, NULL);
    }
    s->mass = af->mass;
    s->g = af->g;
    s->ct = af->ct;
    s->l_ct = af->arm * af->ct;
    s->cd = af->cd;
    s->w2_max = af->omega_max * af->omega_max;
    s->tan_tilt = tanf(p[FCS4_tilt_max_deg] * FW_DEG2RAD);
    s->az_min = p[FCS4_thrust_min_g] * af->g;
    s->az_max = p[FCS4_thrust_max_g] * af->g;
    if ((why = fw_cntsmc_init(&s->att, af, dt, p)) != 0
        || (why = fw_redbtd_init(&s->td_phi, dt, p[FCS4_td_L], p[FCS4_td_disc] == 1.0)) != 0
        || (why = fw_redbtd_init(&s->td_theta, dt, p[FCS4_td_L], p[FCS4_td_disc] == 1.0)) != 0)
        return fw_fail(err, err_len, "fcs4", why, NULL);
    s->observer_input = (int)p[FCS4_observer_input];
    s->torque_limit = p[FCS4_torque_limit] == 1.0;
    s->att_ref_source = (int)p[FCS4_att_ref_source];
    s->fp_attitude = (int)p[FCS4_fp_attitude];
    s->velocity_source = (int)p[FCS4_velocity_source];
    s->cmd[0] = s->cmd[1] = s->cmd[2] = s->cmd[3] = 0.0;
    s->trig[0] = s->trig[2] = s->trig[4] = 1.0;
    s->trig[1] = s->trig[3] = s->trig[5] = 0.0;
    s->takeoff_height = p[FCS4_takeoff_height];
    for (i = 0; i < 3; i++) {
        const float rho[3] = {p[rho1[i]], p[rho2[i]], p[rho3[i]]};
        why = fw_fxeso_init(&s->eso[i], dt, rho, p[rhobar[i]], p[FCS4_a_bar], p[FCS4_b_bar],
                            p[FCS4_l_p], p[FCS4_sigmoid_h], FXESO_INNOV_MAX, FXESO_V_MAX,
                            FXESO_D_MAX, p[FCS4_sigmoid_delta_h] / p[FCS4_sigmoid_h],
                            (int)p[FCS4_eso_disc], p[FCS4_eso_fal_delta]);
        if (why)
            return fw_fail(err, err_len, "fcs4", why, " (axis ", axis[i], ")", NULL);
    }
    for (i = 0; i < 3; i++)
        if ((why = fw_bsitsmc_init(&s->pos[i], dt, p[k1[i]], p[k2[i]], p)) != 0)
            return fw_fail(err, err_len, "fcs4", why, " (axis ", axis[i], ")", NULL);
    fcs4_reset(s);
    return 0;
}

/* The wrench held over [t_k, t_k+1] -> the observers' model inputs for that interval:
 * f_eta + g_eta u (22) and F_p (47) with the attitude of trig (ERRATA 7). */
static void set_inputs(fcs4_state *s, float u_z, float u_phi, float u_theta, float u_psi)
{
    const fw_cntsmc *att = &s->att;
    float cph = s->trig[0], sph = s->trig[1], cth = s->trig[2], sth = s->trig[3];
    float cps = s->trig[4], sps = s->trig[5];
    float um = u_z / s->mass;
    int i;
    for (i = 0; i < 3; i++) {
        s->m_att_prev[i] = s->m_att[i];
        s->f_prev[i] = s->f_model[i];
    }
    s->m_att[0] = att->f[0] + att->gain[0] * u_phi;
    s->m_att[1] = att->f[1] + att->gain[1] * u_theta;
    s->m_att[2] = att->f[2] + att->gain[2] * u_psi;
    s->f_model[0] = -um * (cph * sth * cps + sph * sps);
    s->f_model[1] = -um * (cph * sth * sps - sph * cps);
    s->f_model[2] = -um * cph * cth + s->g;
    s->pending = 0;
}

/* After the mixer: the wrench the rotors produce over [t_k, t_k+1] (saturation included). With
 * observer_input = 2 the observers integrate their models with it. */
static void fcs4_allocated(void *state, const float achieved[4])
{
    fcs4_state *s = state;
    const float *u = s->observer_input == 2 ? achieved : s->cmd;
    set_inputs(s, u[0], u[1], u[2], u[3]);
}

static void fcs4_update(void *state, const fw_estimate *est, const fw_setpoint *sp,
                        fw_wrench *out)
{
    fcs4_state *s = state;
    fw_cntsmc *att = &s->att;
    float g = s->g, m = s->mass;
    const float *m_att, *f_in;
    const float pos[3] = {est->x, est->y, est->z};
    const float vel[3] = {est->vx, est->vy, est->vz};
    const float ref[3] = {sp->x, sp->y, sp->z};
    const float vref[3] = {sp->vx, sp->vy, sp->vz};
    const float aref[3] = {sp->ax, sp->ay, sp->az};
    float fx, fy, az, ah, ah_max, u_z, psi_d, cps, sps, phi_d, theta_d, a, head;
    float *r = att->ref, *tr = s->trig;
    int i;
    if (s->pending) /* no allocated() since the last update: the commanded wrench was held */
        set_inputs(s, s->cmd[0], s->cmd[1], s->cmd[2], s->cmd[3]);
    if (s->observer_input == 0) { /* one sample late: u_k-2 over [t_k-1, t_k] */
        m_att = s->m_att_prev;
        f_in = s->f_prev;
    } else {
        m_att = s->m_att;
        f_in = s->f_model;
    }
    /* ---- position loop, §3.2: FXESO (48) per axis on position only, then (77). */
    for (i = 0; i < 3; i++) {
        fw_fxeso *eso = &s->eso[i];
        float v;
        fw_fxeso_step(eso, pos[i], f_in[i]); /* (48): step to t_k, innovation at t_k */
        v = s->velocity_source == 0 ? eso->g2 : vel[i]; /* the paper's law: Gamma_2 of (48) */
        s->fd[i] = fw_bsitsmc_update(&s->pos[i], pos[i] - ref[i], v - vref[i], aref[i],
                                     eso->g3); /* (53)-(77) */
    }
    fx = s->fd[0];
    fy = s->fd[1];
    /* ---- (80) with guards: vertical specific force g - F_z^d kept in [az_min, az_max];
     * horizontal part limited to the tilt limit. */
    az = fw_clamp(g - s->fd[2], s->az_min, s->az_max);
    ah = sqrtf(fx * fx + fy * fy);
    ah_max = az * s->tan_tilt;
    if (ah > ah_max) {
        float k = ah_max / ah;
        fx *= k;
        fy *= k;
    }
    u_z = m * sqrtf(fx * fx + fy * fy + az * az);                               /* (80) */
    psi_d = sp->yaw;
    cps = cosf(psi_d);
    sps = sinf(psi_d);
    phi_d = asinf(fw_clamp(-(m / u_z) * (fx * sps - fy * cps), -1.0, 1.0));   /* (80) */
    theta_d = atan2f(-(fx * cps + fy * sps), az);             /* (80): arctan(./(F_z^d - g)) */
    s->u_z = u_z;
    s->phi_d_raw = phi_d;
    s->theta_d_raw = theta_d;
    /* ---- attitude references, §3.1.1: REDBTD (19) on phi_d, theta_d; yaw from the setpoint. */
    fw_redbtd_update(&s->td_phi, phi_d);
    fw_redbtd_update(&s->td_theta, theta_d);
    r[0] = s->att_ref_source == 1 ? phi_d : s->td_phi.z0;
    r[1] = s->att_ref_source == 1 ? theta_d : s->td_theta.z0;
    r[2] = psi_d;
    r[3] = s->td_phi.z1;
    r[4] = s->td_theta.z1;
    r[5] = sp->yaw_rate;
    r[6] = s->td_phi.z2;
    r[7] = s->td_theta.z2;
    r[8] = 0.0;
    /* ---- torque limits the mixer can honour at this thrust (quad-X, PX4 priorities): per-rotor
     * Omega^2 headroom min(a, Omega_max^2 - a), a = u_z/(4 c_t); roll and pitch share it. */
    a = u_z / (4.0 * s->ct);
    head = a;
    if (s->w2_max - a < head)
        head = s->w2_max - a;
    if (head < 0.0)
        head = 0.0;
    if (s->torque_limit) {
        float rp = 4.0 * s->l_ct * head * 0.5;
        att->tau_max[0] = rp;
        att->tau_max[1] = rp;
        att->tau_max[2] = 4.0 * s->cd * head * 0.5;
    }
    /* ---- attitude loop, §3.1.2-3.1.3. Resting on the ground the torques turn nothing; an FTO
     * fed g u there reads the ground's reaction as a disturbance and winds d^ up. */
    if (s->landed) {
        if (!s->has_ground) { /* the first sample: where the vehicle stands */
            s->z_ground = est->z;
            s->has_ground = 1;
        }
        if (s->z_ground - est->z > s->takeoff_height)
            s->landed = 0;
        else
            m_att = s->no_torque;
    }
    fw_cntsmc_update(att, est, m_att);
    /* ---- for (47) over [t_k, t_k+1]: the measured attitude at t_k (ERRATA 7). */
    if (s->fp_attitude == 1) { /* (47) as printed: the desired angles of (80) */
        tr[0] = cosf(phi_d);
        tr[1] = sinf(phi_d);
        tr[2] = cosf(theta_d);
        tr[3] = sinf(theta_d);
        tr[4] = cps;
        tr[5] = sps;
    } else {
        tr[0] = cosf(est->phi);
        tr[1] = sinf(est->phi);
        tr[2] = cosf(est->theta);
        tr[3] = sinf(est->theta);
        tr[4] = cosf(est->psi);
        tr[5] = sinf(est->psi);
    }
    s->cmd[0] = u_z;
    s->cmd[1] = att->u[0];
    s->cmd[2] = att->u[1];
    s->cmd[3] = att->u[2];
    s->pending = 1;
    out->u_z = u_z;
    out->u_phi = att->u[0];
    out->u_theta = att->u[1];
    out->u_psi = att->u[2];
}

static void fcs4_internal_values(const void *state, float *out)
{
    const fcs4_state *s = state;
    out[FCS4_INT_dhat_phi] = s->att.dhat[0]; /* FTO Gamma_1 = g_eta d_eta, rad/s^2 (Fig. 16) */
    out[FCS4_INT_dhat_theta] = s->att.dhat[1];
    out[FCS4_INT_dhat_psi] = s->att.dhat[2];
    out[FCS4_INT_dhat_x] = s->eso[0].g3; /* FXESO Gamma_3, m/s^2 NED (Fig. 13) */
    out[FCS4_INT_dhat_y] = s->eso[1].g3;
    out[FCS4_INT_dhat_z] = s->eso[2].g3;
    out[FCS4_INT_vhat_x] = s->eso[0].g2; /* FXESO Gamma_2, m/s NED (Fig. 14) */
    out[FCS4_INT_vhat_y] = s->eso[1].g2;
    out[FCS4_INT_vhat_z] = s->eso[2].g2;
    out[FCS4_INT_td_phi_d0] = s->td_phi.z0; /* REDBTD (Fig. 9) */
    out[FCS4_INT_td_phi_d1] = s->td_phi.z1;
    out[FCS4_INT_td_phi_d2] = s->td_phi.z2;
    out[FCS4_INT_td_theta_d0] = s->td_theta.z0;
    out[FCS4_INT_td_theta_d1] = s->td_theta.z1;
    out[FCS4_INT_td_theta_d2] = s->td_theta.z2;
    out[FCS4_INT_smbf_x_z0] = s->pos[0].smbf.z0; /* SMBF (Fig. 12) */
    out[FCS4_INT_smbf_x_z1] = s->pos[0].smbf.z1;
    out[FCS4_INT_smbf_y_z0] = s->pos[1].smbf.z0;
    out[FCS4_INT_smbf_y_z1] = s->pos[1].smbf.z1;
    out[FCS4_INT_smbf_z_z0] = s->pos[2].smbf.z0;
    out[FCS4_INT_smbf_z_z1] = s->pos[2].smbf.z1;
    out[FCS4_INT_s_phi] = s->att.s[0]; /* CNTSMC surface (28) */
    out[FCS4_INT_s_theta] = s->att.s[1];
    out[FCS4_INT_s_psi] = s->att.s[2];
    out[FCS4_INT_s1_x] = s->pos[0].s1; /* ITSM surface (54) */
    out[FCS4_INT_s1_y] = s->pos[1].s1;
    out[FCS4_INT_s1_z] = s->pos[2].s1;
    out[FCS4_INT_td_phi_in] = s->phi_d_raw; /* the REDBTD's input: phi_d, theta_d of (80) */
    out[FCS4_INT_td_theta_in] = s->theta_d_raw;
    out[FCS4_INT_smbf_x_in] = s->pos[0].phi1; /* the SMBF's input: phi_1 = s2^d of (67) */
    out[FCS4_INT_smbf_y_in] = s->pos[1].phi1;
    out[FCS4_INT_smbf_z_in] = s->pos[2].phi1;
}

const fw_fcs fw_fcs4 = {
    "fcs4",
    FCS4_N_PARAMS, fw_fcs4_param_names,
    FCS4_N_SETS, fw_fcs4_set_names, fw_fcs4_set_values, FCS4_DEFAULT_SET,
    FCS4_N_INTERNALS, fw_fcs4_internal_names,
    fcs4_init, fcs4_reset, fcs4_update, fcs4_allocated, fcs4_internal_values,
};
