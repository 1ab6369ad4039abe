/* Sliding-mode differentiators of FCS4 (firmware_stub/differentiators.py): REDBTD, eq. (19), and
 * the SMBF, eq. (68). One step per control period; state initialised from the first sample. */
#ifndef FW_DIFFERENTIATORS_H
#define FW_DIFFERENTIATORS_H

/* The implicit-Euler step of a second-order Levant differentiator: y = [x]^(1/3) for the x that
 * solves x + a [x]^(2/3) + b [x]^(1/3) + c nu = r, nu in Sign(x), a, b, c >= 0. */
float fw_solve_levant2(float r, float a, float b, float c);

/* Eq. (19): z0 -> kappa_d, z1 -> its rate, z2 -> its acceleration. */
typedef struct {
    float dt, L, k0, k1, k2, ia, ib, ic;
    float z0, z1, z2;
    int started, implicit;
} fw_redbtd;

/* NULL on success, else the reason. */
const char *fw_redbtd_init(fw_redbtd *d, float dt, float L, int implicit);
void fw_redbtd_reset(fw_redbtd *d);
float fw_redbtd_update(fw_redbtd *d, float signal);   /* returns z0 */

/* Eq. (68): z_-1 the filter state, z0 -> phi, z1 -> phi'. */
typedef struct {
    float dt, L, g2, g1, g0, ia, ib, ic;
    float zm1, z0, z1;
    int started, implicit;
} fw_smbf;

const char *fw_smbf_init(fw_smbf *f, float dt, float L, float theta0, float theta1, float theta2,
                         int implicit);
void fw_smbf_reset(fw_smbf *f);
float fw_smbf_update(fw_smbf *f, float signal);       /* returns z1 */

#endif
