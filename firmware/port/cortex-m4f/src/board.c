/* S32K144 board bring-up: watchdog, clocks, CAN pins, SysTick. See mrobs/board.h. */
#include "mrobs/board.h"

#include "mrobs/reg_access.h"
#include "mrobs/s32k144_regs.h"

#define WAIT_LOOPS 200000u
#define WDOG_TOVAL_10MS 1280u /* 128 kHz LPO x 10 ms */

static volatile uint32_t g_ticks_ms;
static uint32_t g_core_hz = MROBS_BOARD_CORE_HZ_FIRC;

static int32_t wait_set(uintptr_t base, uint32_t off, uint32_t mask)
{
    for (uint32_t i = 0u; i < WAIT_LOOPS; ++i) {
        if ((MROBS_REG_RD(base, off) & mask) == mask) {
            return 0;
        }
    }
    return -1;
}

void mrobs_board_watchdog_init(void)
{
    /* RM WDOG "Configuring the watchdog": unlock, then TOVAL/WIN/CS within 128 bus clocks */
    MROBS_REG_WR(S32K_WDOG_BASE, WDOG_CNT_OFF, WDOG_UNLOCK_KEY);
    (void)wait_set(S32K_WDOG_BASE, WDOG_CS_OFF, WDOG_CS_ULK);
    MROBS_REG_WR(S32K_WDOG_BASE, WDOG_TOVAL_OFF, WDOG_TOVAL_10MS);
    MROBS_REG_WR(S32K_WDOG_BASE, WDOG_WIN_OFF, 0u);
    /* enabled, LPO clock, 32-bit commands, UPDATE = 0: no reconfiguration until reset */
    MROBS_REG_WR(S32K_WDOG_BASE, WDOG_CS_OFF, WDOG_CS_EN | WDOG_CS_CLK_LPO | WDOG_CS_CMD32EN);
    (void)wait_set(S32K_WDOG_BASE, WDOG_CS_OFF, WDOG_CS_RCS);
}

void mrobs_board_watchdog_refresh(void)
{
    MROBS_REG_WR(S32K_WDOG_BASE, WDOG_CNT_OFF, WDOG_REFRESH_KEY);
}

int32_t mrobs_board_clock_init(void)
{
    /* system oscillator: 8 MHz crystal, medium range, dividers /1 */
    MROBS_REG_WR(S32K_SCG_BASE, SCG_SOSCDIV_OFF, SCG_DIV1(1u) | SCG_DIV2(1u));
    MROBS_REG_WR(S32K_SCG_BASE, SCG_SOSCCFG_OFF, SCG_SOSCCFG_RANGE(2u) | SCG_SOSCCFG_EREFS);
    MROBS_REG_WR(S32K_SCG_BASE, SCG_SOSCCSR_OFF, SCG_SOSCCSR_SOSCEN);
    if (wait_set(S32K_SCG_BASE, SCG_SOSCCSR_OFF, SCG_SOSCCSR_SOSCVLD) != 0) {
        return -1;
    }
    /* SPLL: 8 MHz / 1 x 40 = 320 MHz VCO, SPLL_CLK = VCO / 2 = 160 MHz; DIV1 /2, DIV2 /4 */
    MROBS_REG_WR(S32K_SCG_BASE, SCG_SPLLCSR_OFF, 0u);
    MROBS_REG_WR(S32K_SCG_BASE, SCG_SPLLDIV_OFF, SCG_DIV1(2u) | SCG_DIV2(3u));
    MROBS_REG_WR(S32K_SCG_BASE, SCG_SPLLCFG_OFF, SCG_SPLLCFG_PREDIV(0u) | SCG_SPLLCFG_MULT(24u));
    MROBS_REG_WR(S32K_SCG_BASE, SCG_SPLLCSR_OFF, SCG_SPLLCSR_SPLLEN);
    if (wait_set(S32K_SCG_BASE, SCG_SPLLCSR_OFF, SCG_SPLLCSR_SPLLVLD) != 0) {
        return -1;
    }
    /* RUN: SPLL, core /2 = 80 MHz, bus /2 = 40 MHz, flash /3 = 26.67 MHz */
    MROBS_REG_WR(S32K_SCG_BASE, SCG_RCCR_OFF, SCG_xCCR(SCG_SCS_SPLL, 1u, 1u, 2u));
    for (uint32_t i = 0u; i < WAIT_LOOPS; ++i) {
        if (((MROBS_REG_RD(S32K_SCG_BASE, SCG_CSR_OFF) & SCG_CSR_SCS_MASK) >> SCG_CSR_SCS_SHIFT) ==
            SCG_SCS_SPLL) {
            g_core_hz = MROBS_BOARD_CORE_HZ_PLL;
            return 0;
        }
    }
    return -1;
}

void mrobs_board_can_pins(void)
{
    MROBS_REG_WR(S32K_PCC_BASE, PCC_PORTE_OFF, PCC_CGC);
    MROBS_REG_WR(S32K_PCC_BASE, PCC_FLEXCAN0_OFF, PCC_CGC);
    MROBS_REG_WR(S32K_PORTE_BASE, PORT_PCR_OFF(PORTE_CAN0_RX_PIN), PORT_PCR_MUX(PORT_MUX_ALT5_CAN));
    MROBS_REG_WR(S32K_PORTE_BASE, PORT_PCR_OFF(PORTE_CAN0_TX_PIN), PORT_PCR_MUX(PORT_MUX_ALT5_CAN));
}

void mrobs_board_systick_init(uint32_t core_hz)
{
    g_core_hz = core_hz;
    MROBS_REG_WR(0u, SYST_CSR_ADDR, 0u);
    MROBS_REG_WR(0u, SYST_RVR_ADDR, core_hz / 1000u - 1u);
    MROBS_REG_WR(0u, SYST_CVR_ADDR, 0u);
    MROBS_REG_WR(0u, SYST_CSR_ADDR, SYST_CSR_ENABLE | SYST_CSR_TICKINT | SYST_CSR_CLKSOURCE);
}

void SysTick_Handler(void)
{
    g_ticks_ms = g_ticks_ms + 1u;
}

uint32_t mrobs_board_ticks_ms(void)
{
    return g_ticks_ms;
}

uint32_t mrobs_board_clock_us(void)
{
    /* tick, counter, tick again: a tick between the two reads means the counter wrapped */
    for (uint32_t i = 0u; i < 3u; ++i) {
        const uint32_t t0 = g_ticks_ms;
        const uint32_t cvr = MROBS_REG_RD(0u, SYST_CVR_ADDR);
        const uint32_t rvr = MROBS_REG_RD(0u, SYST_RVR_ADDR);
        if (g_ticks_ms == t0) {
            return t0 * 1000u + ((rvr - cvr) / (g_core_hz / 1000000u));
        }
    }
    return g_ticks_ms * 1000u;
}
