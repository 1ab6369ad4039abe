/* NOT FIRMWARE: the diagnostic build of the core in double precision (firmware/build.py,
 * precision="double"; gcc -include fw_double.h, without -fsingle-precision-constant). The same
 * source, every float a double and every f-suffixed math function its double twin, computes
 * what firmware_stub computes in Python's float64, operation for operation: the tests use it to
 * tell a porting error (the double build differs from Python) from float32's rounding (only
 * the float build does). */
#ifndef FW_DOUBLE_H
#define FW_DOUBLE_H

/* The system headers first, with the real float, so the macros below touch only the core. */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define float double
#define sinf sin
#define cosf cos
#define tanf tan
#define asinf asin
#define acosf acos
#define atanf atan
#define atan2f atan2
#define sqrtf sqrt
#define cbrtf cbrt
#define hypotf hypot
#define powf pow
#define expf exp
#define logf log
#define fabsf fabs
#define floorf floor
#define FW_NEWTON_RTOL 1e-10 /* firmware_stub's */
#define FW_IMPLICIT_TOLERANCE 1e-7 /* firmware_stub's IMPLICIT_TOLERANCE */

#endif
