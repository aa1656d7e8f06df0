/* vecu_frame.c - socket-side frame checks of the virtual ECU (see vecu_frame.h). */
#include "vecu_frame.h"

#include <string.h>
#include <sys/socket.h>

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

bool vecu_error_from_kernel(const struct can_frame *cf, int msg_flags)
{
    return (cf != NULL) && ((msg_flags & MSG_DONTROUTE) == 0) && (cf->can_dlc == CAN_ERR_DLC) &&
           ((cf->can_id & CAN_ERR_MASK & (canid_t)VECU_ERR_MASK) != 0U);
}

bool vecu_error_apply(const struct can_frame *cf, ecu_can_health_t *health)
{
    bool changed = false;
    if ((cf->can_id & CAN_ERR_BUSOFF) != 0U) {
        if (health->bus_off_count < 255U) {
            health->bus_off_count++;
        }
        changed = true;
    }
    if (((cf->can_id & CAN_ERR_CRTL) != 0U) && (cf->can_dlc >= 2U)) {
        uint8_t c = cf->data[1];
        if ((c & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0U) {
            health->error_passive = true;
        }
        if ((c & CAN_ERR_CRTL_ACTIVE) != 0U) {
            health->error_passive = false;
        }
        if ((c & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) != 0U) {
            health->rx_overflow = true;
        }
        changed = true;
    }
    if ((cf->can_id & CAN_ERR_RESTARTED) != 0U) {
        health->error_passive = false;
        changed = true;
    }
    return changed;
}
