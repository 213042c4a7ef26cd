/* mrobs — E2E protection (profile 11 style). See mrobs/can_e2e.h for the rules. */
#include "mrobs/can_e2e.h"

#include <stddef.h>

#define CRC8_J1850_POLY 0x1Du
#define CRC8_J1850_INIT 0xFFu
#define CRC8_J1850_XOROUT 0xFFu

static uint32_t sat_add(uint32_t a, uint32_t b)
{
    return (a > (UINT32_MAX - b)) ? UINT32_MAX : (a + b);
}

uint8_t mrobs_crc8_j1850_update(uint8_t crc_in, const uint8_t *data, uint32_t len)
{
    uint32_t crc = crc_in;
    if (data == NULL) {
        return crc_in;
    }
    /* Bitwise MSB-first: at most 64 bytes x 8 bits per frame, no table to get wrong. */
    for (uint32_t i = 0u; i < len; ++i) {
        crc ^= data[i];
        for (uint32_t b = 0u; b < 8u; ++b) {
            crc = ((crc & 0x80u) != 0u) ? ((crc << 1) ^ CRC8_J1850_POLY) : (crc << 1);
            crc &= 0xFFu;
        }
    }
    return (uint8_t)crc;
}

uint8_t mrobs_e2e_crc(uint16_t data_id, const uint8_t *data, uint32_t len)
{
    uint8_t id_bytes[2];
    uint8_t crc;
    if ((data == NULL) || (len < MROBS_E2E_MIN_LENGTH) || (len > MROBS_E2E_MAX_LENGTH)) {
        return 0u;
    }
    id_bytes[0] = (uint8_t)(data_id & 0xFFu);
    id_bytes[1] = (uint8_t)(data_id >> 8);
    crc = mrobs_crc8_j1850_update(CRC8_J1850_INIT, id_bytes, 2u);
    crc = mrobs_crc8_j1850_update(crc, &data[1], len - 1u);
    return (uint8_t)(crc ^ CRC8_J1850_XOROUT);
}

int32_t mrobs_e2e_config_ok(const mrobs_e2e_config_t *cfg)
{
    if (cfg == NULL) {
        return 0;
    }
    if ((cfg->length < MROBS_E2E_MIN_LENGTH) || (cfg->length > MROBS_E2E_MAX_LENGTH)) {
        return 0;
    }
    if ((cfg->max_delta_counter < 1u) || (cfg->max_delta_counter >= MROBS_E2E_COUNTER_MODULO)) {
        return 0;
    }
    return 1;
}

int32_t mrobs_e2e_protect(const mrobs_e2e_config_t *cfg, mrobs_e2e_tx_t *tx, uint8_t *data, uint32_t len)
{
    if ((mrobs_e2e_config_ok(cfg) == 0) || (tx == NULL) || (data == NULL) || (len != cfg->length)) {
        return -1;
    }
    if (tx->counter >= MROBS_E2E_COUNTER_MODULO) {
        tx->counter = 0u; /* corrupted sender state: restart the sequence */
    }
    data[1] = (uint8_t)((data[1] & 0xF0u) | tx->counter);
    data[0] = mrobs_e2e_crc(cfg->data_id, data, len);
    tx->counter = (uint8_t)((tx->counter + 1u) % MROBS_E2E_COUNTER_MODULO);
    return 0;
}

void mrobs_e2e_rx_init(mrobs_e2e_rx_t *rx, uint32_t now_us)
{
    if (rx == NULL) {
        return;
    }
    rx->last_accept_us = now_us;
    rx->ref_counter = 0u;
    rx->synced = 0u;
    rx->timed_out = 0u;
    rx->reserved = 0u;
    rx->accepted = 0u;
    rx->lost = 0u;
    rx->repeated = 0u;
    rx->wrong_sequence = 0u;
    rx->crc_errors = 0u;
    rx->length_errors = 0u;
    rx->timeouts = 0u;
}

mrobs_e2e_status_t mrobs_e2e_check(const mrobs_e2e_config_t *cfg, mrobs_e2e_rx_t *rx, const uint8_t *data,
                                   uint32_t len, uint32_t now_us)
{
    uint8_t counter;
    uint32_t delta;
    if ((mrobs_e2e_config_ok(cfg) == 0) || (rx == NULL) || (data == NULL)) {
        return MROBS_E2E_BAD_ARGUMENT;
    }
    if (len != cfg->length) {
        rx->length_errors = sat_add(rx->length_errors, 1u);
        return MROBS_E2E_BAD_LENGTH;
    }
    if (data[0] != mrobs_e2e_crc(cfg->data_id, data, len)) {
        rx->crc_errors = sat_add(rx->crc_errors, 1u);
        return MROBS_E2E_BAD_CRC;
    }
    counter = (uint8_t)(data[1] & 0x0Fu);
    if (counter >= MROBS_E2E_COUNTER_MODULO) {
        rx->length_errors = sat_add(rx->length_errors, 1u);
        return MROBS_E2E_BAD_COUNTER;
    }
    if (rx->synced == 0u) {
        rx->synced = 1u;
        rx->timed_out = 0u;
        rx->ref_counter = counter;
        rx->last_accept_us = now_us;
        rx->accepted = sat_add(rx->accepted, 1u);
        return MROBS_E2E_INITIAL;
    }
    delta = ((uint32_t)counter + MROBS_E2E_COUNTER_MODULO - rx->ref_counter) % MROBS_E2E_COUNTER_MODULO;
    if (delta == 0u) {
        rx->repeated = sat_add(rx->repeated, 1u);
        return MROBS_E2E_REPEATED;
    }
    if (delta > cfg->max_delta_counter) {
        /* Resynchronise on this counter so that one jump costs one frame, not a timeout. */
        rx->ref_counter = counter;
        rx->wrong_sequence = sat_add(rx->wrong_sequence, 1u);
        return MROBS_E2E_WRONG_SEQUENCE;
    }
    rx->ref_counter = counter;
    rx->last_accept_us = now_us;
    rx->accepted = sat_add(rx->accepted, 1u);
    if (delta > 1u) {
        rx->lost = sat_add(rx->lost, delta - 1u);
        return MROBS_E2E_OK_SOME_LOST;
    }
    return MROBS_E2E_OK;
}

int32_t mrobs_e2e_accepted(mrobs_e2e_status_t st)
{
    return ((st == MROBS_E2E_OK) || (st == MROBS_E2E_OK_SOME_LOST) || (st == MROBS_E2E_INITIAL)) ? 1 : 0;
}

int32_t mrobs_e2e_update_timeout(const mrobs_e2e_config_t *cfg, mrobs_e2e_rx_t *rx, uint32_t now_us)
{
    uint32_t age_us;
    if ((cfg == NULL) || (rx == NULL)) {
        return 1;
    }
    if (cfg->timeout_us == 0u) {
        return 0;
    }
    age_us = now_us - rx->last_accept_us; /* wrap-safe modulo 2^32 */
    if (age_us > cfg->timeout_us) {
        if (rx->timed_out == 0u) {
            rx->timed_out = 1u;
            rx->timeouts = sat_add(rx->timeouts, 1u);
        }
        rx->synced = 0u; /* the counter reference is stale after a timeout */
        return 1;
    }
    return (rx->timed_out != 0u) ? 1 : 0;
}

const char *mrobs_e2e_status_name(mrobs_e2e_status_t st)
{
    switch (st) {
    case MROBS_E2E_OK:
        return "OK";
    case MROBS_E2E_OK_SOME_LOST:
        return "OK_SOME_LOST";
    case MROBS_E2E_INITIAL:
        return "INITIAL";
    case MROBS_E2E_REPEATED:
        return "REPEATED";
    case MROBS_E2E_WRONG_SEQUENCE:
        return "WRONG_SEQUENCE";
    case MROBS_E2E_BAD_CRC:
        return "BAD_CRC";
    case MROBS_E2E_BAD_LENGTH:
        return "BAD_LENGTH";
    case MROBS_E2E_BAD_COUNTER:
        return "BAD_COUNTER";
    case MROBS_E2E_BAD_ARGUMENT:
        return "BAD_ARGUMENT";
    default:
        return "unknown";
    }
}
