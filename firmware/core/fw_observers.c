/* firmware_stub/observers.py, line by line: FTO (22) and FXESO (48)-(49). The settling bound (52)
 * and the linear-zone poles are host-side theory and stay in Python. */
#include "fw_observers.h"

#include <math.h>

#include "fw_differentiators.h"
#include "fw_scalar.h"

const char *fw_fto_init(fw_fto *o, float dt, float rho1, float rho2, float rho3, float l_eta,
                        float bound, int implicit)
{
    if (!(dt > 0.0 && l_eta > 0.0))
        return "FTO needs dt > 0 and l_eta > 0";
    o->dt = dt;
    o->implicit = implicit != 0;
    o->c0 = rho1 * powf(l_eta, 1.0 / 3.0);
    o->c1 = rho2 * sqrtf(l_eta);
    o->c2 = rho3 * l_eta;
    /* Non-recursive form of (22): with l = Gamma_0 - eta', Gamma_1 - Lambda_0 = c0 [l]^(2/3), so
     * Lambda_1 - Gamma_2 = -c1 sqrt(c0) [l]^(1/3) and sign(Gamma_2 - Lambda_1) = sign(l). */
    o->c1n = o->c1 * sqrtf(o->c0);
    o->ia = dt * o->c0; /* implicit Euler: coefficients for fw_solve_levant2 */
    o->ib = dt * dt * o->c1n;
    o->ic = dt * dt * dt * o->c2;
    o->bound = bound;
    fw_fto_reset(o);
    return 0;
}

void fw_fto_reset(fw_fto *o)
{
    o->g0 = 0.0;
    o->g1 = 0.0;
    o->g2 = 0.0;
    o->lam0 = 0.0;
    o->lam1 = 0.0;
    o->dg2 = 0.0;
    o->accel = 0.0;
    o->started = 0;
}

float fw_fto_correct(fw_fto *o, float rate)
{
    if (!o->started) {
        o->g0 = rate;
        o->started = 1;
    }
    o->lam0 = -o->c0 * fw_spow(o->g0 - rate, 2.0 / 3.0) + o->g1; /* (22): Lambda_0 */
    o->lam1 = -o->c1 * fw_spow(o->g1 - o->lam0, 0.5) + o->g2;     /* (22): Lambda_1 */
    o->dg2 = -o->c2 * fw_sign(o->g2 - o->lam1);                     /* (22): Gamma_2' */
    return o->g1;
}

/* Implicit: l + dt c0 [l]^(2/3) + dt^2 c1 sqrt(c0) [l]^(1/3) + dt^3 c2 nu
 * = Gamma_0 + dt (Gamma_1 + model_accel) + dt^2 Gamma_2 - eta'_k, solved exactly. */
float fw_fto_step(fw_fto *o, float rate, float model_accel)
{
    float dt = o->dt;
    float b = o->bound;
    float r, y, nu;
    if (!o->started || !o->implicit) {
        if (o->started)
            fw_fto_advance(o, model_accel);
        return fw_fto_correct(o, rate);
    }
    r = o->g0 + dt * (o->g1 + model_accel + dt * o->g2) - rate;
    y = fw_solve_levant2(r, o->ia, o->ib, o->ic); /* y = [l]^(1/3) */
    nu = y != 0.0 ? fw_sign(y) : r / o->ic;
    o->dg2 = -o->c2 * nu; /* (22): Gamma_2' = -rho3 l sign(Gamma_2 - Lambda_1) at t_k */
    o->g2 = fw_clamp(o->g2 + dt * o->dg2, -b, b);
    o->lam1 = o->g2 - o->c1n * y;                       /* (22): Lambda_1 at t_k */
    o->g1 = fw_clamp(o->g1 + dt * o->lam1, -b, b);      /* (22): Gamma_1' = Lambda_1 */
    o->lam0 = o->g1 - o->c0 * y * fabsf(y);             /* (22): Lambda_0 at t_k */
    o->accel = o->lam0 + model_accel;                   /* (22): Gamma_0' */
    o->g0 = rate + y * y * y;                           /* Gamma_0 = eta' + l */
    return o->g1;
}

void fw_fto_advance(fw_fto *o, float model_accel)
{
    float dt = o->dt;
    float b = o->bound;
    o->accel = o->lam0 + model_accel; /* (22): Gamma_0' = Lambda_0 + f_eta + g_eta u_eta */
    o->g0 += dt * o->accel;
    o->g1 = fw_clamp(o->g1 + dt * o->lam1, -b, b); /* (22): Gamma_1' = Lambda_1 */
    o->g2 = fw_clamp(o->g2 + dt * o->dg2, -b, b);
}

float fw_sgmf(float x, float h, float delta)
{
    if (x > delta || x < -delta)
        return fw_sign(x);
    return 2.0 / (1.0 + expf(-h * x)) - 1.0; /* (49) */
}

const char *fw_fxeso_init(fw_fxeso *o, float dt, const float rho[3], float rhobar, float a_bar,
                          float b_bar, float l_p, float h, float innov_max, float v_max,
                          float d_max, float delta, int current, float fal_delta)
{
    if (!(dt > 0.0 && h > 0.0))
        return "FXESO needs dt > 0 and h > 0";
    if (!(fal_delta >= 0.0))
        return "FXESO needs fal_delta >= 0 (0 = the printed powers)";
    if (!(2.0 / 3.0 < a_bar && a_bar < 1.0 && b_bar > 1.0))
        return "FXESO needs 2/3 < a_bar < 1 (so a3 > 0) and b_bar > 1";
    if (!(rho[0] > 0.0 && rho[1] > 0.0 && rho[2] > 0.0))
        return "FXESO needs three gains rho_1..3 > 0";
    o->dt = dt;
    o->r1 = rho[0]; /* (48)'s rho_i */
    o->r2 = rho[1];
    o->r3 = rho[2];
    o->rb1 = o->rb2 = o->rb3 = rhobar;
    o->a1 = a_bar;
    o->a2 = 2.0 * a_bar - 1.0;
    o->a3 = 3.0 * a_bar - 2.0;
    o->b1 = b_bar;
    o->b2 = 2.0 * b_bar - 1.0;
    o->b3 = 3.0 * b_bar - 2.0;
    o->lp = l_p;
    o->h = h;
    o->delta = delta;         /* (49)'s delta */
    o->fal_delta = fal_delta; /* m: linear zone of the powers a_i < 1 (0 = as printed) */
    o->current = current;
    o->innov_max = innov_max; /* m: innovation gate (firmware guard; inactive in flight) */
    o->v_max = v_max;
    o->d_max = d_max;
    fw_fxeso_reset(o);
    return 0;
}

void fw_fxeso_reset(fw_fxeso *o)
{
    o->g1 = 0.0;
    o->g2 = 0.0;
    o->g3 = 0.0;
    o->c1 = 0.0;
    o->c2 = 0.0;
    o->c3 = 0.0;
    o->started = 0;
}

/* The correction terms of (48) for the innovation l1; the powers a_i < 1 through fal, the
 * b_i > 1 as printed. */
static void corrections(fw_fxeso *o, float l1)
{
    float d = o->fal_delta;
    o->c1 = o->r1 * fw_fal(l1, o->a1, d) + o->rb1 * fw_spow(l1, o->b1); /* (48), line 1 */
    o->c2 = o->r2 * fw_fal(l1, o->a2, d) + o->rb2 * fw_spow(l1, o->b2); /* (48), line 2 */
    o->c3 = (o->r3 * fw_fal(l1, o->a3, d) + o->rb3 * fw_spow(l1, o->b3)
             + o->lp * fw_sgmf(l1, o->h, o->delta)); /* (48), line 3, with (49) */
}

void fw_fxeso_correct(fw_fxeso *o, float pos)
{
    float l1;
    if (!o->started) {
        o->g1 = pos;
        o->started = 1;
    }
    l1 = fw_clamp(pos - o->g1, -o->innov_max, o->innov_max); /* (48): l1 = P - Gamma_1 */
    corrections(o, l1);
}

/* The linearly implicit step's solve of its innovation (firmware_stub's IMPLICIT_ITERATIONS and
 * IMPLICIT_TOLERANCE): at most this many steps, stopped once a step moves ln l by less than the
 * tolerance. firmware_stub stops at 1e-7 (fw_double.h); float32 cannot: ln l is held to ulp(u),
 * 1.9e-6 for |ln l| in [16, 32), and f / f' is evaluated to a few u / a_3 (~1e-6), so a step
 * of 1e-7 is below what float32 resolves and the loop would run to its cap. 1e-5 is five times
 * above that floor and below sqrt(u) = 2.4e-4: Newton converging quadratically (the second
 * derivative over the first is O(1) in ln l) leaves an error of ~(1e-5)^2, below float32's u,
 * after the step that met the tolerance, which is the one returned. */
#define FW_IMPLICIT_ITERATIONS 40
#ifndef FW_IMPLICIT_TOLERANCE
#define FW_IMPLICIT_TOLERANCE 1e-5
#endif

/* The l in (0, a] with l + D(l) = a, D(l) = dt C1(l) + dt^2 C2(l) + dt^3 C3(l) for l > 0 (D
 * increasing, D(0) = 0; a > 0), bracketed from u = ln l = ln a, where l + D(l) >= a: Newton in l
 * while it stays in the bracket, else Newton in ln l, else bisection ((49)'s jump at delta,
 * fal's kink). In l the powers a_i < 1 have an infinite slope at 0 (one Newton step from l = a,
 * clipped to 0, left innovations below ~0.1 mm uncorrected at 25 Hz); in ln l each power is an
 * exponential. */
static float implicit_innovation(const fw_fxeso *o, float a)
{
    float dt = o->dt;
    float dt2 = dt * dt;
    float dt3 = dt2 * dt;
    float d = o->fal_delta;
    float u = logf(a);
    float lo = -INFINITY;
    float hi = u;
    int k;
    for (k = 0; k < FW_IMPLICIT_ITERATIONS; k++) {
        float x = expf(u);
        float p1 = o->r1 * fw_fal(x, o->a1, d);
        float q1 = o->rb1 * powf(x, o->b1);
        float p2 = o->r2 * fw_fal(x, o->a2, d);
        float q2 = o->rb2 * powf(x, o->b2);
        float p3 = o->r3 * fw_fal(x, o->a3, d);
        float q3 = o->rb3 * powf(x, o->b3);
        float sg = fw_sgmf(x, o->h, o->delta);
        float f = x + dt * (p1 + q1) + dt2 * (p2 + q2) + dt3 * (p3 + q3 + o->lp * sg) - a;
        /* d/du of each term: its exponent times the term (1 inside fal's linear zone); of
         * (49)'s logistic part x (h/2)(1 - sgmf^2), of its sign part 0 */
        int power = x > d;
        float e1 = power ? o->a1 : 1.0;
        float e2 = power ? o->a2 : 1.0;
        float e3 = power ? o->a3 : 1.0;
        float ds = x <= o->delta ? 0.5 * o->h * (1.0 - sg * sg) * x : 0.0;
        float fp = (x + dt * (e1 * p1 + o->b1 * q1) + dt2 * (e2 * p2 + o->b2 * q2)
                    + dt3 * (e3 * p3 + o->b3 * q3 + o->lp * ds));
        float q, un;
        if (f == 0.0 || fp == 0.0) /* the root, or l below the smallest float */
            return x;
        if (f > 0.0)
            hi = u;
        else
            lo = u;
        /* Newton in l where it stays positive, else in ln l, else bisection of the bracket */
        q = f / fp;
        un = q < 1.0 ? u + logf(1.0 - q) : -INFINITY;
        if (!(lo < un && un < hi))
            un = u - q;
        if (fabsf(un - u) <= FW_IMPLICIT_TOLERANCE)
            return expf(un);
        if (!(lo < un && un < hi))
            un = 0.5 * (lo + hi);
        u = un;
    }
    return expf(u);
}

/* Linearly implicit Euler of (48) over [t_k-1, t_k]: every right-hand side at t_k,
 * Gamma_3 += dt C3(l), Gamma_2 += dt (Gamma_3 + F + C2(l)), Gamma_1 += dt (Gamma_2 + C1(l)), so
 * the innovation l = P_k - Gamma_1(t_k) solves l + dt C1(l) + dt^2 C2(l) + dt^3 C3(l) = r,
 * r = P_k - (Gamma_1 + dt Gamma_2 + dt^2 (Gamma_3 + F)). */
static void step_implicit(fw_fxeso *o, float pos, float model_accel)
{
    float dt = o->dt;
    float r = fw_clamp(pos - (o->g1 + dt * (o->g2 + dt * (o->g3 + model_accel))),
                       -o->innov_max, o->innov_max);
    float a = r != 0.0 ? implicit_innovation(o, fabsf(r)) : 0.0;
    float l1 = r > 0.0 ? a : -a;
    corrections(o, l1);
    o->g3 = fw_clamp(o->g3 + dt * o->c3, -o->d_max, o->d_max); /* (48), line 3 */
    o->g2 = fw_clamp(o->g2 + dt * (o->g3 + model_accel + o->c2), -o->v_max, o->v_max);
    o->g1 += dt * (o->g2 + o->c1); /* (48), line 1 */
}

void fw_fxeso_step(fw_fxeso *o, float pos, float model_accel)
{
    float dt = o->dt;
    if (o->started && o->current == 2) {
        step_implicit(o, pos, model_accel);
        return;
    }
    if (o->started && o->current) {
        /* Predictor-corrector ("current") form: the model part of the Euler step first, then
         * the corrections of (48) from the innovation of the newest P_k against the prediction. */
        o->g1 += dt * o->g2;
        o->g2 += dt * (o->g3 + model_accel);
        fw_fxeso_correct(o, pos);
        o->g1 += dt * o->c1;
        o->g2 = fw_clamp(o->g2 + dt * o->c2, -o->v_max, o->v_max);
        o->g3 = fw_clamp(o->g3 + dt * o->c3, -o->d_max, o->d_max);
        return;
    }
    if (o->started)
        fw_fxeso_advance(o, model_accel);
    fw_fxeso_correct(o, pos);
}

void fw_fxeso_advance(fw_fxeso *o, float model_accel)
{
    float dt = o->dt;
    float dg1 = o->g2 + o->c1;               /* (48): Gamma_1' = Gamma_2 + ... */
    float dg2 = o->g3 + model_accel + o->c2; /* (48): Gamma_2' = Gamma_3 + F_p + ... */
    o->g1 += dt * dg1;
    o->g2 = fw_clamp(o->g2 + dt * dg2, -o->v_max, o->v_max);
    o->g3 = fw_clamp(o->g3 + dt * o->c3, -o->d_max, o->d_max); /* (48): Gamma_3' */
}
