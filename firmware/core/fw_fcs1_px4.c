/* FCS1 of Table 2: the Pixhawk default, PX4's multicopter cascade with PX4's default gains
 * (firmware_stub/fcs/fcs1_px4.py, line by line): position P -> velocity PID -> acceleration to
 * thrust vector with tilt limit -> attitude P (quaternion error) -> body-rate PID.
 * Normalised thrust 1 is the four rotors' full thrust; normalised torque 1 is a +/-0.5 actuator
 * swing on every rotor (PX4's normalised quad-X allocation). */
#include <math.h>
#include <string.h>

#include "fw_fcs_table.h"
#include "fw_params.h"
#include "fw_scalar.h"

typedef struct {
    float dt, g;
    float xy_p, z_p, xy_vel_max, z_vel_max_up, z_vel_max_dn, thr_min, thr_max;
    float vel_p[3], vel_i[3], vel_d[3];
    float thrust_full, hover_thrust, torque_full[3], tilt_max;
    float rate_max[3], rate_p[3], rate_i[3], rate_d[3], rate_int_lim[3], att_p[3];
    float vel_int[3], vel_prev[3], rate_int[3], rate_prev[3];
    float vel_sp[3], acc_sp[3], rate_sp[3], thrust_norm, att_sp[2];
    int first;
} fcs1_state;

FW_FCS_FITS(fcs1_state, FCS1_N_PARAMS, FCS1_N_INTERNALS);

static void fcs1_reset(void *state)
{
    fcs1_state *s = state;
    int i;
    for (i = 0; i < 3; i++) {
        s->vel_int[i] = s->vel_prev[i] = s->rate_int[i] = s->rate_prev[i] = 0.0;
        s->vel_sp[i] = s->acc_sp[i] = s->rate_sp[i] = 0.0;
    }
    s->thrust_norm = 0.0;
    s->att_sp[0] = s->att_sp[1] = 0.0;
    s->first = 1;
}

static int fcs1_init(void *state, const fw_airframe *a, float dt, const float *k, char *err,
                     int err_len)
{
    fcs1_state *s = state;
    float f_max = a->ct * a->omega_max * a->omega_max;
    (void)err;
    (void)err_len;
    memset(s, 0, sizeof *s);
    s->dt = dt;
    s->g = a->g;
    s->xy_p = k[FCS1_MPC_XY_P];
    s->z_p = k[FCS1_MPC_Z_P];
    s->xy_vel_max = k[FCS1_MPC_XY_VEL_MAX];
    s->z_vel_max_up = k[FCS1_MPC_Z_VEL_MAX_UP];
    s->z_vel_max_dn = k[FCS1_MPC_Z_VEL_MAX_DN];
    s->thr_min = k[FCS1_MPC_THR_MIN];
    s->thr_max = k[FCS1_MPC_THR_MAX];
    s->vel_p[0] = s->vel_p[1] = k[FCS1_MPC_XY_VEL_P_ACC];
    s->vel_p[2] = k[FCS1_MPC_Z_VEL_P_ACC];
    s->vel_i[0] = s->vel_i[1] = k[FCS1_MPC_XY_VEL_I_ACC];
    s->vel_i[2] = k[FCS1_MPC_Z_VEL_I_ACC];
    s->vel_d[0] = s->vel_d[1] = k[FCS1_MPC_XY_VEL_D_ACC];
    s->vel_d[2] = k[FCS1_MPC_Z_VEL_D_ACC];
    s->thrust_full = 4.0 * f_max;                                /* N at normalised thrust 1 */
    s->hover_thrust = a->mass * a->g / s->thrust_full;            /* MPC_THR_HOVER */
    s->torque_full[0] = 2.0 * a->arm * f_max;
    s->torque_full[1] = 2.0 * a->arm * f_max;
    s->torque_full[2] = 2.0 * a->cd * a->omega_max * a->omega_max;
    s->tilt_max = k[FCS1_MPC_TILTMAX_AIR] * FW_DEG2RAD;
    s->rate_max[0] = k[FCS1_MC_ROLLRATE_MAX] * FW_DEG2RAD;
    s->rate_max[1] = k[FCS1_MC_PITCHRATE_MAX] * FW_DEG2RAD;
    s->rate_max[2] = k[FCS1_MC_YAWRATE_MAX] * FW_DEG2RAD;
    s->rate_p[0] = k[FCS1_MC_ROLLRATE_P];
    s->rate_p[1] = k[FCS1_MC_PITCHRATE_P];
    s->rate_p[2] = k[FCS1_MC_YAWRATE_P];
    s->rate_i[0] = k[FCS1_MC_ROLLRATE_I];
    s->rate_i[1] = k[FCS1_MC_PITCHRATE_I];
    s->rate_i[2] = k[FCS1_MC_YAWRATE_I];
    s->rate_d[0] = k[FCS1_MC_ROLLRATE_D];
    s->rate_d[1] = k[FCS1_MC_PITCHRATE_D];
    s->rate_d[2] = k[FCS1_MC_YAWRATE_D];
    s->rate_int_lim[0] = k[FCS1_MC_RR_INT_LIM];
    s->rate_int_lim[1] = k[FCS1_MC_PR_INT_LIM];
    s->rate_int_lim[2] = k[FCS1_MC_YR_INT_LIM];
    s->att_p[0] = k[FCS1_MC_ROLL_P];
    s->att_p[1] = k[FCS1_MC_PITCH_P];
    s->att_p[2] = k[FCS1_MC_YAW_P];
    fcs1_reset(s);
    return 0;
}

/* Euler ZYX to quaternion (w, x, y, z). */
static void quat(float phi, float theta, float psi, float q[4])
{
    float cr = cosf(phi / 2.0), sr = sinf(phi / 2.0);
    float cp = cosf(theta / 2.0), sp = sinf(theta / 2.0);
    float cy = cosf(psi / 2.0), sy = sinf(psi / 2.0);
    q[0] = cr * cp * cy + sr * sp * sy;
    q[1] = sr * cp * cy - cr * sp * sy;
    q[2] = cr * sp * cy + sr * cp * sy;
    q[3] = cr * cp * sy - sr * sp * cy;
}

/* q^-1 * q_sp: the rotation from the current to the desired attitude, in body axes. */
static void quat_error(const fw_estimate *est, float phi_sp, float theta_sp, float psi_sp,
                       float e[4])
{
    float q1[4], q2[4];
    float w1, x1, y1, z1, w2, x2, y2, z2;
    quat(est->phi, est->theta, est->psi, q1);
    quat(phi_sp, theta_sp, psi_sp, q2);
    w1 = q1[0];
    x1 = -q1[1];
    y1 = -q1[2];
    z1 = -q1[3];
    w2 = q2[0];
    x2 = q2[1];
    y2 = q2[2];
    z2 = q2[3];
    e[0] = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2;
    e[1] = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2;
    e[2] = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2;
    e[3] = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2;
}

static void fcs1_update(void *state, const fw_estimate *est, const fw_setpoint *sp,
                        fw_wrench *out)
{
    fcs1_state *s = state;
    float dt = s->dt, g = s->g;
    const float vel[3] = {est->vx, est->vy, est->vz};
    const float ff[3] = {sp->ax, sp->ay, sp->az};
    const float rates[3] = {est->p, est->q, est->r};
    float *vsp = s->vel_sp, *acc = s->acc_sp, *rsp = s->rate_sp;
    float vxy, bx, by, bz, n, thrust_ned_z, collective, yaw, cy, sy, xx, xy, xz, nx, yz;
    float pitch_sp, roll_sp, qe[4], sgn, err_att[3], torque[3];
    int i;
    if (s->first) {
        for (i = 0; i < 3; i++) {
            s->vel_prev[i] = vel[i];
            s->rate_prev[i] = rates[i];
        }
        s->first = 0;
    }
    /* PositionControl::_positionControl: P on position plus velocity feed-forward, limited. */
    vsp[0] = (sp->x - est->x) * s->xy_p + sp->vx;
    vsp[1] = (sp->y - est->y) * s->xy_p + sp->vy;
    vsp[2] = fw_clamp((sp->z - est->z) * s->z_p + sp->vz, -s->z_vel_max_up, s->z_vel_max_dn);
    vxy = hypotf(vsp[0], vsp[1]);
    if (vxy > s->xy_vel_max) {
        float k = s->xy_vel_max / vxy;
        vsp[0] *= k;
        vsp[1] *= k;
    }
    /* PositionControl::_velocityControl: PID on velocity, D on the measured velocity's change. */
    for (i = 0; i < 3; i++) {
        float err = vsp[i] - vel[i];
        float vdot = (vel[i] - s->vel_prev[i]) / dt;
        acc[i] = ff[i] + s->vel_p[i] * err + s->vel_int[i] - s->vel_d[i] * vdot;
        s->vel_int[i] = fw_clamp(s->vel_int[i] + s->vel_i[i] * err * dt, -g, g);
        s->vel_prev[i] = vel[i];
    }
    /* PositionControl::_accelerationControl (MPC_ACC_DECOUPLE): body z axis along the horizontal
     * acceleration and gravity, tilt-limited; collective thrust so that the hover thrust
     * balances g, projected on the body axis. */
    bx = -acc[0];
    by = -acc[1];
    bz = g;
    n = sqrtf(bx * bx + by * by + bz * bz);
    bx /= n;
    by /= n;
    bz /= n;
    if (acosf(fw_clamp(bz, -1.0, 1.0)) > s->tilt_max) { /* ControlMath::limitTilt */
        float h = hypotf(bx, by);
        float sin_t = sinf(s->tilt_max);
        bx = bx / h * sin_t;
        by = by / h * sin_t;
        bz = cosf(s->tilt_max);
    }
    thrust_ned_z = acc[2] * (s->hover_thrust / g) - s->hover_thrust;
    collective = thrust_ned_z / bz;
    if (collective > -s->thr_min)
        collective = -s->thr_min;
    s->thrust_norm = fw_clamp(-collective, s->thr_min, s->thr_max);
    /* ControlMath::bodyzToAttitude: body x = y_C x body z with y_C the heading rotated by pi/2,
     * body y = body z x body x; roll and pitch of that rotation (ZYX). */
    yaw = sp->yaw;
    cy = cosf(yaw);
    sy = sinf(yaw);
    xx = cy * bz;
    xy = sy * bz;
    xz = -sy * by - cy * bx;
    nx = sqrtf(xx * xx + xy * xy + xz * xz);
    xx /= nx;
    xy /= nx;
    xz /= nx;
    yz = bx * xy - by * xx;
    pitch_sp = asinf(fw_clamp(-xz, -1.0, 1.0));
    roll_sp = atan2f(yz, bz);
    s->att_sp[0] = roll_sp;
    s->att_sp[1] = pitch_sp;
    /* AttitudeControl: rate setpoint from the quaternion error q^-1 * q_sp. */
    quat_error(est, roll_sp, pitch_sp, yaw, qe);
    sgn = qe[0] >= 0.0 ? 1.0 : -1.0;
    err_att[0] = 2.0 * sgn * qe[1];
    err_att[1] = 2.0 * sgn * qe[2];
    err_att[2] = 2.0 * sgn * qe[3];
    for (i = 0; i < 3; i++)
        rsp[i] = fw_clamp(s->att_p[i] * err_att[i], -s->rate_max[i], s->rate_max[i]);
    rsp[2] += fw_clamp(sp->yaw_rate, -s->rate_max[2], s->rate_max[2]);
    /* RateControl: PID on body rates, D on the measured rate's change, I with PX4's
     * error-dependent factor and limit. */
    for (i = 0; i < 3; i++) {
        float err = rsp[i] - rates[i];
        float rdot = (rates[i] - s->rate_prev[i]) / dt;
        float i_factor = err / (400.0 * FW_DEG2RAD);
        float lim = s->rate_int_lim[i];
        torque[i] = fw_clamp(s->rate_p[i] * err + s->rate_int[i] - s->rate_d[i] * rdot, -1.0,
                             1.0);
        i_factor = 1.0 - i_factor * i_factor;
        if (i_factor < 0.0)
            i_factor = 0.0;
        s->rate_int[i] = fw_clamp(s->rate_int[i] + i_factor * s->rate_i[i] * err * dt, -lim,
                                  lim);
        s->rate_prev[i] = rates[i];
    }
    out->u_z = s->thrust_norm * s->thrust_full;
    out->u_phi = torque[0] * s->torque_full[0];
    out->u_theta = torque[1] * s->torque_full[1];
    out->u_psi = torque[2] * s->torque_full[2];
}

static void fcs1_internal_values(const void *state, float *out)
{
    const fcs1_state *s = state;
    out[FCS1_INT_vel_sp_x] = s->vel_sp[0];
    out[FCS1_INT_vel_sp_y] = s->vel_sp[1];
    out[FCS1_INT_vel_sp_z] = s->vel_sp[2];
    out[FCS1_INT_acc_sp_x] = s->acc_sp[0];
    out[FCS1_INT_acc_sp_y] = s->acc_sp[1];
    out[FCS1_INT_acc_sp_z] = s->acc_sp[2];
    out[FCS1_INT_thrust_norm] = s->thrust_norm;
    out[FCS1_INT_att_sp_roll] = s->att_sp[0];
    out[FCS1_INT_att_sp_pitch] = s->att_sp[1];
    out[FCS1_INT_rate_sp_p] = s->rate_sp[0];
    out[FCS1_INT_rate_sp_q] = s->rate_sp[1];
    out[FCS1_INT_rate_sp_r] = s->rate_sp[2];
    out[FCS1_INT_rate_int_p] = s->rate_int[0];
    out[FCS1_INT_rate_int_q] = s->rate_int[1];
    out[FCS1_INT_rate_int_r] = s->rate_int[2];
}

const fw_fcs fw_fcs1 = {
    "fcs1",
    FCS1_N_PARAMS, fw_fcs1_param_names,
    FCS1_N_SETS, fw_fcs1_set_names, fw_fcs1_set_values, FCS1_DEFAULT_SET,
    FCS1_N_INTERNALS, fw_fcs1_internal_names,
    fcs1_init, fcs1_reset, fcs1_update, fw_fcs_ignore_allocation, fcs1_internal_values,
};
