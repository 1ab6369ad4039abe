/* Measured-state estimator (firmware_stub/estimator.py): attitude from HIL_STATE_QUATERNION, body
 * rates from HIL_SENSOR's gyro, position and velocity from HIL_GPS relative to the origin. */
#ifndef FW_ESTIMATOR_H
#define FW_ESTIMATOR_H

#include <stdint.h>

#include "fw_core.h"

#define FW_EARTH_RADIUS 6378137.0 /* m, WGS-84 equatorial, the simulator's flat-earth map */

typedef struct {
    fw_estimate est;
    fw_setpoint sp;
    int32_t lat0, lon0, alt0; /* origin: 1e-7 degree, 1e-7 degree, mm */
    float cos_lat0;
    int has_origin, has_gps, has_attitude, has_target;
} fw_estimator;

void fw_estimator_reset(fw_estimator *e);
void fw_estimator_origin(fw_estimator *e, int32_t lat_e7, int32_t lon_e7, int32_t alt_mm);
void fw_estimator_gps(fw_estimator *e, int32_t lat_e7, int32_t lon_e7, int32_t alt_mm,
                      int16_t vn_cm, int16_t ve_cm, int16_t vd_cm);
void fw_estimator_attitude(fw_estimator *e, const float q[4]); /* w, x, y, z */
void fw_estimator_sensor(fw_estimator *e, float xgyro, float ygyro, float zgyro);
void fw_estimator_target(fw_estimator *e, const float pos[3], const float vel[3],
                         const float acc[3], float yaw, float yaw_rate);
int fw_estimator_ready(const fw_estimator *e);

#endif
