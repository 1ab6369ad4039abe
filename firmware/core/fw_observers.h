/* Disturbance observers of FCS4, one axis each (firmware_stub/observers.py): the FTO, eq. (22),
 * and the FXESO, eqs. (48)-(49). step(y_k, u) takes one period [t_k-1, t_k] with the input u
 * really applied over it; state initialised from the first sample. */
#ifndef FW_OBSERVERS_H
#define FW_OBSERVERS_H

/* Eq. (22), one attitude axis (ERRATA 4): Gamma_0 -> eta', Gamma_1 -> g d, Gamma_2 -> (g d)'. */
typedef struct {
    float dt, c0, c1, c2, c1n, ia, ib, ic, bound;
    float g0, g1, g2, lam0, lam1, dg2, accel;
    int started, implicit;
} fw_fto;

/* NULL on success, else the reason. bound: |Gamma_1|, |Gamma_2| limit (firmware_stub: 1e3). */
const char *fw_fto_init(fw_fto *o, float dt, float rho1, float rho2, float rho3, float l_eta,
                        float bound, int implicit);
void fw_fto_reset(fw_fto *o);
float fw_fto_correct(fw_fto *o, float rate);                  /* returns Gamma_1(t_k) */
float fw_fto_step(fw_fto *o, float rate, float model_accel);  /* returns Gamma_1(t_k) */
void fw_fto_advance(fw_fto *o, float model_accel);

/* Eq. (49): the logistic sigmoid inside |x| <= delta, sign outside. */
float fw_sgmf(float x, float h, float delta);

/* Eqs. (48)-(49), one position axis (ERRATA 6): Gamma_1 -> P, Gamma_2 -> v, Gamma_3 -> d. */
typedef struct {
    float dt, r1, r2, r3, rb1, rb2, rb3, a1, a2, a3, b1, b2, b3, lp, h, delta, fal_delta;
    float innov_max, v_max, d_max;
    float g1, g2, g3, c1, c2, c3;
    int current; /* 0 explicit, 1 predictor-corrector, 2 linearly implicit */
    int started;
} fw_fxeso;

/* rho: (48)'s rho_1..3. firmware_stub's defaults: innov_max 2, v_max 50, d_max 50. */
const char *fw_fxeso_init(fw_fxeso *o, float dt, const float rho[3], float rhobar, float a_bar,
                          float b_bar, float l_p, float h, float innov_max, float v_max,
                          float d_max, float delta, int current, float fal_delta);
void fw_fxeso_reset(fw_fxeso *o);
void fw_fxeso_correct(fw_fxeso *o, float pos);
void fw_fxeso_step(fw_fxeso *o, float pos, float model_accel);
void fw_fxeso_advance(fw_fxeso *o, float model_accel);

#endif
