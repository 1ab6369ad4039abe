/* The autopilot core, transport-free: estimator -> flight control system -> mixer.
 *
 * C99, float32 throughout, no heap, no libc beyond <math.h> (and <string.h> for memcpy/strcmp).
 * It follows firmware_stub/ line by line: estimator.py, mixer.py, the files of fcs/, and the
 * blocks of differentiators.py, observers.py, attitude_reference.py, scalar.py.
 *
 * Frames are MAVLink's and PX4's: world NED, body FRD, Euler ZYX. Units SI.
 * This header is the contract between firmware/core (the mathematics) and the platform code
 * (MAVLink endpoint, host executable, Cortex-M4F target): change it only by agreement.
 */
#ifndef FW_CORE_H
#define FW_CORE_H

#include <stdint.h>

#define FW_MAX_PARAMS 96     /* parameters of one controller */
#define FW_MAX_INTERNALS 64  /* internal signals of one controller (DEBUG_FLOAT_ARRAY) */
#define FW_NAME_LEN 16       /* MAVLink param_id length */

/* Nominal airframe (firmware_stub/airframe.py): Table 1 and the rotor constants. */
typedef struct {
    float mass, arm, jxx, jyy, jzz, g, ct, cd, omega_max;
} fw_airframe;

/* firmware_stub/signals.py */
typedef struct {
    float x, y, z, vx, vy, vz, phi, theta, psi, p, q, r, phi_dot, theta_dot, psi_dot;
} fw_estimate;

typedef struct {
    float x, y, z, vx, vy, vz, ax, ay, az, yaw, yaw_rate;
} fw_setpoint;

typedef struct {
    float u_z, u_phi, u_theta, u_psi;
} fw_wrench;

/* One flight control system: a table entry, as Crazyflie's controller table.
 * Parameter names, set names and set values are generated from firmware_stub's parameter sets. */
typedef struct fw_fcs {
    const char *name;                         /* "fcs1" .. "fcs4", as firmware_stub's registry */
    int n_params;
    const char *const *param_names;           /* n_params names, <= 16 characters each */
    int n_sets;
    const char *const *set_names;
    const float *set_values;                  /* n_sets x n_params, row-major */
    int default_set;
    int n_internals;
    const char *const *internal_names;
    /* 0 on success; otherwise a negative code and a one-line reason in err. */
    int (*init)(void *state, const fw_airframe *af, float dt, const float *params,
                char *err, int err_len);
    void (*reset)(void *state);
    void (*update)(void *state, const fw_estimate *est, const fw_setpoint *sp, fw_wrench *out);
    void (*allocated)(void *state, const float achieved[4]);
    void (*internal_values)(const void *state, float *out);
} fw_fcs;

int fw_fcs_count(void);
const fw_fcs *fw_fcs_at(int index);          /* sorted by name: fcs1=0 .. fcs4=3 */
const fw_fcs *fw_fcs_lookup(const char *name);
int fw_fcs_param_index(const fw_fcs *fcs, const char *name);   /* -1 if unknown */
int fw_fcs_set_index(const fw_fcs *fcs, const char *name);     /* -1 if unknown */

/* The whole core: estimator state, the chosen controller's state (static storage), the mixer. */
typedef struct fw_core fw_core;
fw_core *fw_core_instance(void);   /* the one statically allocated core */

/* Configure: controller and parameter set by name (NULL set: the controller's default), then
 * overrides by name. 0 on success; otherwise negative with a one-line reason in err. */
int fw_core_init(fw_core *c, const fw_airframe *af, const char *controller, float dt,
                 const char *param_set, int n_overrides, const char *const *override_names,
                 const float *override_values, char *err, int err_len);
const fw_fcs *fw_core_fcs(const fw_core *c);
const float *fw_core_params(const fw_core *c);          /* n_params values as flown */
int fw_core_set_param(fw_core *c, const char *name, float value);  /* PARAM_SET; re-inits */
void fw_core_reset(fw_core *c);

/* Estimator inputs, decoded from the HIL messages (firmware_stub/estimator.py). Integer fields
 * are MAVLink's: 1e-7 degree, mm, cm/s. Differences from the origin are taken in integers first
 * so float32 keeps the centimetres. */
void fw_est_origin(fw_core *c, int32_t lat_e7, int32_t lon_e7, int32_t alt_mm);
void fw_est_gps(fw_core *c, int32_t lat_e7, int32_t lon_e7, int32_t alt_mm,
                int16_t vn_cm, int16_t ve_cm, int16_t vd_cm);
void fw_est_attitude(fw_core *c, const float q[4]);          /* w, x, y, z */
void fw_est_sensor(fw_core *c, float xgyro, float ygyro, float zgyro);
void fw_est_target(fw_core *c, const float pos[3], const float vel[3], const float acc[3],
                   float yaw, float yaw_rate);
int fw_core_ready(const fw_core *c);   /* origin, GPS, attitude and target all seen */

/* One control period: update -> mix -> allocated. Fills the four motor commands (0..1, PX4
 * quad-X order) and the commanded wrench; returns 1 if it flew (ready), 0 if disarmed (motors 0). */
int fw_core_control(fw_core *c, float motors[4], fw_wrench *commanded);
/* The controller's internal signals in the order of its internal_names; returns their count. */
int fw_core_internals(const fw_core *c, float *out);

#endif
