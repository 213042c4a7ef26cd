/* Register fake of FlexCAN0; see flexcan_fake.h for what is modelled. */
#include "flexcan_fake.h"

#include <stdio.h>
#include <string.h>

#include "mrobs/flexcan.h"
#include "mrobs/reg_access.h"

#define MB_OFF(n) (CAN_RAM_OFF + (uint32_t)(n)*MROBS_FLEXCAN_MB_BYTES)
#define MCR_CONFIG_BITS                                                                            \
    (CAN_MCR_MAXMB(0x7Fu) | CAN_MCR_FDEN | CAN_MCR_IRMQ | CAN_MCR_SRXDIS | CAN_MCR_RFEN |          \
     CAN_MCR_AEN | CAN_MCR_SUPV | CAN_MCR_WRNEN)

static uint32_t *R(fake_flexcan_t *f, uint32_t off)
{
    return &f->regs[off / 4u];
}

uint32_t fake_reg(const fake_flexcan_t *f, uint32_t off)
{
    return f->regs[off / 4u];
}

uintptr_t fake_base(fake_flexcan_t *f)
{
    return (uintptr_t)f;
}

static int frozen(const fake_flexcan_t *f)
{
    return (fake_reg(f, CAN_MCR_OFF) & CAN_MCR_FRZACK) != 0u;
}

static void update_mcr_status(fake_flexcan_t *f)
{
    uint32_t m = *R(f, CAN_MCR_OFF) & ~(CAN_MCR_LPMACK | CAN_MCR_FRZACK | CAN_MCR_NOTRDY);
    const int disabled = (m & CAN_MCR_MDIS) != 0u;
    const int freeze = !disabled && ((m & CAN_MCR_FRZ) != 0u) && ((m & CAN_MCR_HALT) != 0u) &&
                       (f->freeze_stuck == 0u);
    if (disabled) {
        m |= CAN_MCR_LPMACK | CAN_MCR_NOTRDY;
    }
    if (freeze) {
        m |= CAN_MCR_FRZACK | CAN_MCR_NOTRDY;
    }
    if (!disabled && (f->freeze_stuck != 0u) && ((m & CAN_MCR_HALT) != 0u)) {
        m |= CAN_MCR_NOTRDY; /* stuck while trying to freeze */
    }
    *R(f, CAN_MCR_OFF) = m;
}

void fake_reset(fake_flexcan_t *f)
{
    memset(f, 0, sizeof(*f));
    f->locked_mb = -1;
    /* MCR reset: MDIS, FRZ, HALT, NOTRDY, LPMACK, MAXMB 0xF (RM reset value 0xD890_000F) */
    *R(f, CAN_MCR_OFF) = 0xD890000Fu;
    update_mcr_status(f);
    /* MB RAM content is undefined after reset: garbage the driver must clear */
    for (uint32_t off = 0u; off < CAN_RAM_BYTES; off += 4u) {
        *R(f, CAN_RAM_OFF + off) = 0xA5A5A5A5u ^ off;
    }
    f->timer = 1000u;
}

static int mb_of(uint32_t off, uint32_t *n, uint32_t *word)
{
    if ((off < CAN_RAM_OFF) || (off >= CAN_RAM_OFF + FAKE_N_MB * MROBS_FLEXCAN_MB_BYTES)) {
        return 0;
    }
    *n = (off - CAN_RAM_OFF) / MROBS_FLEXCAN_MB_BYTES;
    *word = ((off - CAN_RAM_OFF) % MROBS_FLEXCAN_MB_BYTES) / 4u;
    return 1;
}

static void unlock(fake_flexcan_t *f)
{
    if (f->locked_mb >= 0) {
        const uint32_t code =
            (fake_reg(f, MB_OFF(f->locked_mb)) & CAN_CS_CODE_MASK) >> CAN_CS_CODE_SHIFT;
        if ((code == CAN_RX_FULL) || (code == CAN_RX_OVERRUN)) {
            f->serviced[f->locked_mb] = 1u;
        }
        f->locked_mb = -1;
    }
}

uint32_t mrobs_reg_fake_read(uintptr_t base, uint32_t offset)
{
    fake_flexcan_t *f = (fake_flexcan_t *)base;
    uint32_t n, w;
    f->reads++;
    if (offset == CAN_TIMER_OFF) {
        unlock(f);
        return f->timer & 0xFFFFu;
    }
    if (mb_of(offset, &n, &w) && (w == 0u)) {
        unlock(f);
        f->locked_mb = (int32_t)n;
    }
    return fake_reg(f, offset);
}

void mrobs_reg_fake_write(uintptr_t base, uint32_t offset, uint32_t v)
{
    fake_flexcan_t *f = (fake_flexcan_t *)base;
    uint32_t n, w;
    f->writes++;
    switch (offset) {
    case CAN_MCR_OFF: {
        const uint32_t old = fake_reg(f, CAN_MCR_OFF);
        if (!frozen(f) && (((old ^ v) & MCR_CONFIG_BITS) != 0u)) {
            f->violations++;
            v = (v & ~MCR_CONFIG_BITS) | (old & MCR_CONFIG_BITS);
        }
        *R(f, CAN_MCR_OFF) = v;
        update_mcr_status(f);
        return;
    }
    case CAN_CTRL1_OFF: {
        const uint32_t old = fake_reg(f, CAN_CTRL1_OFF);
        if (((old ^ v) & CAN_CTRL1_CLKSRC) != 0u &&
            (fake_reg(f, CAN_MCR_OFF) & CAN_MCR_LPMACK) == 0u) {
            f->violations++;
            v = (v & ~CAN_CTRL1_CLKSRC) | (old & CAN_CTRL1_CLKSRC);
        }
        /* everything but the masks and BOFFREC is freeze-only */
        if (!frozen(f) && (((old ^ v) & ~(CAN_CTRL1_BOFFREC | 0xCC00u | CAN_CTRL1_CLKSRC)) != 0u)) {
            f->violations++;
            return;
        }
        *R(f, CAN_CTRL1_OFF) = v;
        return;
    }
    case CAN_IFLAG1_OFF:
        *R(f, offset) &= ~v;
        return;
    case CAN_ESR1_OFF:
        *R(f, offset) &= ~(v & CAN_ESR1_W1C);
        return;
    case CAN_CBT_OFF:
    case CAN_FDCBT_OFF:
    case CAN_FDCTRL_OFF:
    case CAN_CTRL2_OFF:
        if (!frozen(f)) {
            f->violations++;
            return;
        }
        *R(f, offset) = v;
        return;
    default:
        break;
    }
    if ((offset >= CAN_RXIMR_OFF(0)) && (offset < CAN_RXIMR_OFF(32))) {
        if (!frozen(f)) {
            f->violations++;
            return;
        }
        *R(f, offset) = v;
        return;
    }
    if (mb_of(offset, &n, &w) && (w == 0u)) {
        f->serviced[n] = 0u; /* CPU (re)configured the MB */
    }
    if (offset < CAN_REG_SPAN) {
        *R(f, offset) = v;
    }
}

int32_t fake_receive(fake_flexcan_t *f, const mrobs_can_frame_t *fr)
{
    const uint32_t maxmb = fake_reg(f, CAN_MCR_OFF) & 0x7Fu;
    int32_t target = -1;
    int32_t last_match = -1;
    uint32_t code;
    const uint8_t dlc = mrobs_can_len_to_dlc(fr->len);
    if ((fake_reg(f, CAN_MCR_OFF) & (CAN_MCR_FRZACK | CAN_MCR_MDIS)) != 0u) {
        return -1; /* not on the bus */
    }
    for (uint32_t n = 0u; (n <= maxmb) && (n < FAKE_N_MB); ++n) {
        const uint32_t cs = fake_reg(f, MB_OFF(n));
        const uint32_t mask = fake_reg(f, CAN_RXIMR_OFF(n));
        code = (cs & CAN_CS_CODE_MASK) >> CAN_CS_CODE_SHIFT;
        if ((code != CAN_RX_EMPTY) && (code != CAN_RX_FULL) && (code != CAN_RX_OVERRUN)) {
            continue; /* not an rx MB */
        }
        if ((((fr->id << CAN_ID_STD_SHIFT) ^ fake_reg(f, MB_OFF(n) + 4u)) & mask) != 0u) {
            continue;
        }
        if ((int32_t)n == f->locked_mb) {
            continue; /* a locked MB does not take frames */
        }
        last_match = (int32_t)n;
        if ((code == CAN_RX_EMPTY) || (f->serviced[n] != 0u)) {
            target = (int32_t)n;
            code = CAN_RX_FULL;
            break;
        }
    }
    if (target < 0) {
        if (last_match < 0) {
            return -1;
        }
        target = last_match;
        code = CAN_RX_OVERRUN;
    }
    f->timer = (f->timer + 137u) & 0xFFFFu; /* bus time passes per frame */
    *R(f, MB_OFF(target)) = CAN_CS_CODE(code) | ((uint32_t)dlc << CAN_CS_DLC_SHIFT) |
                            (((fr->flags & MROBS_CAN_FLAG_FD) != 0u) ? CAN_CS_EDL : 0u) |
                            (((fr->flags & MROBS_CAN_FLAG_BRS) != 0u) ? CAN_CS_BRS : 0u) |
                            (f->timer & 0xFFFFu);
    *R(f, MB_OFF(target) + 4u) = (fr->id & 0x7FFu) << CAN_ID_STD_SHIFT;
    for (uint32_t wd = 0u; wd < MROBS_FLEXCAN_MB_PAYLOAD / 4u; ++wd) {
        uint32_t v = 0u;
        for (uint32_t b = 0u; b < 4u; ++b) {
            const uint32_t i = 4u * wd + b;
            v |= ((i < fr->len) ? (uint32_t)fr->data[i] : 0u) << (24u - 8u * b);
        }
        *R(f, MB_OFF(target) + 8u + 4u * wd) = v;
    }
    f->serviced[target] = 0u;
    *R(f, CAN_IFLAG1_OFF) |= 1u << target;
    return target;
}

uint32_t fake_transmit(fake_flexcan_t *f)
{
    uint32_t sent = 0u;
    if (f->bus_off != 0u) {
        return 0u;
    }
    for (;;) {
        int32_t best = -1;
        uint32_t best_id = 0u;
        for (uint32_t n = 0u; n < FAKE_N_MB; ++n) {
            const uint32_t cs = fake_reg(f, MB_OFF(n));
            if (((cs & CAN_CS_CODE_MASK) >> CAN_CS_CODE_SHIFT) == CAN_TX_DATA) {
                const uint32_t id = (fake_reg(f, MB_OFF(n) + 4u) & CAN_ID_STD_MASK) >> CAN_ID_STD_SHIFT;
                if ((best < 0) || (id < best_id)) {
                    best = (int32_t)n;
                    best_id = id;
                }
            }
        }
        if (best < 0) {
            return sent;
        }
        {
            const uint32_t cs = fake_reg(f, MB_OFF(best));
            mrobs_can_frame_t *fr = &f->tx_log[f->tx_count % FAKE_MAX_TX_LOG];
            memset(fr, 0, sizeof(*fr));
            fr->id = best_id;
            fr->len = mrobs_can_dlc_to_len((uint8_t)((cs & CAN_CS_DLC_MASK) >> CAN_CS_DLC_SHIFT));
            fr->flags = (uint8_t)((((cs & CAN_CS_EDL) != 0u) ? MROBS_CAN_FLAG_FD : 0u) |
                                  (((cs & CAN_CS_BRS) != 0u) ? MROBS_CAN_FLAG_BRS : 0u));
            for (uint32_t i = 0u; i < fr->len && i < MROBS_FLEXCAN_MB_PAYLOAD; ++i) {
                fr->data[i] = (uint8_t)(fake_reg(f, MB_OFF(best) + 8u + 4u * (i / 4u)) >>
                                        (24u - 8u * (i % 4u)));
            }
            f->tx_count++;
            *R(f, MB_OFF(best)) = (cs & ~CAN_CS_CODE_MASK) | CAN_CS_CODE(CAN_TX_INACTIVE);
            *R(f, CAN_IFLAG1_OFF) |= 1u << best;
            ++sent;
        }
    }
}

void fake_bus_off(fake_flexcan_t *f)
{
    f->bus_off = 1u;
    *R(f, CAN_ESR1_OFF) = (fake_reg(f, CAN_ESR1_OFF) & ~CAN_ESR1_FLTCONF_MASK) |
                          CAN_ESR1_FLTCONF_BUSOFF | CAN_ESR1_BOFFINT;
    *R(f, CAN_ECR_OFF) = 0xFFu; /* TX error counter beyond 255 */
}

void fake_tick(fake_flexcan_t *f)
{
    if ((f->bus_off != 0u) && ((fake_reg(f, CAN_CTRL1_OFF) & CAN_CTRL1_BOFFREC) == 0u)) {
        f->bus_off = 0u;
        *R(f, CAN_ESR1_OFF) =
            (fake_reg(f, CAN_ESR1_OFF) & ~CAN_ESR1_FLTCONF_MASK) | CAN_ESR1_BOFFDONEINT;
        *R(f, CAN_ECR_OFF) = 0u;
    }
}
