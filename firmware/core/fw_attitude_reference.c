/* firmware_stub/attitude_reference.py, line by line. */
#include "fw_attitude_reference.h"

#include <math.h>

#include "fw_scalar.h"

void fw_euler_coupling(float jxx, float jyy, float jzz, const fw_estimate *est, float f[3])
{
    float pd = est->phi_dot, td = est->theta_dot, sd = est->psi_dot;
    f[0] = (jyy - jzz) / jxx * td * sd;
    f[1] = (jzz - jxx) / jyy * pd * sd;
    f[2] = (jxx - jyy) / jzz * pd * td;
}

/* u_z = m sqrt(Fx^2 + Fy^2 + (Fz - g)^2), phi_d = arcsin(-(m/u_z)(Fx s(psi_d) - Fy c(psi_d))),
 * theta_d = arctan((Fx c(psi_d) + Fy s(psi_d)) / (Fz - g)). Guards (not in the paper): g - Fz
 * >= w_min, tilt <= tilt_max, the arcsin argument clipped, u_z clipped after the angles. */
void fw_thrust_and_attitude(float fx, float fy, float fz, float psi_d, float m, float g,
                            float tilt_max, float w_min, float uz_max, float out[3])
{
    float w = g - fz;
    float h, h_max, uz, sp, cp, arg;
    if (w < w_min)
        w = w_min;
    h = sqrtf(fx * fx + fy * fy);
    h_max = w * tanf(tilt_max);
    if (h > h_max) {
        float k = h_max / h;
        fx *= k;
        fy *= k;
    }
    uz = m * sqrtf(fx * fx + fy * fy + w * w);
    sp = sinf(psi_d);
    cp = cosf(psi_d);
    arg = -(m / uz) * (fx * sp - fy * cp);
    if (arg > 1.0)
        arg = 1.0;
    else if (arg < -1.0)
        arg = -1.0;
    out[1] = asinf(arg);                          /* (80) */
    out[2] = atanf((fx * cp + fy * sp) / (-w));   /* (80) */
    out[0] = uz < uz_max ? uz : uz_max;           /* (80) */
}

void fw_channel_gains(float dst[FW_CHANNELS], const float *params, const int index[FW_CHANNELS])
{
    int i;
    for (i = 0; i < FW_CHANNELS; i++)
        dst[i] = params[index[i]];
}

void fw_angle_ref_init(fw_angle_ref *f, float omega, float dt)
{
    f->w = omega;
    f->dt = dt;
    fw_angle_ref_reset(f);
}

void fw_angle_ref_reset(fw_angle_ref *f)
{
    f->phi_f = f->phi_rate_f = f->theta_f = f->theta_rate_f = 0.0;
    f->phi = f->phi_rate = f->phi_acc = 0.0;
    f->theta = f->theta_rate = f->theta_acc = 0.0;
    f->started = 0;
}

/* This step's outputs are the state before the Euler step, and its acceleration. */
void fw_angle_ref_update(fw_angle_ref *f, float phi_d, float theta_d)
{
    float w = f->w, dt = f->dt;
    if (!f->started) {
        f->phi_f = phi_d;
        f->theta_f = theta_d;
        f->started = 1;
    }
    f->phi = f->phi_f;
    f->phi_rate = f->phi_rate_f;
    f->phi_acc = w * w * (phi_d - f->phi_f) - 2.0 * w * f->phi_rate_f;
    f->theta = f->theta_f;
    f->theta_rate = f->theta_rate_f;
    f->theta_acc = w * w * (theta_d - f->theta_f) - 2.0 * w * f->theta_rate_f;
    f->phi_f += dt * f->phi_rate;
    f->phi_rate_f += dt * f->phi_acc;
    f->theta_f += dt * f->theta_rate;
    f->theta_rate_f += dt * f->theta_acc;
}

void fw_cascade_init(fw_cascade *c, const fw_airframe *af, float dt, float tilt_max_deg,
                     float w_min, float td_omega,
                     float (*channel)(void *, int, float, float, float, float),
                     void (*attitude)(void *, const fw_estimate *, float, float, float, float,
                                      float, float, float, float, float, fw_wrench *))
{
    c->tilt_max = tilt_max_deg * FW_DEG2RAD;
    c->w_min = w_min;
    c->m = af->mass;
    c->g = af->g;
    c->uz_max = 4.0 * af->ct * af->omega_max * af->omega_max;
    c->channel = channel;
    c->attitude = attitude;
    fw_angle_ref_init(&c->angle_ref, td_omega, dt);
}

void fw_cascade_update(fw_cascade *c, void *fcs, const fw_estimate *est, const fw_setpoint *sp,
                       fw_wrench *out, float error_sign)
{
    float s = error_sign;
    float fx = c->channel(fcs, FW_X, s * (est->x - sp->x), s * (est->vx - sp->vx), sp->ax, 0.0);
    float fy = c->channel(fcs, FW_Y, s * (est->y - sp->y), s * (est->vy - sp->vy), sp->ay, 0.0);
    float fz = c->channel(fcs, FW_Z, s * (est->z - sp->z), s * (est->vz - sp->vz), sp->az, 0.0);
    fw_angle_ref *f = &c->angle_ref;
    fw_thrust_and_attitude(fx, fy, fz, sp->yaw, c->m, c->g, c->tilt_max, c->w_min, c->uz_max,
                           c->att_ref); /* (80) */
    c->phi_d = c->att_ref[1];
    c->theta_d = c->att_ref[2];
    fw_angle_ref_update(f, c->att_ref[1], c->att_ref[2]);
    c->attitude(fcs, est, f->phi, f->theta, sp->yaw, f->phi_rate, f->theta_rate, sp->yaw_rate,
                f->phi_acc, f->theta_acc, 0.0, out);
    out->u_z = c->att_ref[0];
}
