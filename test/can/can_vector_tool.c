/*
 * Host tool for test_codec_vectors.py: encodes and decodes mrobs frames with the C code that
 * cantools generated from the DBC plus the E2E layer, one command per stdin line:
 *
 *   E <message> <counter> <field>=<physical value> ...   -> "<hex bytes>" (E2E-protected)
 *   D <message> <hex bytes>                              -> "<E2E status> <field>=<value> ..."
 *   C <data id> <hex bytes>                              -> "<hex crc>" (mrobs_e2e_crc)
 *
 * <message> is the cantools C name (accel_sprung, ...), <field> the generated struct field.
 * Fields not given are 0. An unknown message/field or a malformed line -> "ERR <reason>" and exit 1.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mrobs/can_msgs.h"

typedef struct {
    const char *name;
    void (*set)(void *m, double v);
    double (*get)(const void *m);
} sig_t;

#define SIG(MSG, FIELD)                                                                            \
    static void set_##MSG##_##FIELD(void *m, double v)                                             \
    {                                                                                              \
        ((struct mrobs_can_##MSG##_t *)m)->FIELD = mrobs_can_##MSG##_##FIELD##_encode(v);          \
    }                                                                                              \
    static double get_##MSG##_##FIELD(const void *m)                                               \
    {                                                                                              \
        return mrobs_can_##MSG##_##FIELD##_decode(((const struct mrobs_can_##MSG##_t *)m)->FIELD); \
    }
#define ENTRY(MSG, FIELD) {#FIELD, set_##MSG##_##FIELD, get_##MSG##_##FIELD}

SIG(accel_sprung, sensor_status)
SIG(accel_sprung, accel)
SIG(accel_unsprung, sensor_status)
SIG(accel_unsprung, accel)
SIG(damper_current_cmd, current)
SIG(observer_output, status)
SIG(observer_output, rel_velocity)
SIG(observer_output, rel_displacement)
SIG(observer_output, sprung_invalid)
SIG(observer_output, unsprung_invalid)
SIG(observer_output, current_invalid)
SIG(observer_output, sprung_e2e_error)
SIG(observer_output, unsprung_e2e_error)
SIG(observer_output, current_e2e_error)
SIG(observer_output, sensor_fault)
SIG(observer_output, output_clipped)
SIG(observer_output, sample_counter)
SIG(observer_output, gap_error_class)
SIG(observer_diag, status)
SIG(observer_diag, sprung_crc_errors)
SIG(observer_diag, sprung_seq_errors)
SIG(observer_diag, sprung_lost)
SIG(observer_diag, sprung_timeouts)
SIG(observer_diag, unsprung_crc_errors)
SIG(observer_diag, unsprung_seq_errors)
SIG(observer_diag, unsprung_lost)
SIG(observer_diag, unsprung_timeouts)
SIG(observer_diag, current_crc_errors)
SIG(observer_diag, current_seq_errors)
SIG(observer_diag, current_lost)
SIG(observer_diag, current_timeouts)
SIG(observer_diag, rejected_samples)
SIG(observer_diag, deadline_misses)
SIG(observer_diag, rx_drops)
SIG(observer_diag, tx_errors)
SIG(observer_diag, bus_off_events)
SIG(observer_diag, uptime_s)

static const sig_t k_accel_sprung[] = {ENTRY(accel_sprung, sensor_status), ENTRY(accel_sprung, accel)};
static const sig_t k_accel_unsprung[] = {ENTRY(accel_unsprung, sensor_status),
                                         ENTRY(accel_unsprung, accel)};
static const sig_t k_current[] = {ENTRY(damper_current_cmd, current)};
static const sig_t k_output[] = {
    ENTRY(observer_output, status),           ENTRY(observer_output, rel_velocity),
    ENTRY(observer_output, rel_displacement), ENTRY(observer_output, sprung_invalid),
    ENTRY(observer_output, unsprung_invalid), ENTRY(observer_output, current_invalid),
    ENTRY(observer_output, sprung_e2e_error), ENTRY(observer_output, unsprung_e2e_error),
    ENTRY(observer_output, current_e2e_error), ENTRY(observer_output, sensor_fault),
    ENTRY(observer_output, output_clipped),   ENTRY(observer_output, sample_counter),
    ENTRY(observer_output, gap_error_class)};
static const sig_t k_diag[] = {
    ENTRY(observer_diag, status),              ENTRY(observer_diag, sprung_crc_errors),
    ENTRY(observer_diag, sprung_seq_errors),   ENTRY(observer_diag, sprung_lost),
    ENTRY(observer_diag, sprung_timeouts),     ENTRY(observer_diag, unsprung_crc_errors),
    ENTRY(observer_diag, unsprung_seq_errors), ENTRY(observer_diag, unsprung_lost),
    ENTRY(observer_diag, unsprung_timeouts),   ENTRY(observer_diag, current_crc_errors),
    ENTRY(observer_diag, current_seq_errors),  ENTRY(observer_diag, current_lost),
    ENTRY(observer_diag, current_timeouts),    ENTRY(observer_diag, rejected_samples),
    ENTRY(observer_diag, deadline_misses),     ENTRY(observer_diag, rx_drops),
    ENTRY(observer_diag, tx_errors),           ENTRY(observer_diag, bus_off_events),
    ENTRY(observer_diag, uptime_s)};

typedef union {
    struct mrobs_can_accel_sprung_t s;
    struct mrobs_can_accel_unsprung_t u;
    struct mrobs_can_damper_current_cmd_t c;
    struct mrobs_can_observer_output_t o;
    struct mrobs_can_observer_diag_t d;
} any_msg_t;

typedef struct {
    const char *name;
    const sig_t *sigs;
    size_t n_sigs;
    const mrobs_e2e_config_t *e2e;
    int (*pack)(uint8_t *dst, const any_msg_t *m, size_t size);
    int (*unpack)(any_msg_t *m, const uint8_t *src, size_t size);
} msg_t;

#define PACKERS(MSG, MEMBER)                                                                       \
    static int pack_##MSG(uint8_t *d, const any_msg_t *m, size_t n)                                \
    {                                                                                              \
        return mrobs_can_##MSG##_pack(d, &m->MEMBER, n);                                           \
    }                                                                                              \
    static int unpack_##MSG(any_msg_t *m, const uint8_t *s, size_t n)                              \
    {                                                                                              \
        return mrobs_can_##MSG##_unpack(&m->MEMBER, s, n);                                         \
    }
PACKERS(accel_sprung, s)
PACKERS(accel_unsprung, u)
PACKERS(damper_current_cmd, c)
PACKERS(observer_output, o)
PACKERS(observer_diag, d)

#define N(a) (sizeof(a) / sizeof((a)[0]))
static const msg_t k_msgs[] = {
    {"accel_sprung", k_accel_sprung, N(k_accel_sprung), &mrobs_can_e2e_accel_sprung,
     pack_accel_sprung, unpack_accel_sprung},
    {"accel_unsprung", k_accel_unsprung, N(k_accel_unsprung), &mrobs_can_e2e_accel_unsprung,
     pack_accel_unsprung, unpack_accel_unsprung},
    {"damper_current_cmd", k_current, N(k_current), &mrobs_can_e2e_damper_current_cmd,
     pack_damper_current_cmd, unpack_damper_current_cmd},
    {"observer_output", k_output, N(k_output), &mrobs_can_e2e_observer_output,
     pack_observer_output, unpack_observer_output},
    {"observer_diag", k_diag, N(k_diag), &mrobs_can_e2e_observer_diag, pack_observer_diag,
     unpack_observer_diag},
};

static int die(const char *why, const char *what)
{
    printf("ERR %s %s\n", why, what);
    fflush(stdout);
    exit(1);
}

static const msg_t *find_msg(const char *name)
{
    for (size_t i = 0; i < N(k_msgs); ++i) {
        if (strcmp(k_msgs[i].name, name) == 0) {
            return &k_msgs[i];
        }
    }
    die("unknown message", name);
    return NULL;
}

static size_t parse_hex(const char *hex, uint8_t *out, size_t cap)
{
    size_t n = strlen(hex);
    if ((n % 2u) != 0u || n / 2u > cap) {
        die("bad hex", hex);
    }
    for (size_t i = 0; i < n / 2u; ++i) {
        char b[3] = {hex[2 * i], hex[2 * i + 1], 0};
        char *end = NULL;
        out[i] = (uint8_t)strtoul(b, &end, 16);
        if (end != b + 2) {
            die("bad hex", hex);
        }
    }
    return n / 2u;
}

int main(void)
{
    char line[4096];
    while (fgets(line, sizeof(line), stdin) != NULL) {
        char *save = NULL;
        char *cmd = strtok_r(line, " \t\r\n", &save);
        if (cmd == NULL) {
            continue;
        }
        if (strcmp(cmd, "C") == 0) {
            const char *id_s = strtok_r(NULL, " \t\r\n", &save);
            const char *hex = strtok_r(NULL, " \t\r\n", &save);
            uint8_t buf[64];
            size_t n;
            if (id_s == NULL || hex == NULL) {
                die("malformed", "C");
            }
            n = parse_hex(hex, buf, sizeof(buf));
            printf("%02x\n", mrobs_e2e_crc((uint16_t)strtoul(id_s, NULL, 0), buf, (uint32_t)n));
        } else if (strcmp(cmd, "E") == 0) {
            const msg_t *m = find_msg(strtok_r(NULL, " \t\r\n", &save));
            const char *ctr = strtok_r(NULL, " \t\r\n", &save);
            any_msg_t msg;
            uint8_t buf[64];
            mrobs_e2e_tx_t tx;
            char *kv;
            memset(&msg, 0, sizeof(msg));
            memset(buf, 0, sizeof(buf));
            if (ctr == NULL) {
                die("malformed", "E");
            }
            tx.counter = (uint8_t)strtoul(ctr, NULL, 0);
            while ((kv = strtok_r(NULL, " \t\r\n", &save)) != NULL) {
                char *eq = strchr(kv, '=');
                size_t k;
                if (eq == NULL) {
                    die("malformed field", kv);
                }
                *eq = '\0';
                for (k = 0; k < m->n_sigs; ++k) {
                    if (strcmp(m->sigs[k].name, kv) == 0) {
                        m->sigs[k].set(&msg, strtod(eq + 1, NULL));
                        break;
                    }
                }
                if (k == m->n_sigs) {
                    die("unknown field", kv);
                }
            }
            if (m->pack(buf, &msg, sizeof(buf)) != (int)m->e2e->length) {
                die("pack failed", m->name);
            }
            if (mrobs_e2e_protect(m->e2e, &tx, buf, m->e2e->length) != 0) {
                die("protect failed", m->name);
            }
            for (size_t i = 0; i < m->e2e->length; ++i) {
                printf("%02x", buf[i]);
            }
            printf("\n");
        } else if (strcmp(cmd, "D") == 0) {
            const msg_t *m = find_msg(strtok_r(NULL, " \t\r\n", &save));
            const char *hex = strtok_r(NULL, " \t\r\n", &save);
            any_msg_t msg;
            uint8_t buf[64];
            mrobs_e2e_rx_t rx;
            size_t n;
            if (hex == NULL) {
                die("malformed", "D");
            }
            n = parse_hex(hex, buf, sizeof(buf));
            mrobs_e2e_rx_init(&rx, 0u);
            printf("%s", mrobs_e2e_status_name(mrobs_e2e_check(m->e2e, &rx, buf, (uint32_t)n, 0u)));
            memset(&msg, 0, sizeof(msg));
            if (m->unpack(&msg, buf, n) != 0) {
                die("unpack failed", m->name);
            }
            for (size_t k = 0; k < m->n_sigs; ++k) {
                printf(" %s=%.17g", m->sigs[k].name, m->sigs[k].get(&msg));
            }
            printf("\n");
        } else {
            die("unknown command", cmd);
        }
        fflush(stdout);
    }
    return 0;
}
