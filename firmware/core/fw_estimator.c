/* firmware_stub/estimator.py, line by line. Differences from the origin are taken in integers
 * (64-bit: two longitudes are up to 3.6e9 units apart) so that float32 keeps the centimetres:
 * 2^24 units of 1e-7 degree are 186 km. */
#include "fw_estimator.h"

#include <math.h>
#include <string.h>

#include "fw_scalar.h"

void fw_estimator_reset(fw_estimator *e)
{
    memset(e, 0, sizeof *e);
    e->cos_lat0 = 1.0;
}

void fw_estimator_origin(fw_estimator *e, int32_t lat_e7, int32_t lon_e7, int32_t alt_mm)
{
    e->lat0 = lat_e7;
    e->lon0 = lon_e7;
    e->alt0 = alt_mm;
    e->cos_lat0 = cosf((float)lat_e7 * 1e-7 * FW_DEG2RAD);
    e->has_origin = 1;
}

void fw_estimator_gps(fw_estimator *e, int32_t lat_e7, int32_t lon_e7, int32_t alt_mm,
                      int16_t vn_cm, int16_t ve_cm, int16_t vd_cm)
{
    fw_estimate *s = &e->est;
    const float unit = 1e-7 * FW_DEG2RAD * FW_EARTH_RADIUS; /* m per 1e-7 degree */
    s->x = (float)((int64_t)lat_e7 - e->lat0) * unit;
    s->y = (float)((int64_t)lon_e7 - e->lon0) * unit * e->cos_lat0;
    s->z = (float)((int64_t)e->alt0 - alt_mm) * 1e-3;
    s->vx = (float)vn_cm * 0.01;
    s->vy = (float)ve_cm * 0.01;
    s->vz = (float)vd_cm * 0.01;
    e->has_gps = 1;
}

void fw_estimator_attitude(fw_estimator *e, const float q[4])
{
    float w = q[0], x = q[1], y = q[2], z = q[3];
    fw_estimate *s = &e->est;
    float sn;
    /* ZYX Euler angles of the unit quaternion; asin argument clipped against rounding. */
    s->phi = atan2f(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
    sn = 2.0 * (w * y - z * x);
    s->theta = asinf(sn > 1.0 ? 1.0 : sn < -1.0 ? -1.0 : sn);
    s->psi = atan2f(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    e->has_attitude = 1;
}

void fw_estimator_sensor(fw_estimator *e, float xgyro, float ygyro, float zgyro)
{
    fw_estimate *s = &e->est;
    float p = xgyro, q = ygyro, r = zgyro;
    float sph, cph, cth, qs;
    s->p = p;
    s->q = q;
    s->r = r;
    /* Body rates to Euler-angle rates (ZYX), the variables of the paper's model (10). */
    sph = sinf(s->phi);
    cph = cosf(s->phi);
    cth = cosf(s->theta);
    cth = fabsf(cth) > 1e-6 ? cth : 1e-6;
    qs = q * sph + r * cph;
    s->phi_dot = p + qs * sinf(s->theta) / cth;
    s->theta_dot = q * cph - r * sph;
    s->psi_dot = qs / cth;
}

void fw_estimator_target(fw_estimator *e, const float pos[3], const float vel[3],
                         const float acc[3], float yaw, float yaw_rate)
{
    fw_setpoint *sp = &e->sp;
    sp->x = pos[0];
    sp->y = pos[1];
    sp->z = pos[2];
    sp->vx = vel[0];
    sp->vy = vel[1];
    sp->vz = vel[2];
    sp->ax = acc[0];
    sp->ay = acc[1];
    sp->az = acc[2];
    sp->yaw = yaw;
    sp->yaw_rate = yaw_rate;
    e->has_target = 1;
}

int fw_estimator_ready(const fw_estimator *e)
{
    return e->has_origin && e->has_gps && e->has_attitude && e->has_target;
}
