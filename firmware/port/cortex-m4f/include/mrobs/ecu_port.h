/*
 * The mrobs_app_port_t of the S32K144 image: FlexCAN rx/tx and the board's microsecond clock.
 * Hardware-independent enough to run on the host against the FlexCAN register fake.
 */
#ifndef MROBS_ECU_PORT_H
#define MROBS_ECU_PORT_H

#include <stdint.h>

#include "mrobs/app.h"
#include "mrobs/flexcan.h"

typedef struct mrobs_s32k_port {
    mrobs_flexcan_t *can;
    uint32_t (*clock_us)(void); /* monotonic microseconds, wrapping */
} mrobs_s32k_port_t;

/* Fill *port with the app-port functions bound to ctx (which must outlive port). */
void mrobs_s32k_port_bind(mrobs_app_port_t *port, mrobs_s32k_port_t *ctx);

/* FlexCAN configuration of the mrobs bus (ids from the DBC, 80 MHz timing, 100 ms bus-off
 * hold-off). base: S32K_FLEXCAN0_BASE on the target, a fake's address in tests. */
void mrobs_s32k_can_config(mrobs_flexcan_config_t *cfg, uintptr_t base);

#endif
