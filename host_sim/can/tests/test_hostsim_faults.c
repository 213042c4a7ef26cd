/* Unit test of mrobs-hostsim's fault injection (src/hostsim_faults.c): parser, window, each
 * frame fault checked with the firmware's own E2E receiver (firmware/can: what the ECU runs),
 * random loss against the binomial distribution. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hostsim_faults.h"
#include "mrobs/can_e2e.h"
#include "mrobs/can_msgs.h"

static int g_fail = 0;
#define CHECK(c)                                                                                             \
    do {                                                                                                     \
        if (!(c)) {                                                                                          \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #c);                            \
            g_fail = 1;                                                                                      \
        }                                                                                                    \
    } while (0)

static const uint16_t IDS[3] = {0x1A01u, 0x1A02u, 0x1A08u};

/* A protected AccelSprung-like frame with counter c and raw value v. */
static void frame(uint8_t d[4], uint8_t c, int16_t v)
{
    mrobs_e2e_tx_t tx;
    tx.counter = c;
    d[0] = 0;
    d[1] = 0;
    d[2] = (uint8_t)((uint16_t)v & 0xFFu);
    d[3] = (uint8_t)((uint16_t)v >> 8);
    (void)mrobs_e2e_protect(&mrobs_can_e2e_accel_sprung, &tx, d, 4u);
}

int main(void)
{
    hf_fault_t f;
    char err[256];
    /* parser */
    CHECK(hf_parse(NULL, 1, &f, err, sizeof err) == 0 && f.kind == HF_NONE && !hf_active(&f, 3.0));
    CHECK(hf_parse("drop,ch=unsprung,t0=2.5,dur=0.02,p=0.5", 1, &f, err, sizeof err) == 0);
    CHECK(f.kind == HF_DROP && f.ch_mask == 2u && f.p == 0.5);
    CHECK(hf_parse("explode", 1, &f, err, sizeof err) != 0 && strstr(err, "unknown kind 'explode'"));
    CHECK(hf_parse("drop,p=2", 1, &f, err, sizeof err) != 0 && strstr(err, "p='2'"));
    CHECK(hf_parse("drop,color=red", 1, &f, err, sizeof err) != 0 && strstr(err, "unknown key 'color'"));
    CHECK(hf_parse("bias,ch=sprung", 1, &f, err, sizeof err) != 0 && strstr(err, "value="));
    CHECK(hf_parse("stuck,ch=cmd", 1, &f, err, sizeof err) != 0);
    CHECK(hf_parse("linkdown,t0=1", 1, &f, err, sizeof err) != 0 && strstr(err, "dur > 0"));
    CHECK(hf_parse("delay,delay_ms=2.5", 1, &f, err, sizeof err) != 0 && strstr(err, "whole number"));
    /* window: [t0, t0 + dur), sample times k * 1 ms */
    CHECK(hf_parse("drop,t0=2.5,dur=0.02", 1, &f, err, sizeof err) == 0);
    CHECK(!hf_active(&f, 2.499) && hf_active(&f, 2500 * 1e-3) && hf_active(&f, 2519 * 1e-3) &&
          !hf_active(&f, 2520 * 1e-3));
    {
        int n = 0;
        for (int k = 0; k < 4000; ++k)
            n += hf_active(&f, k * 1e-3);
        CHECK(n == 20);
    }
    /* random loss: 100000 frames at p = 0.01 -> binomial mean 1000, sd 31.5: within 5 sd; the same
     * seed gives the same draws, another seed different ones */
    {
        uint8_t d[4] = {0};
        uint32_t n1 = 0, n2 = 0, n3 = 0;
        hf_fault_t g, h;
        CHECK(hf_parse("drop,ch=sprung,p=0.01,t0=0", 7, &f, err, sizeof err) == 0);
        CHECK(hf_parse("drop,ch=sprung,p=0.01,t0=0", 7, &g, err, sizeof err) == 0);
        CHECK(hf_parse("drop,ch=sprung,p=0.01,t0=0", 8, &h, err, sizeof err) == 0);
        int same = 1;
        for (int k = 0; k < 100000; ++k) {
            const uint32_t a = hf_frame_action(&f, k * 1e-3, HF_SPRUNG, d, 4u, mrobs_e2e_crc, IDS);
            const uint32_t b = hf_frame_action(&g, k * 1e-3, HF_SPRUNG, d, 4u, mrobs_e2e_crc, IDS);
            n1 += (a & HF_A_DROP) ? 1u : 0u;
            n2 += (b & HF_A_DROP) ? 1u : 0u;
            n3 += (hf_frame_action(&h, k * 1e-3, HF_SPRUNG, d, 4u, mrobs_e2e_crc, IDS) & HF_A_DROP) ? 1u : 0u;
            same &= (a == b);
            /* another channel is never touched */
            CHECK(hf_frame_action(&f, k * 1e-3, HF_UNSPRUNG, d, 4u, mrobs_e2e_crc, IDS) == 0u);
        }
        CHECK(same && n1 == n2);
        CHECK(fabs((double)n1 - 1000.0) < 5.0 * 31.5);
        CHECK(n3 != n1 && fabs((double)n3 - 1000.0) < 5.0 * 31.5);
    }
    /* crc: exactly one bit flipped, the ECU's receiver rejects it */
    {
        CHECK(hf_parse("crc,ch=sprung,t0=0", 3, &f, err, sizeof err) == 0);
        for (int k = 0; k < 200; ++k) {
            uint8_t d[4], o[4];
            frame(d, (uint8_t)(k % 15), (int16_t)(k * 37));
            memcpy(o, d, 4);
            CHECK(hf_frame_action(&f, 1.0, HF_SPRUNG, d, 4u, mrobs_e2e_crc, IDS) == HF_A_MODIFIED);
            int bits = 0;
            for (int i = 0; i < 4; ++i)
                for (int b = 0; b < 8; ++b)
                    bits += ((d[i] ^ o[i]) >> b) & 1;
            CHECK(bits == 1);
            CHECK(d[0] != mrobs_e2e_crc(IDS[0], d, 4u)); /* CRC-8 detects every single-bit error */
        }
    }
    /* freeze: valid CRC, counter held -> the receiver says REPEATED from the second frame on */
    {
        mrobs_e2e_rx_t rx;
        mrobs_e2e_rx_init(&rx, 0u);
        CHECK(hf_parse("freeze,ch=sprung,t0=0.005", 3, &f, err, sizeof err) == 0);
        for (int k = 0; k < 12; ++k) {
            uint8_t d[4];
            frame(d, (uint8_t)(k % 15), 100);
            (void)hf_frame_action(&f, k * 1e-3, HF_SPRUNG, d, 4u, mrobs_e2e_crc, IDS);
            const mrobs_e2e_status_t st =
                mrobs_e2e_check(&mrobs_can_e2e_accel_sprung, &rx, d, 4u, (uint32_t)(k * 1000));
            if (k == 0)
                CHECK(st == MROBS_E2E_INITIAL);
            else if (k <= 5)
                CHECK(st == MROBS_E2E_OK); /* the first frozen frame is still counter + 1 */
            else
                CHECK(st == MROBS_E2E_REPEATED);
        }
    }
    /* dataid: a correct CRC over another message's DataID -> BAD_CRC at this id */
    {
        mrobs_e2e_rx_t rx;
        mrobs_e2e_rx_init(&rx, 0u);
        CHECK(hf_parse("dataid,ch=sprung,t0=0", 3, &f, err, sizeof err) == 0);
        uint8_t d[4];
        frame(d, 4, -123);
        (void)hf_frame_action(&f, 0.0, HF_SPRUNG, d, 4u, mrobs_e2e_crc, IDS);
        CHECK(d[0] == mrobs_e2e_crc(IDS[1], d, 4u));
        CHECK(mrobs_e2e_check(&mrobs_can_e2e_accel_sprung, &rx, d, 4u, 0u) == MROBS_E2E_BAD_CRC);
    }
    /* dup, reorder (hold every second frame of the window) */
    {
        uint8_t d[4] = {0};
        CHECK(hf_parse("dup,ch=unsprung,t0=0,dur=0.002", 3, &f, err, sizeof err) == 0);
        CHECK(hf_frame_action(&f, 0.000, HF_UNSPRUNG, d, 4u, mrobs_e2e_crc, IDS) == HF_A_DUP);
        CHECK(hf_frame_action(&f, 0.002, HF_UNSPRUNG, d, 4u, mrobs_e2e_crc, IDS) == 0u);
        CHECK(hf_parse("reorder,ch=sprung,t0=0", 3, &f, err, sizeof err) == 0);
        for (int k = 0; k < 6; ++k)
            CHECK(hf_frame_action(&f, k * 1e-3, HF_SPRUNG, d, 4u, mrobs_e2e_crc, IDS) ==
                  ((k % 2 == 0) ? HF_A_HOLD : 0u));
    }
    /* values: stuck holds the first active value, sat goes beyond any range, bias adds */
    {
        double a = 1.0, b = -2.0;
        CHECK(hf_parse("stuck,ch=sprung,t0=0.001", 3, &f, err, sizeof err) == 0);
        CHECK(hf_apply_values(&f, 0.0, &a, &b) == 0u && a == 1.0);
        a = 3.0;
        CHECK(hf_apply_values(&f, 0.001, &a, &b) == 1u && a == 3.0);
        a = 5.0;
        CHECK(hf_apply_values(&f, 0.002, &a, &b) == 1u && a == 3.0 && b == -2.0);
        CHECK(hf_parse("sat,ch=accel,t0=0", 3, &f, err, sizeof err) == 0);
        a = 0.1;
        b = -0.1;
        CHECK(hf_apply_values(&f, 0.0, &a, &b) == 3u && a >= 1e6 && b <= -1e6);
        CHECK(hf_parse("bias,ch=unsprung,value=0.5,t0=0", 3, &f, err, sizeof err) == 0);
        a = 1.0;
        b = 1.0;
        CHECK(hf_apply_values(&f, 0.0, &a, &b) == 2u && a == 1.0 && b == 1.5);
    }
    /* delay: delay_ms + U{0..jitter_ms}, every value reached, only inside the window */
    {
        int seen[8] = {0};
        CHECK(hf_parse("delay,ch=accel,delay_ms=2,jitter_ms=3,t0=1,dur=1", 3, &f, err, sizeof err) == 0);
        CHECK(hf_delay_ms(&f, 0.5, HF_SPRUNG) == 0u && hf_delay_ms(&f, 1.5, HF_CMD) == 0u);
        for (int k = 0; k < 1000; ++k) {
            const uint32_t d = hf_delay_ms(&f, 1.0 + k * 1e-3, HF_UNSPRUNG);
            CHECK(d >= 2u && d <= 5u);
            if (d < 8u)
                seen[d] = 1;
        }
        CHECK(seen[2] && seen[3] && seen[4] && seen[5]);
    }
    if (g_fail == 0)
        printf("test_hostsim_faults: all checks passed\n");
    return g_fail;
}
