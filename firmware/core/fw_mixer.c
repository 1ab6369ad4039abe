/* firmware_stub/mixer.py, line by line. The yaw row has the opposite sign to eq. (14)'s print: a
 * CCW rotor's reaction torque yaws an FRD body positively (docs/plant.md, item 3). */
#include "fw_mixer.h"

#include <math.h>
#include <string.h>

/* Sign of each rotor's reaction torque about body z (FRD): CCW rotors 0, 1 positive. */
static const float YAW_SIGN[4] = {1.0, 1.0, -1.0, -1.0};
/* Sign of each rotor's thrust in the roll and pitch torques, eq. (13). */
static const float ROLL_SIGN[4] = {-1.0, 1.0, 1.0, -1.0};
static const float PITCH_SIGN[4] = {1.0, -1.0, 1.0, -1.0};

void fw_mixer_init(fw_mixer *m, const fw_airframe *af)
{
    memset(m, 0, sizeof *m);
    m->ct = af->ct;
    m->l_ct = af->arm * af->ct;
    m->cd = af->cd;
    m->w2_max = af->omega_max * af->omega_max;
    m->inv_omega_max = 1.0 / af->omega_max;
}

void fw_mixer_mix(fw_mixer *m, float u_z, float u_phi, float u_theta, float u_psi, float out[4])
{
    /* Inverse of eq. (14), without yaw: Omega_i^2 = u_z/(4ct) + s_phi u_phi/(4 l ct) + ... */
    float a = u_z / (4.0 * m->ct);
    float r = u_phi / (4.0 * m->l_ct);
    float p = u_theta / (4.0 * m->l_ct);
    float y = u_psi / (4.0 * m->cd);
    float hi = m->w2_max;
    float base[4];
    float k = 1.0;
    float *w2 = m->w2;
    float *ach = m->achieved;
    int i;
    for (i = 0; i < 4; i++)
        base[i] = a + ROLL_SIGN[i] * r + PITCH_SIGN[i] * p;
    /* Largest yaw share k in [0, 1] that keeps every rotor inside [0, hi] (if any does). */
    for (i = 0; i < 4; i++) {
        float b = base[i];
        float d = YAW_SIGN[i] * y;
        if (d > 0.0 && b + d > hi) {
            float t = (hi - b) / d;
            t = t > 0.0 ? t : 0.0;
            k = t < k ? t : k;
        } else if (d < 0.0 && b + d < 0.0) {
            float t = -b / d;
            t = t > 0.0 ? t : 0.0;
            k = t < k ? t : k;
        }
    }
    m->saturated = k < 1.0;
    for (i = 0; i < 4; i++) {
        float v = base[i] + k * YAW_SIGN[i] * y;
        if (v < 0.0) {
            v = 0.0;
            m->saturated = 1;
        } else if (v > hi) {
            v = hi;
            m->saturated = 1;
        }
        w2[i] = v;
        out[i] = sqrtf(v) * m->inv_omega_max;
    }
    ach[0] = m->ct * (w2[0] + w2[1] + w2[2] + w2[3]);
    ach[1] = m->l_ct * (ROLL_SIGN[0] * w2[0] + ROLL_SIGN[1] * w2[1] + ROLL_SIGN[2] * w2[2]
                        + ROLL_SIGN[3] * w2[3]);
    ach[2] = m->l_ct * (PITCH_SIGN[0] * w2[0] + PITCH_SIGN[1] * w2[1] + PITCH_SIGN[2] * w2[2]
                        + PITCH_SIGN[3] * w2[3]);
    ach[3] = m->cd * (YAW_SIGN[0] * w2[0] + YAW_SIGN[1] * w2[1] + YAW_SIGN[2] * w2[2]
                      + YAW_SIGN[3] * w2[3]);
}
