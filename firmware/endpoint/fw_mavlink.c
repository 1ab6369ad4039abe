/* The MAVLink parser for the channels other than the simulator's (fw_mavlink.h says why it is a
 * translation unit of its own). */
#include "fw_mavlink.h"

uint8_t fw_frame_char_elsewhere(mavlink_message_t *buf, mavlink_status_t *status, uint8_t c,
                                mavlink_message_t *msg)
{
    return mavlink_frame_char_buffer(buf, status, c, msg, NULL);
}
