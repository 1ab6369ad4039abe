/* firmware_stub/scalar.py, line by line. */
#include "fw_scalar.h"

#include <math.h>

float fw_spow(float x, float a)
{
    if (x > 0.0)
        return powf(x, a);
    if (x < 0.0)
        return -powf(-x, a);
    return 0.0;
}

/* A power a < 1 keeps a finite slope delta^(a-1) at 0 instead of an infinite one; delta = 0 is
 * [x]^a itself. */
float fw_fal(float x, float a, float delta)
{
    if (x > delta)
        return powf(x, a);
    if (x < -delta)
        return -powf(-x, a);
    return delta > 0.0 ? x * powf(delta, a - 1.0) : 0.0;
}

float fw_fal_slope(float x, float a, float delta)
{
    if (x > delta || x < -delta)
        return a * powf(fabsf(x), a - 1.0);
    return powf(delta, a - 1.0);
}

float fw_sign(float x)
{
    if (x > 0.0)
        return 1.0;
    if (x < 0.0)
        return -1.0;
    return 0.0;
}

float fw_clamp(float x, float lo, float hi)
{
    return x < lo ? lo : x > hi ? hi : x;
}

float fw_wrap_pi(float a)
{
    float w = a - 2.0 * FW_PI * floorf((a + FW_PI) / (2.0 * FW_PI)); /* in [-pi, pi) */
    return w == -FW_PI ? FW_PI : w;
}
