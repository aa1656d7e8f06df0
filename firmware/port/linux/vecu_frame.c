/* vecu_frame.c - socket-side frame checks of the virtual ECU (see vecu_frame.h). */
#include "vecu_frame.h"

#include <string.h>
#include <linux/can.h>

vecu_raw_result_t vecu_frame_from_raw(const void *buf, ssize_t n, ecu_frame_t *out)
{
    struct can_frame cf;
    if (buf == NULL || out == NULL || n != (ssize_t)CAN_MTU) {
        return VECU_RAW_SHORT;
    }
    memcpy(&cf, buf, sizeof cf);
    if ((cf.can_id & CAN_ERR_FLAG) != 0U) {
        return VECU_RAW_ERR;
    }
    if ((cf.can_id & CAN_EFF_FLAG) != 0U) {
        return VECU_RAW_EFF;
    }
    if ((cf.can_id & CAN_RTR_FLAG) != 0U) {
        return VECU_RAW_RTR;
    }
    if (cf.can_dlc > CAN_MAX_DLEN) {
        return VECU_RAW_DLC;
    }
    memset(out, 0, sizeof *out);
    out->id = cf.can_id & CAN_SFF_MASK;
    out->dlc = cf.can_dlc;
    memcpy(out->data, cf.data, cf.can_dlc);
    return VECU_RAW_OK;
}
