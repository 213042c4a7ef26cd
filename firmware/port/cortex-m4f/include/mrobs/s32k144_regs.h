/*
 * NXP S32K144 register definitions used by the mrobs port, written from the S32K1xx Series
 * Reference Manual (Rev. 12/13: chapters SCG, PCC, PORT, WDOG, FlexCAN) and the ARMv7-M
 * Architecture Reference Manual (SysTick, SCB). Offsets and bits only — no vendor header.
 * Every register is accessed through mrobs/reg_access.h (volatile on target, a register fake in
 * the host tests), so the values here are all a test needs to model the peripheral.
 */
#ifndef MROBS_S32K144_REGS_H
#define MROBS_S32K144_REGS_H

#include <stdint.h>

/* ---- memory map ---------------------------------------------------------------------------- */
#define S32K_FLEXCAN0_BASE 0x40024000u
#define S32K_PCC_BASE 0x40065000u
#define S32K_PORTE_BASE 0x4004D000u
#define S32K_SCG_BASE 0x40064000u
#define S32K_WDOG_BASE 0x40052000u

/* ---- PCC: peripheral clock control (one 32-bit register per peripheral) --------------------- */
#define PCC_FLEXCAN0_OFF 0x090u      /* PCC index 36 */
#define PCC_PORTE_OFF 0x134u         /* PCC index 77 */
#define PCC_CGC ((uint32_t)1u << 30) /* clock gate control */
#define PCC_PR ((uint32_t)1u << 31)  /* peripheral present (read only) */

/* ---- PORT: pin control registers PCR[n] at 4 n; MUX bits 10:8 ------------------------------ */
#define PORT_PCR_OFF(n) (4u * (uint32_t)(n))
#define PORT_PCR_MUX(x) (((uint32_t)(x)&7u) << 8)
#define PORTE_CAN0_RX_PIN 4u /* PTE4 = CAN0_RX (ALT5), S32K144EVB-Q100 transceiver */
#define PORTE_CAN0_TX_PIN 5u /* PTE5 = CAN0_TX (ALT5) */
#define PORT_MUX_ALT5_CAN 5u

/* ---- SCG: system clock generator ----------------------------------------------------------- */
#define SCG_CSR_OFF 0x010u
#define SCG_RCCR_OFF 0x014u
#define SCG_SOSCCSR_OFF 0x100u
#define SCG_SOSCDIV_OFF 0x104u
#define SCG_SOSCCFG_OFF 0x108u
#define SCG_SPLLCSR_OFF 0x600u
#define SCG_SPLLDIV_OFF 0x604u
#define SCG_SPLLCFG_OFF 0x608u
#define SCG_CSR_SCS_SHIFT 24u
#define SCG_CSR_SCS_MASK ((uint32_t)0xFu << 24)
#define SCG_SCS_SOSC 1u
#define SCG_SCS_FIRC 3u
#define SCG_SCS_SPLL 6u
#define SCG_xCCR(scs, divcore, divbus, divslow)                                                              \
    ((((uint32_t)(scs)) << 24) | (((uint32_t)(divcore)) << 16) | (((uint32_t)(divbus)) << 4) |               \
     ((uint32_t)(divslow)))
#define SCG_SOSCCSR_SOSCEN ((uint32_t)1u << 0)
#define SCG_SOSCCSR_LK ((uint32_t)1u << 23)
#define SCG_SOSCCSR_SOSCVLD ((uint32_t)1u << 24)
#define SCG_SOSCCFG_EREFS ((uint32_t)1u << 2)          /* external crystal */
#define SCG_SOSCCFG_RANGE(x) (((uint32_t)(x)&3u) << 4) /* 2: medium, 1..8 MHz */
#define SCG_SPLLCSR_SPLLEN ((uint32_t)1u << 0)
#define SCG_SPLLCSR_LK ((uint32_t)1u << 23)
#define SCG_SPLLCSR_SPLLVLD ((uint32_t)1u << 24)
#define SCG_SPLLCFG_PREDIV(x) (((uint32_t)(x)&7u) << 8)   /* divide by x + 1 */
#define SCG_SPLLCFG_MULT(x) (((uint32_t)(x)&0x1Fu) << 16) /* multiply by x + 16 */
#define SCG_DIV1(x) ((uint32_t)(x)&7u)                    /* 1: /1, 2: /2, 3: /4, ... */
#define SCG_DIV2(x) (((uint32_t)(x)&7u) << 8)

/* ---- WDOG ----------------------------------------------------------------------------------- */
#define WDOG_CS_OFF 0x0u
#define WDOG_CNT_OFF 0x4u
#define WDOG_TOVAL_OFF 0x8u
#define WDOG_WIN_OFF 0xCu
#define WDOG_CS_UPDATE ((uint32_t)1u << 5)
#define WDOG_CS_EN ((uint32_t)1u << 7)
#define WDOG_CS_CLK_LPO ((uint32_t)1u << 8) /* CLK = 01: 128 kHz LPO */
#define WDOG_CS_RCS ((uint32_t)1u << 10)    /* reconfiguration success */
#define WDOG_CS_ULK ((uint32_t)1u << 11)    /* unlocked */
#define WDOG_CS_CMD32EN ((uint32_t)1u << 13)
#define WDOG_UNLOCK_KEY 0xD928C520u
#define WDOG_REFRESH_KEY 0xB480A602u

/* ---- FlexCAN (CAN0: 512 bytes of message-buffer RAM, CAN FD capable) ------------------------ */
#define CAN_MCR_OFF 0x000u
#define CAN_CTRL1_OFF 0x004u
#define CAN_TIMER_OFF 0x008u
#define CAN_RXMGMASK_OFF 0x010u
#define CAN_ECR_OFF 0x01Cu
#define CAN_ESR1_OFF 0x020u
#define CAN_IMASK1_OFF 0x028u
#define CAN_IFLAG1_OFF 0x030u
#define CAN_CTRL2_OFF 0x034u
#define CAN_ESR2_OFF 0x038u
#define CAN_CBT_OFF 0x050u
#define CAN_RAM_OFF 0x080u
#define CAN_RAM_BYTES 512u
#define CAN_RXIMR_OFF(n) (0x880u + 4u * (uint32_t)(n))
#define CAN_FDCTRL_OFF 0xC00u
#define CAN_FDCBT_OFF 0xC04u
#define CAN_FDCRC_OFF 0xC08u
#define CAN_REG_SPAN 0xC0Cu /* bytes of the register block the driver touches */

#define CAN_MCR_MAXMB(x) ((uint32_t)(x)&0x7Fu)
#define CAN_MCR_FDEN ((uint32_t)1u << 11)
#define CAN_MCR_AEN ((uint32_t)1u << 12)
#define CAN_MCR_IRMQ ((uint32_t)1u << 16)
#define CAN_MCR_SRXDIS ((uint32_t)1u << 17)
#define CAN_MCR_LPMACK ((uint32_t)1u << 20)
#define CAN_MCR_WRNEN ((uint32_t)1u << 21)
#define CAN_MCR_SUPV ((uint32_t)1u << 23)
#define CAN_MCR_FRZACK ((uint32_t)1u << 24)
#define CAN_MCR_SOFTRST ((uint32_t)1u << 25)
#define CAN_MCR_NOTRDY ((uint32_t)1u << 27)
#define CAN_MCR_HALT ((uint32_t)1u << 28)
#define CAN_MCR_RFEN ((uint32_t)1u << 29)
#define CAN_MCR_FRZ ((uint32_t)1u << 30)
#define CAN_MCR_MDIS ((uint32_t)1u << 31)

#define CAN_CTRL1_BOFFREC ((uint32_t)1u << 6) /* 1: automatic bus-off recovery disabled */
#define CAN_CTRL1_CLKSRC ((uint32_t)1u << 13) /* 1: protocol engine clock = SYS_CLK; only while MDIS */
#define CAN_CTRL1_LPB ((uint32_t)1u << 12)
#define CAN_CTRL1_LOM ((uint32_t)1u << 3)

#define CAN_ESR1_ERRINT ((uint32_t)1u << 1)
#define CAN_ESR1_BOFFINT ((uint32_t)1u << 2)
#define CAN_ESR1_FLTCONF_SHIFT 4u
#define CAN_ESR1_FLTCONF_MASK ((uint32_t)3u << 4) /* 00 active, 01 passive, 1x bus off */
#define CAN_ESR1_FLTCONF_BUSOFF ((uint32_t)2u << 4)
#define CAN_ESR1_BOFFDONEINT ((uint32_t)1u << 19)
#define CAN_ESR1_W1C (CAN_ESR1_ERRINT | CAN_ESR1_BOFFINT | CAN_ESR1_BOFFDONEINT)

#define CAN_CTRL2_ISOCANFDEN ((uint32_t)1u << 12) /* ISO 11898-1:2015 CRC (with stuff count) */

#define CAN_CBT_BTF ((uint32_t)1u << 31)
#define CAN_CBT_EPRESDIV(x) (((uint32_t)(x)&0x3FFu) << 21) /* prescaler = x + 1 */
#define CAN_CBT_ERJW(x) (((uint32_t)(x)&0x1Fu) << 16)      /* x + 1 tq */
#define CAN_CBT_EPROPSEG(x) (((uint32_t)(x)&0x3Fu) << 10)  /* x + 1 tq */
#define CAN_CBT_EPSEG1(x) (((uint32_t)(x)&0x1Fu) << 5)     /* x + 1 tq */
#define CAN_CBT_EPSEG2(x) ((uint32_t)(x)&0x1Fu)            /* x + 1 tq */

#define CAN_FDCBT_FPRESDIV(x) (((uint32_t)(x)&0x3FFu) << 20) /* prescaler = x + 1 */
#define CAN_FDCBT_FRJW(x) (((uint32_t)(x)&7u) << 16)         /* x + 1 tq */
#define CAN_FDCBT_FPROPSEG(x) (((uint32_t)(x)&0x1Fu) << 10)  /* x tq */
#define CAN_FDCBT_FPSEG1(x) (((uint32_t)(x)&7u) << 5)        /* x + 1 tq */
#define CAN_FDCBT_FPSEG2(x) ((uint32_t)(x)&7u)               /* x + 1 tq */

#define CAN_FDCTRL_TDCOFF(x) (((uint32_t)(x)&0x1Fu) << 8)
#define CAN_FDCTRL_TDCEN ((uint32_t)1u << 15)
#define CAN_FDCTRL_MBDSR0(x) (((uint32_t)(x)&3u) << 16) /* 0: 8, 1: 16, 2: 32, 3: 64 bytes */
#define CAN_FDCTRL_FDRATE ((uint32_t)1u << 31)          /* bit-rate switching enabled */

/* Message buffer: C/S word, ID word, payload words (big-endian bytes within each word). */
#define CAN_CS_EDL ((uint32_t)1u << 31)
#define CAN_CS_BRS ((uint32_t)1u << 30)
#define CAN_CS_ESI ((uint32_t)1u << 29)
#define CAN_CS_CODE_SHIFT 24u
#define CAN_CS_CODE_MASK ((uint32_t)0xFu << 24)
#define CAN_CS_CODE(x) (((uint32_t)(x)&0xFu) << 24)
#define CAN_CS_SRR ((uint32_t)1u << 22)
#define CAN_CS_IDE ((uint32_t)1u << 21)
#define CAN_CS_RTR ((uint32_t)1u << 20)
#define CAN_CS_DLC_SHIFT 16u
#define CAN_CS_DLC_MASK ((uint32_t)0xFu << 16)
#define CAN_CS_TIMESTAMP_MASK 0xFFFFu
#define CAN_ID_STD_SHIFT 18u
#define CAN_ID_STD_MASK ((uint32_t)0x7FFu << 18)

#define CAN_RX_INACTIVE 0x0u
#define CAN_RX_FULL 0x2u
#define CAN_RX_EMPTY 0x4u
#define CAN_RX_OVERRUN 0x6u
#define CAN_RX_BUSY_BIT 0x1u
#define CAN_TX_INACTIVE 0x8u
#define CAN_TX_ABORT 0x9u
#define CAN_TX_DATA 0xCu

/* ---- Cortex-M4 core peripherals (ARMv7-M ARM B3.2, B3.3) ------------------------------------ */
#define SYST_CSR_ADDR 0xE000E010u
#define SYST_RVR_ADDR 0xE000E014u
#define SYST_CVR_ADDR 0xE000E018u
#define SYST_CSR_ENABLE ((uint32_t)1u << 0)
#define SYST_CSR_TICKINT ((uint32_t)1u << 1)
#define SYST_CSR_CLKSOURCE ((uint32_t)1u << 2) /* processor clock */
#define SCB_CPACR_ADDR 0xE000ED88u

#endif /* MROBS_S32K144_REGS_H */
