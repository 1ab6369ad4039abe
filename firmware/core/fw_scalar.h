/* Scalar helpers of the sliding-mode laws (firmware_stub/scalar.py). */
#ifndef FW_SCALAR_H
#define FW_SCALAR_H

#define FW_PI 3.14159265358979f
#define FW_DEG2RAD 0.0174532925199433f

float fw_spow(float x, float a);                   /* [x]^a := |x|^a sign(x) */
float fw_fal(float x, float a, float delta);       /* Han's fal: [x]^a, linear inside |x| <= delta */
float fw_fal_slope(float x, float a, float delta); /* d fal / dx */
float fw_sign(float x);
float fw_clamp(float x, float lo, float hi);
float fw_wrap_pi(float a);                         /* angle to (-pi, pi] */

#endif
