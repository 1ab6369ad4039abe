/* Scalar helpers of the sliding-mode laws (firmware_stub/scalar.py). */
#ifndef FW_SCALAR_H
#define FW_SCALAR_H

/* Literals carry no f suffix: -fsingle-precision-constant makes them float (firmware/build.py),
 * and a build without it fails on -Wdouble-promotion. Python's math.pi and math.radians. */
#define FW_PI 3.141592653589793
#define FW_DEG2RAD (FW_PI / 180.0)

float fw_spow(float x, float a);                   /* [x]^a := |x|^a sign(x) */
float fw_fal(float x, float a, float delta);       /* Han's fal: [x]^a, linear inside |x| <= delta */
float fw_fal_slope(float x, float a, float delta); /* d fal / dx */
float fw_sign(float x);
float fw_clamp(float x, float lo, float hi);
float fw_wrap_pi(float a);                         /* angle to (-pi, pi] */

#endif
