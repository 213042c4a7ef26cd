/* The app port of the S32K144 image: FlexCAN0 and the SysTick microsecond clock. */
#include "mrobs/ecu_port.h"

#include <stddef.h>

#include "mrobs/can_msgs.h"

#define BUSOFF_RECOVERY_MS 100u

static int32_t port_rx(void *ctx, mrobs_can_frame_t *f)
{
    const mrobs_s32k_port_t *p = (const mrobs_s32k_port_t *)ctx;
    const int32_t r = mrobs_flexcan_rx(p->can, f);
    return (r > 0) ? 1 : ((r == 0) ? 0 : -1);
}

static int32_t port_tx(void *ctx, const mrobs_can_frame_t *f)
{
    const mrobs_s32k_port_t *p = (const mrobs_s32k_port_t *)ctx;
    return (mrobs_flexcan_tx(p->can, f) == MROBS_FLEXCAN_OK) ? 0 : -1;
}

static uint32_t port_now(void *ctx)
{
    const mrobs_s32k_port_t *p = (const mrobs_s32k_port_t *)ctx;
    return p->clock_us();
}

void mrobs_s32k_port_bind(mrobs_app_port_t *port, mrobs_s32k_port_t *ctx)
{
    if ((port == NULL) || (ctx == NULL)) {
        return;
    }
    port->ctx = ctx;
    port->rx_poll = port_rx;
    port->tx = port_tx;
    port->now_us = port_now;
}

void mrobs_s32k_can_config(mrobs_flexcan_config_t *cfg, uintptr_t base)
{
    if (cfg == NULL) {
        return;
    }
    cfg->base = base;
    cfg->timing = mrobs_flexcan_timing_80mhz_500k_2m;
    cfg->rx_ids[0] = MROBS_CAN_ACCEL_SPRUNG_FRAME_ID;
    cfg->rx_ids[1] = MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID;
    cfg->rx_ids[2] = MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID;
    cfg->tx_ids[0] = MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID;
    cfg->tx_ids[1] = MROBS_CAN_OBSERVER_DIAG_FRAME_ID;
    cfg->busoff_recovery_ms = BUSOFF_RECOVERY_MS;
}
