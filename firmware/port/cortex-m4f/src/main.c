/*
 * mrobs ECU on the NXP S32K144: the same application (firmware/app) as mrobs-ecu on Linux,
 * time-triggered by SysTick at 1 kHz, FlexCAN0 polled.
 *
 * Loop (forever, by design): sleep until the next SysTick tick, count skipped ticks as deadline
 * misses, run mrobs_app_task (drain <= 16 frames, one observer step, send ObserverOutput and every
 * 100th step ObserverDiag), supervise bus-off, refresh the watchdog. A step that overruns by more
 * than 10 ms is stopped by the watchdog reset.
 */
#include <stddef.h>
#include <stdint.h>

#include "mrobs/app.h"
#include "mrobs/board.h"
#include "mrobs/ecu_port.h"
#include "mrobs/flexcan.h"
#include "mrobs/s32k144_regs.h"

#ifdef MROBS_ECU_HAVE_DEFAULT_GAINS
#include "mrobs_gains_default.h"
#define ECU_GAINS (&mrobs_gains_default)
#else
#define ECU_GAINS ((const mrobs_gain_table_t *)NULL)
#endif

static mrobs_app_t g_app;
static mrobs_flexcan_t g_can;
static mrobs_s32k_port_t g_port_ctx;
static mrobs_app_port_t g_port;
/* Start-up results, for a debugger or a later diagnostic frame. */
volatile int32_t g_mrobs_clock_status;
volatile int32_t g_mrobs_can_status;

int main(void)
{
    mrobs_flexcan_config_t cfg;
    uint32_t last_tick;
    mrobs_board_watchdog_init();
    g_mrobs_clock_status = mrobs_board_clock_init();
    mrobs_board_systick_init((g_mrobs_clock_status == 0) ? MROBS_BOARD_CORE_HZ_PLL
                                                         : MROBS_BOARD_CORE_HZ_FIRC);
    /* CAN only with the PLL: the bit timing assumes an 80 MHz crystal-derived clock (FIRC's
     * +-1 % is outside the CAN FD oscillator tolerance) */
    g_mrobs_can_status = MROBS_FLEXCAN_NOT_STARTED;
    if (g_mrobs_clock_status == 0) {
        mrobs_board_can_pins();
        mrobs_s32k_can_config(&cfg, S32K_FLEXCAN0_BASE);
        g_mrobs_can_status = mrobs_flexcan_init(&g_can, &cfg);
    }
    g_port_ctx.can = &g_can;
    g_port_ctx.clock_us = mrobs_board_clock_us;
    mrobs_s32k_port_bind(&g_port, &g_port_ctx);
    (void)mrobs_app_init(&g_app, ECU_GAINS, NULL, mrobs_board_clock_us());
    last_tick = mrobs_board_ticks_ms();
    for (;;) {
        uint32_t now = mrobs_board_ticks_ms();
        while (now == last_tick) { /* MISRA 13.4: no assignment inside the condition */
            __asm__ volatile("wfi");
            now = mrobs_board_ticks_ms();
        }
        if ((now - last_tick) > 1u) {
            g_app.stats.platform_deadline_misses += (now - last_tick) - 1u;
        }
        last_tick = now;
        g_app.stats.platform_rx_drops = g_can.rx_overruns;
        g_app.stats.platform_bus_off_events = g_can.bus_off_events;
        mrobs_app_task(&g_app, &g_port);
        mrobs_flexcan_poll_status(&g_can, now);
        mrobs_board_watchdog_refresh();
    }
}
