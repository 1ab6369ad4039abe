/* The MAVLink C library (mavgen's, generated at build time) as pil-fw in C builds it: one
 * channel of the library's own, fields copied byte by byte (mavlink_message_t is packed, and the
 * Cortex-M4F's FPU and double-word loads fault on an unaligned address; the host would not
 * notice). Every translation unit that includes the library includes it through here, so that
 * its types are the same in each. */
#ifndef FW_MAVLINK_H
#define FW_MAVLINK_H

#define MAVLINK_COMM_NUM_BUFFERS 1
#define MAVLINK_ALIGNED_FIELDS 0
#include "common/mavlink.h"

/* mavlink_frame_char_buffer, for the channels other than the simulator's (the ground station's,
 * fw_frame_ids), compiled in fw_mavlink.c: the library's parser is a static inline function, and
 * in fw_endpoint.c, where the simulator's loop is then its one caller, GCC inlines it into that
 * loop. With three callers there it was a call per byte of the line, about a third more
 * instructions for parsing a step (run.json's firmware.budget.instr_parse under QEMU). */
uint8_t fw_frame_char_elsewhere(mavlink_message_t *buf, mavlink_status_t *status, uint8_t c,
                                mavlink_message_t *msg);

#endif
