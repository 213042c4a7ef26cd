/*
 * Security: the ECU application rejects frames whose length (DLC) or E2E data ID does not match
 * the DBC, counts them, and they never change the estimate (issue 7, "Security").
 *
 * Path under test: mrobs_app_rx_frame -> mrobs_e2e_check (firmware/app, firmware/can): length must
 * equal the DBC length (4 bytes for the three inputs), the CRC-8 SAE J1850 covers the message's
 * 16-bit data id (not sent), so a frame protected with another message's id fails the CRC.
 * The attack frames here are built with this file's own bitwise CRC-8 (poly 0x1D, init 0xFF,
 * xorout 0xFF over id-lo, id-hi, bytes 1..n-1; check value 0x4B for "123456789") and carry a
 * different, plausible value, so an accepted one would move the estimate:
 *   wrong DLC: lengths 0, 1, 2, 3, 5, 8, 12, 64, each with a CRC that is correct for that length
 *              and the right data id;
 *   wrong data id: correct length, CRC over the id of another message (0x1A02 on AccelSprung,
 *              0x1A10 ObserverOutput, 0x1A61 ObserverDiag), the byte-swapped id, 0x0000, 0xFFFF.
 * Four apps on the same gain table and the same good frames (3000 samples, 1 kHz):
 *   ref  good frames only;
 *   inj  the same plus one attack frame before each good frame (same alive counter: had it been
 *        accepted, the good frame would be REPEATED and dropped);
 *   rep  at 60 samples an attack frame replaces the good sprung (or unsprung, or command) frame;
 *   drop at those samples the good frame is simply lost.
 * inj also gets one frame per sample with an id the ECU does not receive (0x102, its own output id
 * 0x110, 0x7FF, 0x900): counted in rx_ignored, never used.
 * Checked: inj's estimate (states, velocity, core status) is bit-identical to ref's at every
 * step and its ObserverOutput differs only in the *E2eError bits of the attacked channels;
 * rep's estimate is bit-identical to drop's (a rejected frame == a lost frame) with E2eError set
 * exactly at the replaced samples; every attack frame is counted once (length_errors for the
 * wrong DLCs, crc_errors for the wrong ids); accepted counts equal ref's; outputs are finite;
 * mrobs_can_e2e_config_for_id gives the DBC's data id and length for the five ids, NULL otherwise.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mrobs/app.h"
#include "mrobs/can_msgs.h"
#include "mrobs_gains_default.h"

static int g_fail;
static int g_checks;
#define CHECK(cond, ...)                                                                           \
    do {                                                                                           \
        ++g_checks;                                                                                \
        if (!(cond)) {                                                                             \
            if (g_fail < 20) {                                                                     \
                printf("FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond);                            \
                printf(__VA_ARGS__);                                                               \
                printf("\n");                                                                      \
            }                                                                                      \
            ++g_fail;                                                                              \
        }                                                                                          \
    } while (0)

/* The DBC's data ids (firmware/can/README.md table), independent of the generated header. */
#define DID_SPRUNG 0x1A01u
#define DID_UNSPRUNG 0x1A02u
#define DID_CMD 0x1A08u
#define DID_OUTPUT 0x1A10u
#define DID_DIAG 0x1A61u

#define N_SAMPLES 3000u

/* Bitwise CRC-8 SAE J1850 (a second implementation, not the firmware's table-free loop). */
static uint8_t crc8_j1850(const uint8_t *d, uint32_t n, uint8_t crc)
{
    for (uint32_t i = 0u; i < n; ++i) {
        crc = (uint8_t)(crc ^ d[i]);
        for (int b = 0; b < 8; ++b) {
            crc = (uint8_t)(((crc & 0x80u) != 0u) ? (((uint32_t)crc << 1) ^ 0x1Du) : ((uint32_t)crc << 1));
        }
    }
    return crc;
}

static uint8_t e2e_crc(uint16_t did, const uint8_t *data, uint32_t len)
{
    const uint8_t id[2] = {(uint8_t)(did & 0xFFu), (uint8_t)(did >> 8)};
    uint8_t crc = crc8_j1850(id, 2u, 0xFFu);
    if (len > 1u) {
        crc = crc8_j1850(&data[1], len - 1u, crc);
    }
    return (uint8_t)(crc ^ 0xFFu);
}

static const uint32_t k_ids[3] = {MROBS_CAN_ACCEL_SPRUNG_FRAME_ID, MROBS_CAN_ACCEL_UNSPRUNG_FRAME_ID,
                                  MROBS_CAN_DAMPER_CURRENT_CMD_FRAME_ID};
static const uint16_t k_dids[3] = {DID_SPRUNG, DID_UNSPRUNG, DID_CMD};

/* A 4-byte input frame of channel ch (raw signal value, alive counter), protected with did and
 * sent with length len (the payload beyond 4 bytes is a pattern; the CRC covers all len bytes). */
static void make_frame(uint32_t ch, int32_t raw, uint8_t counter, uint16_t did, uint8_t len, mrobs_can_frame_t *f)
{
    memset(f, 0, sizeof(*f));
    f->id = k_ids[ch];
    f->len = len;
    f->flags = MROBS_CAN_FLAG_FD | MROBS_CAN_FLAG_BRS;
    f->data[1] = (uint8_t)(counter & 0x0Fu); /* SensorStatus (bits 12..13) = 0 = OK */
    f->data[2] = (uint8_t)((uint32_t)raw & 0xFFu);
    f->data[3] = (uint8_t)(((uint32_t)raw >> 8) & 0xFFu);
    for (uint32_t i = 4u; i < MROBS_CAN_MAX_DATA; ++i) {
        f->data[i] = (uint8_t)(0xA5u ^ i);
    }
    f->data[0] = (len >= 1u) ? e2e_crc(did, f->data, len) : 0u;
}

/* The good raw value of channel ch at sample k (accelerations in LSB, command 0.5 A). */
static int32_t raw_value(uint32_t ch, uint32_t k)
{
    const double t = (double)k * 1e-3;
    if (ch == 0u) {
        return (int32_t)lround(1.5 * sin(2.0 * 3.14159265358979 * 2.0 * t) / 0.002);
    }
    if (ch == 1u) {
        return (int32_t)lround((4.0 * sin(2.0 * 3.14159265358979 * 11.0 * t) + 0.8) / 0.01);
    }
    return 5000; /* 0.5 A at 0.1 mA */
}

/* Attack frame number a (0..13) for channel ch with the alive counter of the good frame. */
static const uint8_t k_bad_len[8] = {0u, 1u, 2u, 3u, 5u, 8u, 12u, 64u};
#define N_ATTACKS 14u
static int attack_is_length(uint32_t a)
{
    return a < 8u;
}

static void make_attack(uint32_t ch, uint32_t a, uint8_t counter, mrobs_can_frame_t *f)
{
    /* a value far from the good one: accepted, it would move the estimate */
    const int32_t raw = (ch == 2u) ? 60000 : 20000;
    if (attack_is_length(a)) {
        make_frame(ch, raw, counter, k_dids[ch], k_bad_len[a], f);
        return;
    }
    {
        const uint16_t own = k_dids[ch];
        const uint16_t other = (ch == 0u) ? DID_UNSPRUNG : DID_SPRUNG;
        const uint16_t wrong[6] = {other, DID_OUTPUT, DID_DIAG, (uint16_t)(((own & 0xFFu) << 8) | (own >> 8)), 0x0000u,
                                   0xFFFFu};
        make_frame(ch, raw, counter, wrong[a - 8u], 4u, f);
    }
}

typedef struct {
    mrobs_app_t app;
    mrobs_can_frame_t out;
    struct mrobs_can_observer_output_t o;
} ecu_t;

static void step(ecu_t *e, uint32_t t_us)
{
    mrobs_can_frame_t diag;
    (void)mrobs_app_step(&e->app, t_us, &e->out, &diag);
    CHECK(mrobs_can_observer_output_unpack(&e->o, e->out.data, e->out.len) == 0, "unpack");
}

static int same_estimate(const ecu_t *a, const ecu_t *b)
{
    return (memcmp(a->app.out.x, b->app.out.x, sizeof(a->app.out.x)) == 0) &&
           (memcmp(&a->app.out.v_rel_mps, &b->app.out.v_rel_mps, sizeof(float)) == 0) &&
           (a->app.out.status == b->app.out.status) && (a->o.rel_velocity == b->o.rel_velocity) &&
           (a->o.rel_displacement == b->o.rel_displacement);
}

static ecu_t g_ref, g_inj, g_rep, g_drop;

int main(void)
{
    uint32_t t_us = 1000000u;
    uint8_t ctr[3] = {0u, 0u, 0u};
    uint32_t inj_len[3] = {0u, 0u, 0u}, inj_id[3] = {0u, 0u, 0u};
    uint32_t rep_len[3] = {0u, 0u, 0u}, rep_id[3] = {0u, 0u, 0u};
    uint32_t replaced = 0u, moved_check = 0u;

    /* the generated constants are the DBC's */
    CHECK(MROBS_CAN_ACCEL_SPRUNG_E2E_DATA_ID == DID_SPRUNG && MROBS_CAN_ACCEL_UNSPRUNG_E2E_DATA_ID == DID_UNSPRUNG &&
              MROBS_CAN_DAMPER_CURRENT_CMD_E2E_DATA_ID == DID_CMD && MROBS_CAN_ACCEL_SPRUNG_LENGTH == 4u,
          "DBC constants");
    {
        const uint8_t check[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
        CHECK(crc8_j1850(check, 9u, 0xFFu) == (uint8_t)(0x4Bu ^ 0xFFu), "CRC-8 SAE J1850 check value 0x4B");
    }
    CHECK(mrobs_app_init(&g_ref.app, &mrobs_gains_default, NULL, t_us) == MROBS_OK, "init ref");
    CHECK(mrobs_app_init(&g_inj.app, &mrobs_gains_default, NULL, t_us) == MROBS_OK, "init inj");
    CHECK(mrobs_app_init(&g_rep.app, &mrobs_gains_default, NULL, t_us) == MROBS_OK, "init rep");
    CHECK(mrobs_app_init(&g_drop.app, &mrobs_gains_default, NULL, t_us) == MROBS_OK, "init drop");

    for (uint32_t k = 0u; k < N_SAMPLES; ++k) {
        /* every 50th sample from 500 on, one channel (rotating) loses its good frame in rep/drop */
        const int replace = (k >= 500u) && (k % 50u == 0u);
        const uint32_t rch = (k / 50u) % 3u;
        const uint32_t a_k = k % N_ATTACKS;
        uint32_t inj_mask = 0u;
        t_us += 1000u;
        /* command first, then the accelerometers (the lock-step order) */
        for (uint32_t n = 0u; n < 3u; ++n) {
            const uint32_t ch = (n == 0u) ? 2u : (n - 1u);
            mrobs_can_frame_t good, bad;
            const uint32_t at = t_us + 10u * n;
            make_frame(ch, raw_value(ch, k), ctr[ch], k_dids[ch], 4u, &good);
            make_attack(ch, (a_k + ch) % N_ATTACKS, ctr[ch], &bad);
            /* ref: good only; inj: attack then good */
            mrobs_app_rx_frame(&g_ref.app, &good, at);
            mrobs_app_rx_frame(&g_inj.app, &bad, at);
            mrobs_app_rx_frame(&g_inj.app, &good, at + 1u);
            inj_mask |= 1u << ch;
            if (attack_is_length((a_k + ch) % N_ATTACKS)) {
                inj_len[ch]++;
            } else {
                inj_id[ch]++;
            }
            if (replace && (ch == rch)) {
                mrobs_app_rx_frame(&g_rep.app, &bad, at); /* drop: nothing arrives */
                if (attack_is_length((a_k + ch) % N_ATTACKS)) {
                    rep_len[ch]++;
                } else {
                    rep_id[ch]++;
                }
            } else {
                mrobs_app_rx_frame(&g_rep.app, &good, at);
                mrobs_app_rx_frame(&g_drop.app, &good, at);
            }
            ctr[ch] = (uint8_t)((ctr[ch] + 1u) % 15u);
        }
        {
            /* frames with ids this ECU does not receive (a neighbour's, its own output id, an
             * out-of-range id) carrying an accel-like payload: counted and ignored */
            static const uint32_t foreign[4] = {0x102u, MROBS_CAN_OBSERVER_OUTPUT_FRAME_ID, 0x7FFu, 0x900u};
            mrobs_can_frame_t fz;
            make_frame(0u, 20000, ctr[0], DID_SPRUNG, 4u, &fz);
            fz.id = foreign[k % 4u];
            mrobs_app_rx_frame(&g_inj.app, &fz, t_us + 100u);
        }
        step(&g_ref, t_us + 200u);
        step(&g_inj, t_us + 200u);
        step(&g_rep, t_us + 200u);
        step(&g_drop, t_us + 200u);
        replaced += replace ? 1u : 0u;

        /* inj == ref in the estimate; only the E2E error bits differ */
        CHECK(same_estimate(&g_inj, &g_ref), "k=%u: attack frames changed the estimate (v %.9g vs %.9g)", (unsigned)k,
              (double)g_inj.app.out.v_rel_mps, (double)g_ref.app.out.v_rel_mps);
        CHECK(g_inj.o.sprung_e2e_error == 1u && g_inj.o.unsprung_e2e_error == 1u && g_inj.o.current_e2e_error == 1u,
              "k=%u: attack not reported in ObserverOutput", (unsigned)k);
        CHECK(g_inj.o.sprung_invalid == g_ref.o.sprung_invalid && g_inj.o.unsprung_invalid == g_ref.o.unsprung_invalid &&
                  g_inj.o.current_invalid == g_ref.o.current_invalid && g_inj.o.sample_counter == g_ref.o.sample_counter,
              "k=%u: attack changed the validity bits or the sample counter", (unsigned)k);
        /* rep == drop in the estimate; E2eError only where a frame was replaced */
        CHECK(same_estimate(&g_rep, &g_drop), "k=%u: a rejected frame differs from a lost one", (unsigned)k);
        CHECK(g_rep.o.sprung_e2e_error == (uint8_t)(replace && rch == 0u) &&
                  g_rep.o.unsprung_e2e_error == (uint8_t)(replace && rch == 1u) &&
                  g_rep.o.current_e2e_error == (uint8_t)(replace && rch == 2u),
              "k=%u: E2eError bits of rep", (unsigned)k);
        CHECK(isfinite(g_inj.app.out.v_rel_mps) && isfinite(g_rep.app.out.v_rel_mps), "k=%u: non-finite", (unsigned)k);
        /* the attack values would have moved the estimate: the replaced samples do differ from ref */
        if (replace && (rch != 2u) && !same_estimate(&g_rep, &g_ref)) {
            moved_check++;
        }
        (void)inj_mask;
    }

    for (uint32_t ch = 0u; ch < 3u; ++ch) {
        const mrobs_e2e_rx_t *ri = &g_inj.app.ch[ch].e2e, *rr = &g_ref.app.ch[ch].e2e, *rp = &g_rep.app.ch[ch].e2e;
        const mrobs_e2e_rx_t *rd = &g_drop.app.ch[ch].e2e;
        CHECK(ri->length_errors == inj_len[ch] && ri->crc_errors == inj_id[ch],
              "ch %u: inj counted %u length + %u CRC errors, sent %u wrong-DLC + %u wrong-id", (unsigned)ch,
              (unsigned)ri->length_errors, (unsigned)ri->crc_errors, (unsigned)inj_len[ch], (unsigned)inj_id[ch]);
        CHECK(ri->accepted == rr->accepted && rr->accepted == N_SAMPLES && ri->repeated == 0u && ri->lost == 0u &&
                  ri->wrong_sequence == 0u,
              "ch %u: accepted %u (ref %u), repeated %u, lost %u", (unsigned)ch, (unsigned)ri->accepted,
              (unsigned)rr->accepted, (unsigned)ri->repeated, (unsigned)ri->lost);
        CHECK(rp->length_errors == rep_len[ch] && rp->crc_errors == rep_id[ch] && rp->lost == rd->lost &&
                  rp->accepted == rd->accepted,
              "ch %u: rep counted %u length + %u CRC errors (sent %u + %u), lost %u vs drop %u", (unsigned)ch,
              (unsigned)rp->length_errors, (unsigned)rp->crc_errors, (unsigned)rep_len[ch], (unsigned)rep_id[ch],
              (unsigned)rp->lost, (unsigned)rd->lost);
    }
    CHECK(inj_len[0] > 0u && inj_id[0] > 0u && replaced == 50u, "attack mix (%u replaced)", (unsigned)replaced);
    CHECK(g_inj.app.stats.rx_ignored == N_SAMPLES && g_ref.app.stats.rx_ignored == 0u, "foreign ids: %u ignored",
          (unsigned)g_inj.app.stats.rx_ignored);
    /* the id -> E2E configuration map is the DBC's (firmware/can/README.md table) */
    {
        static const struct {
            uint32_t id;
            uint16_t did;
            uint8_t len;
        } dbc[5] = {{0x100u, DID_SPRUNG, 4u}, {0x101u, DID_UNSPRUNG, 4u}, {0x108u, DID_CMD, 4u},
                    {0x110u, DID_OUTPUT, 8u}, {0x610u, DID_DIAG, 32u}};
        static const uint32_t unknown[6] = {0x000u, 0x102u, 0x111u, 0x7FFu, 0x900u, 0x1FFFFFFFu};
        for (uint32_t i = 0u; i < 5u; ++i) {
            const mrobs_e2e_config_t *c = mrobs_can_e2e_config_for_id(dbc[i].id);
            CHECK(c != NULL && c->data_id == dbc[i].did && c->length == dbc[i].len, "config of id 0x%03X",
                  (unsigned)dbc[i].id);
        }
        for (uint32_t i = 0u; i < 6u; ++i) {
            CHECK(mrobs_can_e2e_config_for_id(unknown[i]) == NULL, "id 0x%X has no E2E config", (unsigned)unknown[i]);
        }
    }
    /* proves the test can fail: a frame lost/rejected at those samples does change the estimate */
    CHECK(moved_check > 0u, "no replaced sample changed the estimate: the comparison would be vacuous");
    CHECK(g_ref.app.last.status == MROBS_APP_STATUS_VALID, "ref ends VALID (status %u)", (unsigned)g_ref.app.last.status);

    printf("security.rx_rejects: %d checks, %d failures; inj: %u+%u+%u wrong-DLC, %u+%u+%u wrong-data-id frames "
           "rejected; rep: %u replaced frames, %u of the accel ones moved the estimate vs ref\n",
           g_checks, g_fail, (unsigned)inj_len[0], (unsigned)inj_len[1], (unsigned)inj_len[2], (unsigned)inj_id[0],
           (unsigned)inj_id[1], (unsigned)inj_id[2], (unsigned)replaced, (unsigned)moved_check);
    return (g_fail == 0) ? 0 : 1;
}
