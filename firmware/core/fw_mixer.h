/* Control allocation (firmware_stub/mixer.py): wrench to four motor commands 0..1, PX4 quad-X,
 * the inverse of eq. (14), PX4's saturation priorities (thrust, roll, pitch, then yaw). */
#ifndef FW_MIXER_H
#define FW_MIXER_H

#include "fw_core.h"

typedef struct {
    float ct, l_ct, cd, w2_max, inv_omega_max;
    float w2[4];
    float achieved[4]; /* the wrench the rotors produce after saturation, eq. (14) forward */
    int saturated;
} fw_mixer;

void fw_mixer_init(fw_mixer *m, const fw_airframe *af);
void fw_mixer_mix(fw_mixer *m, float u_z, float u_phi, float u_theta, float u_psi, float out[4]);

#endif
