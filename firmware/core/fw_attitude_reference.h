/* From a desired acceleration to thrust and desired attitude, and the desired attitude's rate and
 * acceleration: the outer-to-inner-loop interface FCS2 and FCS3 share
 * (firmware_stub/attitude_reference.py). */
#ifndef FW_ATTITUDE_REFERENCE_H
#define FW_ATTITUDE_REFERENCE_H

#include "fw_core.h"

/* Channel indices of a position-attitude cascade. */
enum { FW_X, FW_Y, FW_Z, FW_PHI, FW_THETA, FW_PSI, FW_CHANNELS };

/* A cascade's parameter groups per channel: xy (x and y), z, rp (roll and pitch), yaw. With the
 * generated indices of controller prefix P: FW_CHANNEL_GROUPS(FCS2, b1) = {FCS2_xy_b1, ...}. */
#define FW_CHANNEL_GROUPS(P, field)                                                            \
    {P##_xy_##field, P##_xy_##field, P##_z_##field, P##_rp_##field, P##_rp_##field,           \
     P##_yaw_##field}

/* dst[i] = params[index[i]] for the six channels */
void fw_channel_gains(float dst[FW_CHANNELS], const float *params, const int index[FW_CHANNELS]);

/* f_eta of (21) with the nominal inertia: the Euler-rate coupling of the attitude model (20). */
void fw_euler_coupling(float jxx, float jyy, float jzz, const fw_estimate *est, float f[3]);

/* Eq. (80), NED, with its guards: out[0] = u_z (N), out[1] = phi_d, out[2] = theta_d (rad). */
void fw_thrust_and_attitude(float fx, float fy, float fz, float psi_d, float m, float g,
                            float tilt_max, float w_min, float uz_max, float out[3]);

/* Critically damped second-order filter of phi_d and theta_d, explicit Euler. */
typedef struct {
    float w, dt;
    float phi_f, phi_rate_f, theta_f, theta_rate_f; /* filter states (angle, rate) */
    float phi, phi_rate, phi_acc, theta, theta_rate, theta_acc; /* this step's outputs */
    int started;
} fw_angle_ref;

void fw_angle_ref_init(fw_angle_ref *f, float omega, float dt);
void fw_angle_ref_reset(fw_angle_ref *f);
void fw_angle_ref_update(fw_angle_ref *f, float phi_d, float theta_d);

/* What a cascade controller shares with the cascade: its eq. (80) constants and reference
 * filter, and the channel and attitude laws it provides. */
typedef struct {
    float m, g, tilt_max, w_min, uz_max;
    float att_ref[3]; /* u_z, phi_d, theta_d from eq. (80) */
    float phi_d, theta_d;
    fw_angle_ref angle_ref;
    /* returns the channel's law (acceleration units) for error e, e' (signs as error_sign) */
    float (*channel)(void *fcs, int axis, float e, float e_dot, float feed_forward, float f);
    /* fills out->u_phi, u_theta, u_psi (N m) */
    void (*attitude)(void *fcs, const fw_estimate *est, float phi_d, float theta_d,
                     float psi_d, float phi_rd, float theta_rd, float psi_rd, float phi_ad,
                     float theta_ad, float psi_ad, fw_wrench *out);
} fw_cascade;

/* The cascade's eq. (80) constants (tilt limit in degrees, w_min, u_z at the rotors' full
 * thrust), its reference filter (td_omega, rad/s) and the controller's two laws. */
void fw_cascade_init(fw_cascade *c, const fw_airframe *af, float dt, float tilt_max_deg,
                     float w_min, float td_omega,
                     float (*channel)(void *, int, float, float, float, float),
                     void (*attitude)(void *, const fw_estimate *, float, float, float, float,
                                      float, float, float, float, float, fw_wrench *));

/* One period of the paper's Figure 2: position channels -> (80) -> filter -> attitude channels.
 * error_sign +1: errors measured - reference; -1: reference - measured. */
void fw_cascade_update(fw_cascade *c, void *fcs, const fw_estimate *est, const fw_setpoint *sp,
                       fw_wrench *out, float error_sign);

#endif
