/* FlexCAN (S32K144 CAN0) CAN FD driver, register level, polled. See mrobs/flexcan.h. */
#include "mrobs/flexcan.h"

#include <stddef.h>

#include "mrobs/reg_access.h"
#include "mrobs/s32k144_regs.h"

#define RD(dev, off) MROBS_REG_RD((dev)->cfg.base, (off))
#define WR(dev, off, v) MROBS_REG_WR((dev)->cfg.base, (off), (v))

const mrobs_flexcan_timing_t mrobs_flexcan_timing_80mhz_500k_2m = {
    80000000u,
    {2u, 46u, 17u, 16u, 16u}, /* 1 + 46 + 17 + 16 = 80 tq, sample point 64/80 */
    {2u, 7u, 7u, 5u, 5u},     /* 1 + 7 + 7 + 5 = 20 tq, sample point 15/20 */
};

static uint32_t sat_inc(uint32_t c)
{
    return (c == UINT32_MAX) ? c : (c + 1u);
}

uint32_t mrobs_flexcan_mb_offset(uint32_t n)
{
    return CAN_RAM_OFF + n * MROBS_FLEXCAN_MB_BYTES;
}

static int32_t in(uint32_t v, uint32_t lo, uint32_t hi)
{
    return ((v >= lo) && (v <= hi)) ? 1 : 0;
}

int32_t mrobs_flexcan_timing_check(const mrobs_flexcan_timing_t *t, uint32_t *nominal_bps, uint32_t *data_bps,
                                   uint32_t *nominal_sp_permille, uint32_t *data_sp_permille)
{
    uint32_t n_tq;
    uint32_t d_tq;
    if (t == NULL) {
        return MROBS_FLEXCAN_ERR_TIMING;
    }
    /* CBT field ranges (value = field + 1) and the protocol's 8..129 tq per bit */
    if (!in(t->nominal.presdiv, 1u, 1024u) || !in(t->nominal.propseg, 1u, 64u) ||
        !in(t->nominal.pseg1, 1u, 32u) || !in(t->nominal.pseg2, 2u, 32u) || !in(t->nominal.rjw, 1u, 32u) ||
        (t->nominal.rjw > t->nominal.pseg2)) {
        return MROBS_FLEXCAN_ERR_TIMING;
    }
    /* FDCBT: FPROPSEG = field (0..31), FPSEG1/FPSEG2/FRJW = field + 1 (3 bits) */
    if (!in(t->data.presdiv, 1u, 1024u) || !in(t->data.propseg, 0u, 31u) || !in(t->data.pseg1, 1u, 8u) ||
        !in(t->data.pseg2, 2u, 8u) || !in(t->data.rjw, 1u, 8u) || (t->data.rjw > t->data.pseg2)) {
        return MROBS_FLEXCAN_ERR_TIMING;
    }
    n_tq = 1u + t->nominal.propseg + t->nominal.pseg1 + t->nominal.pseg2;
    d_tq = 1u + t->data.propseg + t->data.pseg1 + t->data.pseg2;
    if (!in(n_tq, 8u, 129u) || !in(d_tq, 5u, 48u) || (t->pe_clock_hz == 0u)) {
        return MROBS_FLEXCAN_ERR_TIMING;
    }
    /* transceiver delay compensation offset (PE clocks to the data-phase sample point), 5 bits */
    if ((1u + t->data.propseg + t->data.pseg1) * t->data.presdiv > 31u) {
        return MROBS_FLEXCAN_ERR_TIMING;
    }
    if (nominal_bps != NULL) {
        *nominal_bps = t->pe_clock_hz / (t->nominal.presdiv * n_tq);
    }
    if (data_bps != NULL) {
        *data_bps = t->pe_clock_hz / (t->data.presdiv * d_tq);
    }
    if (nominal_sp_permille != NULL) {
        *nominal_sp_permille = (1000u * (1u + t->nominal.propseg + t->nominal.pseg1)) / n_tq;
    }
    if (data_sp_permille != NULL) {
        *data_sp_permille = (1000u * (1u + t->data.propseg + t->data.pseg1)) / d_tq;
    }
    return MROBS_FLEXCAN_OK;
}

/* Wait until (reg & mask) == want, at most MROBS_FLEXCAN_WAIT_LOOPS reads. 0 on success. */
static int32_t wait_bits(const mrobs_flexcan_t *dev, uint32_t off, uint32_t mask, uint32_t want)
{
    for (uint32_t i = 0u; i < MROBS_FLEXCAN_WAIT_LOOPS; ++i) {
        if ((RD(dev, off) & mask) == want) {
            return 0;
        }
    }
    return -1;
}

static void write_payload(mrobs_flexcan_t *dev, uint32_t mb_off, const uint8_t *data, uint32_t len)
{
    /* payload words are big-endian: byte 0 in bits 31..24 */
    for (uint32_t w = 0u; w < (len + 3u) / 4u; ++w) {
        uint32_t v = 0u;
        for (uint32_t b = 0u; b < 4u; ++b) {
            const uint32_t i = 4u * w + b;
            v |= ((i < len) ? (uint32_t)data[i] : 0u) << (24u - 8u * b);
        }
        WR(dev, mb_off + 8u + 4u * w, v);
    }
}

static void read_payload(const mrobs_flexcan_t *dev, uint32_t mb_off, uint8_t *data, uint32_t len)
{
    for (uint32_t w = 0u; w < (len + 3u) / 4u; ++w) {
        const uint32_t v = RD(dev, mb_off + 8u + 4u * w);
        for (uint32_t b = 0u; b < 4u; ++b) {
            const uint32_t i = 4u * w + b;
            if (i < len) {
                data[i] = (uint8_t)(v >> (24u - 8u * b));
            }
        }
    }
}

int32_t mrobs_flexcan_init(mrobs_flexcan_t *dev, const mrobs_flexcan_config_t *cfg)
{
    const mrobs_flexcan_timing_t *t;
    uint32_t mcr;
    if ((dev == NULL) || (cfg == NULL)) {
        return MROBS_FLEXCAN_ERR_ARG;
    }
    dev->cfg = *cfg;
    dev->started = 0;
    dev->bus_off = 0;
    dev->bus_off_since_ms = 0u;
    dev->recovery_enabled = 0u;
    dev->rx_frames = 0u;
    dev->rx_overruns = 0u;
    dev->tx_frames = 0u;
    dev->tx_busy = 0u;
    dev->tx_bus_off_drops = 0u;
    dev->bus_off_events = 0u;
    t = &dev->cfg.timing;
    if (mrobs_flexcan_timing_check(t, NULL, NULL, NULL, NULL) != MROBS_FLEXCAN_OK) {
        return MROBS_FLEXCAN_ERR_TIMING;
    }
    for (uint32_t k = 0u; k < MROBS_FLEXCAN_N_RX_IDS; ++k) {
        if (dev->cfg.rx_ids[k] > 0x7FFu) {
            return MROBS_FLEXCAN_ERR_ARG;
        }
    }
    /* 1. The clock source may only change while the module is disabled (MDIS, LPMACK set). */
    WR(dev, CAN_MCR_OFF, RD(dev, CAN_MCR_OFF) | CAN_MCR_MDIS);
    if (wait_bits(dev, CAN_MCR_OFF, CAN_MCR_LPMACK, CAN_MCR_LPMACK) != 0) {
        return MROBS_FLEXCAN_ERR_LPM;
    }
    WR(dev, CAN_CTRL1_OFF, RD(dev, CAN_CTRL1_OFF) | CAN_CTRL1_CLKSRC);
    /* 2. Enable, and request freeze mode (FRZ + HALT) for the configuration. */
    WR(dev, CAN_MCR_OFF, (RD(dev, CAN_MCR_OFF) & ~CAN_MCR_MDIS) | CAN_MCR_FRZ | CAN_MCR_HALT);
    if (wait_bits(dev, CAN_MCR_OFF, CAN_MCR_LPMACK, 0u) != 0) {
        return MROBS_FLEXCAN_ERR_LPM;
    }
    if (wait_bits(dev, CAN_MCR_OFF, CAN_MCR_FRZACK, CAN_MCR_FRZACK) != 0) {
        return MROBS_FLEXCAN_ERR_FREEZE;
    }
    /* 3. CAN FD with BRS, ISO CRC, 32-byte MBs, individual masks, no self reception. */
    mcr = RD(dev, CAN_MCR_OFF);
    mcr &= ~(CAN_MCR_MAXMB(0x7Fu) | CAN_MCR_RFEN); /* SUPV (reset 1) stays: supervisor-only access */
    mcr |= CAN_MCR_FDEN | CAN_MCR_IRMQ | CAN_MCR_SRXDIS | CAN_MCR_MAXMB(MROBS_FLEXCAN_LAST_MB);
    WR(dev, CAN_MCR_OFF, mcr);
    WR(dev, CAN_CBT_OFF,
       CAN_CBT_BTF | CAN_CBT_EPRESDIV(t->nominal.presdiv - 1u) | CAN_CBT_ERJW(t->nominal.rjw - 1u) |
           CAN_CBT_EPROPSEG(t->nominal.propseg - 1u) | CAN_CBT_EPSEG1(t->nominal.pseg1 - 1u) |
           CAN_CBT_EPSEG2(t->nominal.pseg2 - 1u));
    WR(dev, CAN_FDCBT_OFF,
       CAN_FDCBT_FPRESDIV(t->data.presdiv - 1u) | CAN_FDCBT_FRJW(t->data.rjw - 1u) |
           CAN_FDCBT_FPROPSEG(t->data.propseg) | CAN_FDCBT_FPSEG1(t->data.pseg1 - 1u) |
           CAN_FDCBT_FPSEG2(t->data.pseg2 - 1u));
    WR(dev, CAN_FDCTRL_OFF,
       CAN_FDCTRL_FDRATE | CAN_FDCTRL_MBDSR0(2u) | CAN_FDCTRL_TDCEN |
           CAN_FDCTRL_TDCOFF((1u + t->data.propseg + t->data.pseg1) * t->data.presdiv));
    WR(dev, CAN_CTRL2_OFF, RD(dev, CAN_CTRL2_OFF) | CAN_CTRL2_ISOCANFDEN);
    /* manual bus-off recovery: the driver decides when the node may come back */
    WR(dev, CAN_CTRL1_OFF, RD(dev, CAN_CTRL1_OFF) | CAN_CTRL1_BOFFREC);
    /* 4. Message buffers: clear the whole RAM (its reset content is undefined), then rx MBs. */
    for (uint32_t off = 0u; off < CAN_RAM_BYTES; off += 4u) {
        WR(dev, CAN_RAM_OFF + off, 0u);
    }
    for (uint32_t k = 0u; k < MROBS_FLEXCAN_N_RX_IDS; ++k) {
        for (uint32_t j = 0u; j < MROBS_FLEXCAN_RX_MB_PER_ID; ++j) {
            const uint32_t n = k * MROBS_FLEXCAN_RX_MB_PER_ID + j;
            WR(dev, CAN_RXIMR_OFF(n), CAN_ID_STD_MASK); /* exact 11-bit match */
            WR(dev, mrobs_flexcan_mb_offset(n) + 4u, dev->cfg.rx_ids[k] << CAN_ID_STD_SHIFT);
            WR(dev, mrobs_flexcan_mb_offset(n), CAN_CS_CODE(CAN_RX_EMPTY));
        }
    }
    for (uint32_t k = 0u; k < MROBS_FLEXCAN_N_TX_IDS; ++k) {
        WR(dev, mrobs_flexcan_mb_offset(MROBS_FLEXCAN_TX_MB0 + k), CAN_CS_CODE(CAN_TX_INACTIVE));
    }
    WR(dev, CAN_IMASK1_OFF, 0u);          /* polled: no interrupts */
    WR(dev, CAN_IFLAG1_OFF, 0xFFFFFFFFu); /* w1c: drop stale flags */
    WR(dev, CAN_ESR1_OFF, CAN_ESR1_W1C);
    /* 5. Leave freeze; the module synchronises to the bus (NOTRDY clears). */
    WR(dev, CAN_MCR_OFF, RD(dev, CAN_MCR_OFF) & ~(CAN_MCR_HALT | CAN_MCR_FRZ));
    if (wait_bits(dev, CAN_MCR_OFF, CAN_MCR_FRZACK, 0u) != 0) {
        return MROBS_FLEXCAN_ERR_START;
    }
    if (wait_bits(dev, CAN_MCR_OFF, CAN_MCR_NOTRDY, 0u) != 0) {
        return MROBS_FLEXCAN_ERR_START;
    }
    dev->started = 1;
    return MROBS_FLEXCAN_OK;
}

int32_t mrobs_flexcan_rx(mrobs_flexcan_t *dev, mrobs_can_frame_t *f)
{
    const uint32_t n_rx = MROBS_FLEXCAN_N_RX_IDS * MROBS_FLEXCAN_RX_MB_PER_ID;
    uint32_t flags;
    uint32_t now;
    uint32_t best = n_rx;
    uint32_t best_age = 0u;
    uint32_t cs;
    uint32_t id;
    uint32_t code;
    if ((dev == NULL) || (f == NULL)) {
        return MROBS_FLEXCAN_ERR_ARG;
    }
    if (dev->started == 0) {
        return MROBS_FLEXCAN_NOT_STARTED;
    }
    flags = RD(dev, CAN_IFLAG1_OFF) & ((1u << n_rx) - 1u);
    if (flags == 0u) {
        return 0;
    }
    /* oldest first: age = free-running timer - the MB's time stamp (16 bits, wraps). Reading
     * a C/S word locks that MB (and unlocks the one locked before); the TIMER read at the end
     * of the read sequence unlocks the last one. */
    now = RD(dev, CAN_TIMER_OFF) & 0xFFFFu;
    for (uint32_t n = 0u; n < n_rx; ++n) {
        if ((flags & (1u << n)) != 0u) {
            const uint32_t ts = RD(dev, mrobs_flexcan_mb_offset(n)) & CAN_CS_TIMESTAMP_MASK;
            const uint32_t age = (now - ts) & 0xFFFFu;
            if ((best == n_rx) || (age > best_age)) {
                best = n;
                best_age = age;
            }
        }
    }
    /* read sequence (RM "Reception"): C/S (lock), ID, payload, then TIMER (unlock), clear flag */
    cs = RD(dev, mrobs_flexcan_mb_offset(best));
    code = (cs & CAN_CS_CODE_MASK) >> CAN_CS_CODE_SHIFT;
    if ((code & CAN_RX_BUSY_BIT) != 0u) {
        (void)RD(dev, CAN_TIMER_OFF); /* being written by the controller: retry next poll */
        return 0;
    }
    id = RD(dev, mrobs_flexcan_mb_offset(best) + 4u);
    f->id = (id & CAN_ID_STD_MASK) >> CAN_ID_STD_SHIFT;
    f->len = mrobs_can_dlc_to_len((uint8_t)((cs & CAN_CS_DLC_MASK) >> CAN_CS_DLC_SHIFT));
    if (f->len > MROBS_FLEXCAN_MB_PAYLOAD) {
        f->len = (uint8_t)MROBS_FLEXCAN_MB_PAYLOAD; /* the MB holds no more */
    }
    f->flags = (uint8_t)((((cs & CAN_CS_EDL) != 0u) ? MROBS_CAN_FLAG_FD : 0u) |
                         (((cs & CAN_CS_BRS) != 0u) ? MROBS_CAN_FLAG_BRS : 0u) |
                         (((cs & CAN_CS_ESI) != 0u) ? MROBS_CAN_FLAG_ESI : 0u));
    read_payload(dev, mrobs_flexcan_mb_offset(best), f->data, f->len);
    (void)RD(dev, CAN_TIMER_OFF);
    WR(dev, CAN_IFLAG1_OFF, 1u << best);
    if (code == CAN_RX_OVERRUN) {
        dev->rx_overruns = sat_inc(dev->rx_overruns);
    }
    if ((code != CAN_RX_FULL) && (code != CAN_RX_OVERRUN)) {
        return 0; /* flag without a frame (should not happen): nothing to deliver */
    }
    dev->rx_frames = sat_inc(dev->rx_frames);
    return 1;
}

int32_t mrobs_flexcan_tx(mrobs_flexcan_t *dev, const mrobs_can_frame_t *f)
{
    uint32_t mb = 0u;
    uint32_t off;
    uint32_t k;
    uint32_t cs;
    uint8_t dlc;
    if ((dev == NULL) || (f == NULL)) {
        return MROBS_FLEXCAN_ERR_ARG;
    }
    if (dev->started == 0) {
        return MROBS_FLEXCAN_NOT_STARTED;
    }
    for (k = 0u; k < MROBS_FLEXCAN_N_TX_IDS; ++k) {
        if (dev->cfg.tx_ids[k] == f->id) {
            mb = MROBS_FLEXCAN_TX_MB0 + k;
            break;
        }
    }
    dlc = mrobs_can_len_to_dlc(f->len);
    if ((k == MROBS_FLEXCAN_N_TX_IDS) || (f->len > MROBS_FLEXCAN_MB_PAYLOAD) ||
        (mrobs_can_dlc_to_len(dlc) != f->len) || (f->id > 0x7FFu)) {
        return MROBS_FLEXCAN_TX_BAD_FRAME;
    }
    if (dev->bus_off != 0) {
        dev->tx_bus_off_drops = sat_inc(dev->tx_bus_off_drops);
        return MROBS_FLEXCAN_TX_BUS_OFF;
    }
    off = mrobs_flexcan_mb_offset(mb);
    if (((RD(dev, off) & CAN_CS_CODE_MASK) >> CAN_CS_CODE_SHIFT) == CAN_TX_DATA) {
        dev->tx_busy = sat_inc(dev->tx_busy);
        return MROBS_FLEXCAN_TX_BUSY;
    }
    /* transmit sequence (RM "Transmission"): clear flag, CODE INACTIVE, ID, payload, C/S */
    WR(dev, CAN_IFLAG1_OFF, 1u << mb);
    WR(dev, off, CAN_CS_CODE(CAN_TX_INACTIVE));
    WR(dev, off + 4u, (f->id & 0x7FFu) << CAN_ID_STD_SHIFT);
    write_payload(dev, off, f->data, f->len);
    cs = CAN_CS_CODE(CAN_TX_DATA) | ((uint32_t)dlc << CAN_CS_DLC_SHIFT) | CAN_CS_SRR;
    if ((f->flags & MROBS_CAN_FLAG_FD) != 0u) {
        cs |= CAN_CS_EDL;
        if ((f->flags & MROBS_CAN_FLAG_BRS) != 0u) {
            cs |= CAN_CS_BRS;
        }
    }
    WR(dev, off, cs);
    dev->tx_frames = sat_inc(dev->tx_frames);
    return MROBS_FLEXCAN_OK;
}

void mrobs_flexcan_poll_status(mrobs_flexcan_t *dev, uint32_t now_ms)
{
    uint32_t esr1;
    uint32_t fltconf;
    if ((dev == NULL) || (dev->started == 0)) {
        return;
    }
    esr1 = RD(dev, CAN_ESR1_OFF);
    fltconf = esr1 & CAN_ESR1_FLTCONF_MASK;
    if ((esr1 & CAN_ESR1_W1C) != 0u) {
        WR(dev, CAN_ESR1_OFF, esr1 & CAN_ESR1_W1C);
    }
    if (dev->bus_off == 0) {
        if (((fltconf & CAN_ESR1_FLTCONF_BUSOFF) != 0u) || ((esr1 & CAN_ESR1_BOFFINT) != 0u)) {
            dev->bus_off = 1;
            dev->bus_off_since_ms = now_ms;
            dev->recovery_enabled = 0u;
            dev->bus_off_events = sat_inc(dev->bus_off_events);
        }
        return;
    }
    if (dev->recovery_enabled == 0u) {
        if ((now_ms - dev->bus_off_since_ms) >= dev->cfg.busoff_recovery_ms) {
            /* BOFFREC is writable outside freeze mode: release the controller's recovery */
            WR(dev, CAN_CTRL1_OFF, RD(dev, CAN_CTRL1_OFF) & ~CAN_CTRL1_BOFFREC);
            dev->recovery_enabled = 1u;
        }
        return;
    }
    if ((fltconf & CAN_ESR1_FLTCONF_BUSOFF) == 0u) {
        /* recovered (error active or passive): re-arm manual recovery, allow tx */
        WR(dev, CAN_CTRL1_OFF, RD(dev, CAN_CTRL1_OFF) | CAN_CTRL1_BOFFREC);
        dev->bus_off = 0;
        dev->recovery_enabled = 0u;
    }
}
