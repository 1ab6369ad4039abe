/* The core: the registry of flight control systems (Crazyflie's controller table) and the one
 * statically allocated autopilot, estimator -> flight control system -> mixer, as
 * firmware_stub/endpoint.py runs them on each HIL_SENSOR. */
#include "fw_core.h"

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>

#include "fw_estimator.h"
#include "fw_fcs_table.h"
#include "fw_mixer.h"

/* Sorted by name, as firmware_stub's registry: index = FW_FCS_ID. */
static const fw_fcs *const registry[] = {
    &fw_fcs1, /* PX4 cascade */
    &fw_fcs2, /* ANFTSMC */
    &fw_fcs3, /* IBSMC */
    &fw_fcs4, /* TSMBAADC */
};
#define N_FCS ((int)(sizeof registry / sizeof registry[0]))

struct fw_core {
    const fw_fcs *fcs; /* NULL until a successful fw_core_init */
    fw_airframe af;
    float dt;
    float params[FW_MAX_PARAMS];
    fw_fcs_storage state;
    fw_estimator est;
    fw_mixer mixer;
    fw_wrench wrench;
};

static fw_core the_core;

/* ---------------------------------------------------------------- one-line reasons */

static void append(char *err, int err_len, int *pos, const char *s)
{
    while (*s && *pos < err_len - 1)
        err[(*pos)++] = *s++;
    err[*pos] = '\0';
}

int fw_fail(char *err, int err_len, const char *name, ...)
{
    va_list ap;
    const char *part;
    int pos = 0;
    if (err == NULL || err_len <= 0)
        return -1;
    err[0] = '\0';
    if (name != NULL) {
        append(err, err_len, &pos, name);
        append(err, err_len, &pos, ": ");
    }
    va_start(ap, name);
    while ((part = va_arg(ap, const char *)) != NULL)
        append(err, err_len, &pos, part);
    va_end(ap);
    return -1;
}

void fw_fcs_ignore_allocation(void *state, const float achieved[4])
{
    (void)state;
    (void)achieved;
}

/* ", "-separated list of names into err after its current text */
static void append_list(char *err, int err_len, const char *const *items, int n)
{
    int pos = (int)strlen(err);
    int i;
    for (i = 0; i < n; i++) {
        if (i)
            append(err, err_len, &pos, ", ");
        append(err, err_len, &pos, items[i]);
    }
}

/* ---------------------------------------------------------------- the registry */

int fw_fcs_count(void)
{
    return N_FCS;
}

const fw_fcs *fw_fcs_at(int index)
{
    return index >= 0 && index < N_FCS ? registry[index] : NULL;
}

const fw_fcs *fw_fcs_lookup(const char *name)
{
    int i;
    for (i = 0; i < N_FCS; i++)
        if (strcmp(registry[i]->name, name) == 0)
            return registry[i];
    return NULL;
}

int fw_fcs_param_index(const fw_fcs *fcs, const char *name)
{
    int i;
    for (i = 0; i < fcs->n_params; i++)
        if (strcmp(fcs->param_names[i], name) == 0)
            return i;
    return -1;
}

int fw_fcs_set_index(const fw_fcs *fcs, const char *name)
{
    int i;
    for (i = 0; i < fcs->n_sets; i++)
        if (strcmp(fcs->set_names[i], name) == 0)
            return i;
    return -1;
}

/* ---------------------------------------------------------------- the core */

fw_core *fw_core_instance(void)
{
    return &the_core;
}

/* firmware_stub/airframe.py: every field positive and finite. */
static int check_airframe(const fw_airframe *af, char *err, int err_len)
{
    static const char *const names[] = {"mass", "arm", "jxx", "jyy", "jzz", "g", "ct", "cd",
                                        "omega_max"};
    const float v[] = {af->mass, af->arm, af->jxx, af->jyy, af->jzz, af->g, af->ct, af->cd,
                       af->omega_max};
    int i;
    for (i = 0; i < 9; i++)
        if (!(isfinite(v[i]) && v[i] > 0.0))
            return fw_fail(err, err_len, NULL, "airframe.", names[i],
                           " must be a positive finite number", NULL);
    return 0;
}

int fw_core_init(fw_core *c, const fw_airframe *af, const char *controller, float dt,
                 const char *param_set, int n_overrides, const char *const *override_names,
                 const float *override_values, char *err, int err_len)
{
    const fw_fcs *fcs = fw_fcs_lookup(controller);
    int set, i;
    c->fcs = NULL;
    if (fcs == NULL) {
        const char *known[8];
        int n = 0;
        for (i = 0; i < N_FCS && n < 8; i++)
            known[n++] = registry[i]->name;
        fw_fail(err, err_len, NULL, "unknown controller '", controller, "'; known: ", NULL);
        append_list(err, err_len, known, n);
        return -1;
    }
    if (!(dt > 0.0 && isfinite(dt)))
        return fw_fail(err, err_len, fcs->name, "control period must be positive", NULL);
    if (check_airframe(af, err, err_len))
        return -1;
    set = param_set == NULL ? fcs->default_set : fw_fcs_set_index(fcs, param_set);
    if (set < 0) {
        fw_fail(err, err_len, fcs->name, "unknown parameter set '", param_set, "'; known: ",
                NULL);
        append_list(err, err_len, fcs->set_names, fcs->n_sets);
        return -1;
    }
    memcpy(c->params, fcs->set_values + set * fcs->n_params,
           (size_t)fcs->n_params * sizeof(float));
    for (i = 0; i < n_overrides; i++) {
        int k = fw_fcs_param_index(fcs, override_names[i]);
        if (k < 0)
            return fw_fail(err, err_len, fcs->name, "unknown parameter '", override_names[i],
                           "'", NULL);
        c->params[k] = override_values[i];
    }
    c->af = *af;
    c->dt = dt;
    if (fcs->init(&c->state, af, dt, c->params, err, err_len))
        return -1;
    c->fcs = fcs;
    fw_mixer_init(&c->mixer, af);
    fw_estimator_reset(&c->est);
    memset(&c->wrench, 0, sizeof c->wrench);
    return 0;
}

const fw_fcs *fw_core_fcs(const fw_core *c)
{
    return c->fcs;
}

const float *fw_core_params(const fw_core *c)
{
    return c->params;
}

/* 0 on success; -1 unknown name or no controller; -2 refused by the controller's init (the
 * value held before is kept, and the controller re-initialised with it). */
int fw_core_set_param(fw_core *c, const char *name, float value)
{
    char err[64]; /* the reason is not reported: PARAM_VALUE answers with the value held */
    int k;
    float old;
    if (c->fcs == NULL || (k = fw_fcs_param_index(c->fcs, name)) < 0)
        return -1;
    old = c->params[k];
    c->params[k] = value;
    if (c->fcs->init(&c->state, &c->af, c->dt, c->params, err, (int)sizeof err) == 0)
        return 0;
    c->params[k] = old;
    c->fcs->init(&c->state, &c->af, c->dt, c->params, err, (int)sizeof err);
    return -2;
}

/* Power-on state of everything but the configuration: controller, estimator, commanded wrench. */
void fw_core_reset(fw_core *c)
{
    if (c->fcs != NULL)
        c->fcs->reset(&c->state);
    fw_estimator_reset(&c->est);
    memset(&c->wrench, 0, sizeof c->wrench);
}

void fw_est_origin(fw_core *c, int32_t lat_e7, int32_t lon_e7, int32_t alt_mm)
{
    fw_estimator_origin(&c->est, lat_e7, lon_e7, alt_mm);
}

void fw_est_gps(fw_core *c, int32_t lat_e7, int32_t lon_e7, int32_t alt_mm, int16_t vn_cm,
                int16_t ve_cm, int16_t vd_cm)
{
    fw_estimator_gps(&c->est, lat_e7, lon_e7, alt_mm, vn_cm, ve_cm, vd_cm);
}

void fw_est_attitude(fw_core *c, const float q[4])
{
    fw_estimator_attitude(&c->est, q);
}

void fw_est_sensor(fw_core *c, float xgyro, float ygyro, float zgyro)
{
    fw_estimator_sensor(&c->est, xgyro, ygyro, zgyro);
}

void fw_est_target(fw_core *c, const float pos[3], const float vel[3], const float acc[3],
                   float yaw, float yaw_rate)
{
    fw_estimator_target(&c->est, pos, vel, acc, yaw, yaw_rate);
}

int fw_core_ready(const fw_core *c)
{
    return c->fcs != NULL && fw_estimator_ready(&c->est);
}

/* endpoint.py's _control: update -> mix -> allocated; disarmed (motors 0) until ready. */
int fw_core_control(fw_core *c, float motors[4], fw_wrench *commanded)
{
    fw_wrench *w = &c->wrench;
    int flew = fw_core_ready(c);
    if (flew) {
        c->fcs->update(&c->state, &c->est.est, &c->est.sp, w);
        fw_mixer_mix(&c->mixer, w->u_z, w->u_phi, w->u_theta, w->u_psi, motors);
        c->fcs->allocated(&c->state, c->mixer.achieved);
    } else {
        motors[0] = motors[1] = motors[2] = motors[3] = 0.0;
    }
    *commanded = *w;
    return flew;
}

int fw_core_internals(const fw_core *c, float *out)
{
    if (c->fcs == NULL)
        return 0;
    c->fcs->internal_values(&c->state, out);
    return c->fcs->n_internals;
}
