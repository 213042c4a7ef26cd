/*
 * The S32K144 FlexCAN driver (firmware/port/cortex-m4f/src/flexcan.c, compiled with
 * MROBS_REG_FAKE) against the register fake (flexcan_fake.c): init order and register values,
 * filters, reception order, overrun, FD flags and payload byte order, tx mailbox handling,
 * bus-off handling, and the ECU application running on the driver through its port.
 * Register encodings are computed here from the reference-manual field definitions, not
 * copied from the driver.
 */
#include <stdio.h>
#include <string.h>

#include "flexcan_fake.h"
#include "mrobs/app.h"
#include "mrobs/can_msgs.h"
#include "mrobs/ecu_port.h"
#include "mrobs/flexcan.h"
#include "test_gain_table.h"

static int g_fail;
#define CHECK(cond)                                                                                \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                                 \
            ++g_fail;                                                                              \
        }                                                                                          \
    } while (0)

static fake_flexcan_t g_fake;
static mrobs_flexcan_t g_dev;

static int32_t start(void)
{
    mrobs_flexcan_config_t cfg;
    fake_reset(&g_fake);
    mrobs_s32k_can_config(&cfg, fake_base(&g_fake));
    return mrobs_flexcan_init(&g_dev, &cfg);
}

static mrobs_can_frame_t frame(uint32_t id, uint8_t len, uint8_t seed)
{
    mrobs_can_frame_t f;
    memset(&f, 0, sizeof(f));
    f.id = id;
    f.len = len;
    f.flags = MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS;
    for (uint8_t i = 0; i < len; ++i) {
        f.data[i] = (uint8_t)(seed * 31u + i * 7u + 1u);
    }
    return f;
}

static int same(const mrobs_can_frame_t *a, const mrobs_can_frame_t *b)
{
    return a->id == b->id && a->len == b->len && a->flags == b->flags &&
           memcmp(a->data, b->data, a->len) == 0;
}

static void test_timing(void)
{
    uint32_t nb = 0, db = 0, nsp = 0, dsp = 0;
    mrobs_flexcan_timing_t t = mrobs_flexcan_timing_80mhz_500k_2m;
    CHECK(mrobs_flexcan_timing_check(&t, &nb, &db, &nsp, &dsp) == MROBS_FLEXCAN_OK);
    /* the bit rates the DBC declares, exactly */
    CHECK(nb == MROBS_CAN_NOMINAL_BITRATE_BPS);
    CHECK(db == MROBS_CAN_DATA_BITRATE_BPS);
    CHECK(80000000u % (t.nominal.presdiv * nb) == 0u);
    CHECK(nsp == 800u); /* CiA 601-3 recommends 80 % for the arbitration phase */
    CHECK(dsp == 750u);
    t.data.pseg1 = 9u; /* FPSEG1 has 3 bits: 1..8 tq */
    CHECK(mrobs_flexcan_timing_check(&t, NULL, NULL, NULL, NULL) == MROBS_FLEXCAN_ERR_TIMING);
    t = mrobs_flexcan_timing_80mhz_500k_2m;
    t.nominal.rjw = 17u; /* RJW > PSEG2 */
    CHECK(mrobs_flexcan_timing_check(&t, NULL, NULL, NULL, NULL) == MROBS_FLEXCAN_ERR_TIMING);
    CHECK(mrobs_flexcan_timing_check(NULL, NULL, NULL, NULL, NULL) == MROBS_FLEXCAN_ERR_TIMING);
}

static void test_init_registers(void)
{
    uint32_t mcr;
    CHECK(start() == MROBS_FLEXCAN_OK);
    CHECK(g_fake.violations == 0u); /* every write happened in a mode that allows it */
    mcr = fake_reg(&g_fake, CAN_MCR_OFF);
    CHECK((mcr & (CAN_MCR_MDIS | CAN_MCR_FRZ | CAN_MCR_HALT | CAN_MCR_FRZACK | CAN_MCR_NOTRDY)) == 0u);
    CHECK((mcr & CAN_MCR_FDEN) && (mcr & CAN_MCR_IRMQ) && (mcr & CAN_MCR_SRXDIS));
    CHECK((mcr & CAN_MCR_RFEN) == 0u); /* legacy Rx FIFO cannot be used with CAN FD */
    CHECK((mcr & CAN_MCR_SUPV) != 0u); /* registers stay supervisor-only (reset value kept) */
    CHECK((mcr & 0x7Fu) == 11u);       /* 12 MBs of 40 bytes in 512 bytes */
    /* CBT: BTF | EPRESDIV 1 (/2) | ERJW 15 | EPROPSEG 45 | EPSEG1 16 | EPSEG2 15 */
    CHECK(fake_reg(&g_fake, CAN_CBT_OFF) ==
          ((1u << 31) | (1u << 21) | (15u << 16) | (45u << 10) | (16u << 5) | 15u));
    /* FDCBT: FPRESDIV 1 | FRJW 4 | FPROPSEG 7 | FPSEG1 6 | FPSEG2 4 */
    CHECK(fake_reg(&g_fake, CAN_FDCBT_OFF) ==
          ((1u << 20) | (4u << 16) | (7u << 10) | (6u << 5) | 4u));
    /* FDCTRL: FDRATE | MBDSR0 = 2 (32 bytes) | TDCEN | TDCOFF 30 PE clocks = 15 tq x 2 */
    CHECK(fake_reg(&g_fake, CAN_FDCTRL_OFF) == ((1u << 31) | (2u << 16) | (1u << 15) | (30u << 8)));
    CHECK(fake_reg(&g_fake, CAN_CTRL2_OFF) & CAN_CTRL2_ISOCANFDEN);
    CHECK(fake_reg(&g_fake, CAN_CTRL1_OFF) & CAN_CTRL1_CLKSRC);
    CHECK(fake_reg(&g_fake, CAN_CTRL1_OFF) & CAN_CTRL1_BOFFREC);
    CHECK(fake_reg(&g_fake, CAN_IMASK1_OFF) == 0u);
    for (uint32_t n = 0u; n < 6u; ++n) {
        static const uint32_t ids[3] = {0x100u, 0x101u, 0x108u};
        CHECK(fake_reg(&g_fake, CAN_RXIMR_OFF(n)) == (0x7FFu << 18));
        CHECK(fake_reg(&g_fake, mrobs_flexcan_mb_offset(n) + 4u) == (ids[n / 2u] << 18));
        CHECK(fake_reg(&g_fake, mrobs_flexcan_mb_offset(n)) == (0x4u << 24)); /* EMPTY */
    }
    CHECK(fake_reg(&g_fake, mrobs_flexcan_mb_offset(8)) == (0x8u << 24)); /* tx INACTIVE */
    CHECK(fake_reg(&g_fake, mrobs_flexcan_mb_offset(11) + 12u) == 0u);    /* RAM cleared */
}

static void test_init_failures(void)
{
    mrobs_flexcan_config_t cfg;
    mrobs_can_frame_t f = frame(0x110u, 8u, 1u);
    fake_reset(&g_fake);
    g_fake.freeze_stuck = 1u;
    mrobs_s32k_can_config(&cfg, fake_base(&g_fake));
    CHECK(mrobs_flexcan_init(&g_dev, &cfg) == MROBS_FLEXCAN_ERR_FREEZE);
    CHECK(mrobs_flexcan_rx(&g_dev, &f) == MROBS_FLEXCAN_NOT_STARTED);
    CHECK(mrobs_flexcan_tx(&g_dev, &f) == MROBS_FLEXCAN_NOT_STARTED);
    fake_reset(&g_fake);
    cfg.timing.data.pseg2 = 1u;
    CHECK(mrobs_flexcan_init(&g_dev, &cfg) == MROBS_FLEXCAN_ERR_TIMING);
    CHECK(g_fake.writes == 0u); /* rejected before touching the hardware */
    CHECK(mrobs_flexcan_init(NULL, &cfg) == MROBS_FLEXCAN_ERR_ARG);
}

static void test_rx(void)
{
    mrobs_can_frame_t in, out;
    CHECK(start() == MROBS_FLEXCAN_OK);
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 0);
    /* filter: only the three input ids are stored */
    in = frame(0x110u, 8u, 1u);
    CHECK(fake_receive(&g_fake, &in) == -1);
    in = frame(0x102u, 4u, 1u);
    CHECK(fake_receive(&g_fake, &in) == -1);
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 0);
    /* each id, FD + BRS, payload byte order (big-endian words in the MB) */
    {
        const uint32_t ids[3] = {0x100u, 0x101u, 0x108u};
        for (uint32_t k = 0; k < 3u; ++k) {
            in = frame(ids[k], 4u, (uint8_t)(10u + k));
            CHECK(fake_receive(&g_fake, &in) == (int32_t)(2u * k));
            CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1);
            CHECK(same(&in, &out));
        }
    }
    /* classic (non-FD) frame: flags clear */
    in = frame(0x100u, 4u, 3u);
    in.flags = 0u;
    CHECK(fake_receive(&g_fake, &in) >= 0);
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1 && same(&in, &out));
    /* 32-byte payload (largest MB size) survives the word packing */
    in = frame(0x108u, 32u, 9u);
    CHECK(fake_receive(&g_fake, &in) >= 0);
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1 && same(&in, &out));
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 0);
    CHECK(g_dev.rx_frames == 5u);
}

static void test_rx_order_and_overrun(void)
{
    mrobs_can_frame_t a = frame(0x100u, 4u, 1u), b = frame(0x100u, 4u, 2u),
                      c = frame(0x100u, 4u, 3u), out;
    CHECK(start() == MROBS_FLEXCAN_OK);
    /* two frames of one id before a poll: both kept (2 MBs), returned in arrival order */
    CHECK(fake_receive(&g_fake, &a) == 0);
    CHECK(fake_receive(&g_fake, &b) == 1);
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1 && same(&out, &a));
    /* MB0 is free again and gets c: now MB1 (b) is older than MB0 (c) */
    CHECK(fake_receive(&g_fake, &c) == 0);
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1 && same(&out, &b));
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1 && same(&out, &c));
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 0);
    CHECK(g_dev.rx_overruns == 0u);
    /* three before a poll: the third overwrites MB1 (OVERRUN) - oldest kept, newest kept */
    CHECK(fake_receive(&g_fake, &a) == 0);
    CHECK(fake_receive(&g_fake, &b) == 1);
    CHECK(fake_receive(&g_fake, &c) == 1);
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1 && same(&out, &a));
    CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1 && same(&out, &c));
    CHECK(g_dev.rx_overruns == 1u);
    /* other ids are unaffected by one id's burst */
    {
        mrobs_can_frame_t u = frame(0x101u, 4u, 7u);
        CHECK(fake_receive(&g_fake, &a) == 0);
        CHECK(fake_receive(&g_fake, &u) == 2);
        CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1 && same(&out, &a));
        CHECK(mrobs_flexcan_rx(&g_dev, &out) == 1 && same(&out, &u));
    }
    CHECK(g_fake.locked_mb == -1); /* the read sequence always ends unlocked */
}

static void test_tx(void)
{
    mrobs_can_frame_t o = frame(0x110u, 8u, 4u), d = frame(0x610u, 32u, 5u);
    CHECK(start() == MROBS_FLEXCAN_OK);
    CHECK(mrobs_flexcan_tx(&g_dev, &o) == MROBS_FLEXCAN_OK);
    {
        const uint32_t cs = fake_reg(&g_fake, mrobs_flexcan_mb_offset(8));
        CHECK(((cs >> 24) & 0xFu) == 0xCu);  /* DATA */
        CHECK(((cs >> 16) & 0xFu) == 8u);    /* DLC */
        CHECK((cs & (1u << 31)) && (cs & (1u << 30))); /* EDL, BRS */
    }
    /* the id's MB still pending: not queued, counted; other id goes to its own MB */
    CHECK(mrobs_flexcan_tx(&g_dev, &o) == MROBS_FLEXCAN_TX_BUSY);
    CHECK(g_dev.tx_busy == 1u);
    CHECK(mrobs_flexcan_tx(&g_dev, &d) == MROBS_FLEXCAN_OK);
    CHECK(((fake_reg(&g_fake, mrobs_flexcan_mb_offset(9)) >> 16) & 0xFu) == 13u); /* 32 bytes */
    CHECK(fake_transmit(&g_fake) == 2u);
    CHECK(same(&g_fake.tx_log[0], &o)); /* lower id first */
    CHECK(same(&g_fake.tx_log[1], &d));
    CHECK(mrobs_flexcan_tx(&g_dev, &o) == MROBS_FLEXCAN_OK);
    /* bad frames */
    {
        mrobs_can_frame_t bad = frame(0x123u, 8u, 0u);
        CHECK(mrobs_flexcan_tx(&g_dev, &bad) == MROBS_FLEXCAN_TX_BAD_FRAME);
        bad = frame(0x610u, 48u, 0u);
        CHECK(mrobs_flexcan_tx(&g_dev, &bad) == MROBS_FLEXCAN_TX_BAD_FRAME);
        bad = frame(0x610u, 10u, 0u); /* not a CAN FD length */
        CHECK(mrobs_flexcan_tx(&g_dev, &bad) == MROBS_FLEXCAN_TX_BAD_FRAME);
    }
    CHECK(g_fake.violations == 0u);
}

static void test_bus_off(void)
{
    mrobs_can_frame_t o = frame(0x110u, 8u, 4u);
    CHECK(start() == MROBS_FLEXCAN_OK);
    mrobs_flexcan_poll_status(&g_dev, 0u);
    CHECK(g_dev.bus_off == 0);
    fake_bus_off(&g_fake);
    mrobs_flexcan_poll_status(&g_dev, 1000u);
    CHECK(g_dev.bus_off == 1 && g_dev.bus_off_events == 1u);
    CHECK((fake_reg(&g_fake, CAN_ESR1_OFF) & CAN_ESR1_BOFFINT) == 0u); /* w1c'd */
    CHECK(mrobs_flexcan_tx(&g_dev, &o) == MROBS_FLEXCAN_TX_BUS_OFF);
    /* hold-off: recovery stays blocked (BOFFREC set) for 100 ms */
    mrobs_flexcan_poll_status(&g_dev, 1099u);
    CHECK(fake_reg(&g_fake, CAN_CTRL1_OFF) & CAN_CTRL1_BOFFREC);
    fake_tick(&g_fake);
    CHECK(g_fake.bus_off == 1u);
    mrobs_flexcan_poll_status(&g_dev, 1100u);
    CHECK((fake_reg(&g_fake, CAN_CTRL1_OFF) & CAN_CTRL1_BOFFREC) == 0u);
    CHECK(mrobs_flexcan_tx(&g_dev, &o) == MROBS_FLEXCAN_TX_BUS_OFF); /* not yet recovered */
    fake_tick(&g_fake); /* the controller saw 128 x 11 recessive bits */
    mrobs_flexcan_poll_status(&g_dev, 1101u);
    CHECK(g_dev.bus_off == 0);
    CHECK(fake_reg(&g_fake, CAN_CTRL1_OFF) & CAN_CTRL1_BOFFREC); /* re-armed */
    CHECK(mrobs_flexcan_tx(&g_dev, &o) == MROBS_FLEXCAN_OK);
    CHECK(g_dev.tx_bus_off_drops == 2u);
    CHECK(g_fake.violations == 0u);
}

/* ---- the ECU application on the driver ----------------------------------------------------- */
static uint32_t g_clock_us;
static uint32_t clock_us(void)
{
    return g_clock_us;
}

static void test_app_on_driver(void)
{
    static mrobs_app_t app;
    static mrobs_gain_table_t table;
    mrobs_s32k_port_t ctx;
    mrobs_app_port_t port;
    mrobs_e2e_tx_t tx[3] = {{0}, {0}, {0}};
    mrobs_e2e_rx_t out_rx;
    uint32_t outputs = 0u;
    CHECK(start() == MROBS_FLEXCAN_OK);
    test_gain_table_make(&table);
    g_clock_us = 1000u;
    CHECK(mrobs_app_init(&app, &table, NULL, g_clock_us) == MROBS_OK);
    mrobs_e2e_rx_init(&out_rx, g_clock_us);
    ctx.can = &g_dev;
    ctx.clock_us = clock_us;
    mrobs_s32k_port_bind(&port, &ctx);
    for (uint32_t k = 0u; k < 300u; ++k) {
        mrobs_can_frame_t f;
        const mrobs_e2e_config_t *cfgs[3] = {&mrobs_can_e2e_damper_current_cmd,
                                             &mrobs_can_e2e_accel_sprung,
                                             &mrobs_can_e2e_accel_unsprung};
        const uint32_t ids[3] = {0x108u, 0x100u, 0x101u};
        for (uint32_t c = 0u; c < 3u; ++c) {
            memset(&f, 0, sizeof(f));
            f.id = ids[c];
            f.len = 4u;
            f.flags = MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS;
            /* a live sensor's value changes every sample (the app's stuck monitor rejects a
             * value repeated in 20 frames): raw low byte 37 LSB on per sample */
            f.data[2] = (uint8_t)(k * 37u + c);
            CHECK(mrobs_e2e_protect(cfgs[c], &tx[c], f.data, 4u) == 0);
            if (c == 2u && k == 150u) {
                continue; /* sent by the node, lost on the bus */
            }
            CHECK(fake_receive(&g_fake, &f) >= 0);
        }
        g_clock_us += 1000u;
        mrobs_app_task(&app, &port);
        mrobs_flexcan_poll_status(&g_dev, g_clock_us / 1000u);
        CHECK(fake_transmit(&g_fake) >= 1u);
        /* every output frame is E2E-correct; the lost sample shows in exactly one output */
        for (uint32_t i = outputs; i < g_fake.tx_count; ++i) {
            const mrobs_can_frame_t *o = &g_fake.tx_log[i % FAKE_MAX_TX_LOG];
            if (o->id == 0x110u) {
                struct mrobs_can_observer_output_t m;
                CHECK(mrobs_e2e_accepted(mrobs_e2e_check(&mrobs_can_e2e_observer_output, &out_rx,
                                                         o->data, o->len, g_clock_us)));
                CHECK(mrobs_can_observer_output_unpack(&m, o->data, o->len) == 0);
                CHECK(m.unsprung_invalid == (k == 150u ? 1u : 0u));
                CHECK(m.sprung_invalid == 0u && m.current_invalid == 0u);
            }
        }
        outputs = g_fake.tx_count;
    }
    CHECK(app.stats.steps == 300u);
    CHECK(app.stats.tx_frames == 303u); /* 300 outputs + 3 diag */
    CHECK(g_dev.rx_overruns == 0u && g_dev.tx_busy == 0u);
    CHECK(app.ch[MROBS_APP_CH_UNSPRUNG].e2e.lost == 1u);
    CHECK(g_fake.violations == 0u);
}

int main(void)
{
    test_timing();
    test_init_registers();
    test_init_failures();
    test_rx();
    test_rx_order_and_overrun();
    test_tx();
    test_bus_off();
    test_app_on_driver();
    if (g_fail != 0) {
        printf("test_flexcan_fake: %d check(s) failed\n", g_fail);
        return 1;
    }
    printf("test_flexcan_fake: all checks passed\n");
    return 0;
}
