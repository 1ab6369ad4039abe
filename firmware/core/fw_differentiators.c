/* firmware_stub/differentiators.py, line by line: REDBTD (19) and SMBF (68), explicit Euler or
 * implicit Euler with the set-valued sign. */
#include "fw_differentiators.h"

#include <math.h>

#include "fw_scalar.h"

/* Newton stops once a step is below this fraction of y. The remaining error after a step dy is
 * at most (dy/y)^2 relative (the cubic's Newton constant y f''/(2 f') <= 1), so 1e-5 leaves
 * 1e-10, far below float32's 6e-8; Python's 1e-10 is below float32's resolution and would
 * never stop the loop before its 12 iterations. (fw_double.h sets Python's.) */
#ifndef FW_NEWTON_RTOL
#define FW_NEWTON_RTOL 1e-5
#endif

/* Acary & Brogliato 2010; Mojallizadeh et al. 2021: x = 0 when |r| <= c (the sign term absorbs
 * the residual), otherwise |y| > 0 is the root of y^3 + a y^2 + b y = |r| - c, by Newton from an
 * upper bound (monotone, quadratic). */
float fw_solve_levant2(float r, float a, float b, float c)
{
    float q = fabsf(r) - c;
    float y, t;
    int i;
    if (q <= 0.0)
        return 0.0;
    y = cbrtf(q); /* upper bounds of the root from each term alone */
    if (a > 0.0) {
        t = sqrtf(q / a);
        if (t < y)
            y = t;
    }
    if (b > 0.0) {
        t = q / b;
        if (t < y)
            y = t;
    }
    for (i = 0; i < 12; i++) {
        float p = ((y + a) * y + b) * y - q;
        float dy = p / ((3.0 * y + 2.0 * a) * y + b);
        y -= dy;
        if (dy <= FW_NEWTON_RTOL * y)
            break;
    }
    return r > 0.0 ? y : -y;
}

const char *fw_redbtd_init(fw_redbtd *d, float dt, float L, int implicit)
{
    if (!(dt > 0.0 && L > 0.0))
        return "REDBTD needs dt > 0 and L > 0";
    d->dt = dt;
    d->L = L;
    d->implicit = implicit != 0;
    /* ERRATA 5: Levant's second-order gains (Levant 2003, non-recursive form). */
    d->k0 = 2.0 * powf(L, 1.0 / 3.0);
    d->k1 = 2.12 * powf(L, 2.0 / 3.0);
    d->k2 = 1.1 * L;
    /* implicit Euler: coefficients of the scalar equation solved each step */
    d->ia = dt * d->k0;
    d->ib = dt * dt * d->k1;
    d->ic = dt * dt * dt * d->k2;
    fw_redbtd_reset(d);
    return 0;
}

void fw_redbtd_reset(fw_redbtd *d)
{
    d->z0 = 0.0;
    d->z1 = 0.0;
    d->z2 = 0.0;
    d->started = 0;
}

float fw_redbtd_update(fw_redbtd *d, float signal)
{
    float dt = d->dt;
    float err, dz0, dz1, dz2;
    if (d->implicit && d->started) {
        /* with l = z0 - kappa_d: l + dt k0 [l]^(2/3) + dt^2 k1 [l]^(1/3) + dt^3 k2 nu
         * = z0 + dt z1 + dt^2 z2 - kappa_d */
        float r = d->z0 + dt * (d->z1 + dt * d->z2) - signal;
        float y = fw_solve_levant2(r, d->ia, d->ib, d->ic); /* y = [l]^(1/3) */
        float nu = y != 0.0 ? fw_sign(y) : r / d->ic;      /* in [-1, 1] when l = 0 */
        d->z2 -= dt * d->k2 * nu;                           /* (19), third line, at t_k */
        d->z1 += dt * (-d->k1 * y + d->z2);                 /* (19), second line */
        d->z0 = signal + y * y * y;                         /* (19), first line */
        return d->z0;
    }
    if (!d->started) {
        d->z0 = signal;
        d->z1 = 0.0;
        d->z2 = 0.0;
        d->started = 1;
        return d->z0;
    }
    err = signal - d->z0;
    dz0 = d->k0 * fw_spow(err, 2.0 / 3.0) + d->z1; /* (19), first line */
    dz1 = d->k1 * fw_spow(err, 1.0 / 3.0) + d->z2; /* (19), second line */
    dz2 = d->k2 * fw_sign(err);                      /* (19), third line */
    d->z0 += dt * dz0;
    d->z1 += dt * dz1;
    d->z2 += dt * dz2;
    return d->z0;
}

const char *fw_smbf_init(fw_smbf *f, float dt, float L, float theta0, float theta1, float theta2,
                         int implicit)
{
    if (!(dt > 0.0 && L > 0.0))
        return "SMBF needs dt > 0 and L > 0";
    f->dt = dt;
    f->L = L;
    f->implicit = implicit != 0;
    f->g2 = theta2 * powf(L, 1.0 / 3.0);
    f->g1 = theta1 * powf(L, 2.0 / 3.0);
    f->g0 = theta0 * L;
    f->ia = dt * f->g2;
    f->ib = dt * dt * f->g1;
    f->ic = dt * dt * dt * f->g0;
    fw_smbf_reset(f);
    return 0;
}

void fw_smbf_reset(fw_smbf *f)
{
    f->zm1 = 0.0;
    f->z0 = 0.0;
    f->z1 = 0.0;
    f->started = 0;
}

float fw_smbf_update(fw_smbf *f, float signal)
{
    float dt = f->dt;
    float zm1, dzm1, dz0, dz1;
    if (!f->started) {
        f->zm1 = 0.0;
        f->z0 = signal;
        f->z1 = 0.0;
        f->started = 1;
        return f->z1;
    }
    if (f->implicit) {
        /* zm1 + dt g2 [zm1]^(2/3) + dt^2 g1 [zm1]^(1/3) + dt^3 g0 nu = zm1 + dt (z0 + dt z1 - phi) */
        float r = f->zm1 + dt * (f->z0 + dt * f->z1 - signal);
        float y = fw_solve_levant2(r, f->ia, f->ib, f->ic); /* y = [z_-1]^(1/3) */
        float nu = y != 0.0 ? fw_sign(y) : r / f->ic;
        f->z1 -= dt * f->g0 * nu;           /* (68), third line, at t_k */
        f->z0 += dt * (-f->g1 * y + f->z1); /* (68), second line */
        f->zm1 = y * y * y;                 /* (68), first line */
        return f->z1;
    }
    zm1 = f->zm1;
    dzm1 = -f->g2 * fw_spow(zm1, 2.0 / 3.0) + f->z0 - signal; /* (68), first line */
    dz0 = -f->g1 * fw_spow(zm1, 1.0 / 3.0) + f->z1;           /* (68), second line */
    dz1 = -f->g0 * fw_sign(zm1);                                /* (68), third line */
    f->zm1 = zm1 + dt * dzm1;
    f->z0 += dt * dz0;
    f->z1 += dt * dz1;
    return f->z1;
}
