/* What the controller files share with the core (not part of the platform's contract): the
 * table entries, the static storage every controller's state must fit, and the helpers their
 * init functions use. A new controller is one file fw_<name>.c defining `const fw_fcs fw_<name>`
 * plus one line in fw_core.c's registry. */
#ifndef FW_FCS_TABLE_H
#define FW_FCS_TABLE_H

#include "fw_core.h"

#define FW_FCS_STATE_BYTES 4096 /* the largest controller state (fcs4) with room to spare */

/* Static storage for one controller's state, aligned for any of its members. */
typedef union {
    float f;
    int i;
    void *p;
    unsigned char bytes[FW_FCS_STATE_BYTES];
} fw_fcs_storage;

extern const fw_fcs fw_fcs1;
extern const fw_fcs fw_fcs2;
extern const fw_fcs fw_fcs3;
extern const fw_fcs fw_fcs4;

/* Compile-time check, at file scope of each controller, that it fits the core's fixed sizes. */
#define FW_FCS_FITS(state_type, n_params, n_internals)                                        \
    typedef char state_type##_fits_the_core[(sizeof(state_type) <= FW_FCS_STATE_BYTES         \
                                             && (n_params) <= FW_MAX_PARAMS                   \
                                             && (n_internals) <= FW_MAX_INTERNALS) ? 1 : -1]

/* "name: part1part2..." into err (no "name: " if name is NULL; truncated to err_len, always
 * terminated); the parts end with a NULL. Returns -1, the init functions' failure code. */
int fw_fail(char *err, int err_len, const char *name, ...);

/* For controllers without an observer that uses the achieved wrench. */
void fw_fcs_ignore_allocation(void *state, const float achieved[4]);

#endif
