/* The pil-fw command line (firmware_stub/main.py's flags, the same for the host executable and
 * the Cortex-M4F image), the airframe file, the signing key, and the core and endpoint they
 * configure. The platform gives the file reader: stdio on the host, semihosting on the target. */
#ifndef FW_APP_H
#define FW_APP_H

#include <stddef.h>
#include <stdint.h>

#include "fw_core.h"
#include "fw_endpoint.h"

#define FW_ERR_LEN 1024 /* one error line: a file's path is cut at 700 bytes in it */
#define FW_FILE_CAP 4096   /* bytes read of the airframe or key file */

/* Exit codes of pil-fw (firmware_stub/main.py) */
enum { FW_EXIT_OK = 0, FW_EXIT_CONFIG = 2, FW_EXIT_IDLE = 3, FW_EXIT_LINK = 4 };

typedef struct {
    const char *link, *bind, *device, *controller, *param_set, *airframe_file, *signing_key_file;
    long port, baud;
    float rate, idle_timeout;
    int internals;
    int check_config; /* --check-config: configure, print the airframe, exit 0 */
    int n_overrides;
    const char *override_names[FW_MAX_PARAMS];
    float override_values[FW_MAX_PARAMS];
    char override_text[FW_MAX_PARAMS][FW_NAME_LEN + 1];
    fw_airframe airframe;
    uint8_t key[32];
    int has_key;
} fw_app_args;

/* Reads up to cap-1 bytes of path into buf, NUL-terminated; the number read, or -1 with a reason
 * (strerror-like) in err. */
typedef int (*fw_read_file)(const char *path, char *buf, int cap, char *err, int err_len);

/* Parse argv (links: the --link values this platform offers, the first the default), read the
 * airframe and key files, configure the core. 0, or FW_EXIT_CONFIG with a one-line reason. */
int fw_app_configure(fw_app_args *a, int argc, char **argv, const char *const *links,
                     fw_read_file read_file, char *err, int err_len);
/* --check-config's output: the airframe flown as an [airframe] table, each value in the fewest
 * digits that give its float32 again; the length written (at most out_len - 1). */
int fw_app_airframe_text(const fw_airframe *af, char *out, int out_len);
/* The endpoint configuration for the core configured above. */
void fw_app_endpoint_config(const fw_app_args *a, const char *impl, uint64_t signing_timestamp,
                            const fw_counter *counter, fw_endpoint_config *cfg);

/* Seconds since 2015-01-01 UTC to MAVLink signing timestamp units (10 us). */
#define FW_EPOCH_2015 1420070400ull

#endif
