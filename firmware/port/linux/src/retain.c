/* Retained and stored bias records (retain.h): encoding only; the file I/O is in ecu_main.c. */
#include "retain.h"

#include <string.h>

#include "mrobs/observer.h" /* mrobs_crc32 */

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
    p[2] = (uint8_t)((v >> 16) & 0xFFu);
    p[3] = (uint8_t)((v >> 24) & 0xFFu);
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void record_encode(uint8_t buf[MROBS_RETAIN_BYTES], uint32_t magic, uint32_t gains_crc32,
                          float bias_mps2)
{
    uint32_t bits;
    memcpy(&bits, &bias_mps2, sizeof(bits));
    put_u32(&buf[0], magic);
    put_u32(&buf[4], gains_crc32);
    put_u32(&buf[8], bits);
    put_u32(&buf[12], mrobs_crc32(buf, 12u));
}

static int record_decode(const uint8_t buf[MROBS_RETAIN_BYTES], uint32_t magic, uint32_t gains_crc32,
                         float *bias_mps2)
{
    uint32_t bits;
    if ((get_u32(&buf[0]) != magic) || (get_u32(&buf[12]) != mrobs_crc32(buf, 12u)) ||
        (get_u32(&buf[4]) != gains_crc32)) {
        return 0;
    }
    bits = get_u32(&buf[8]);
    if (((bits >> 23) & 0xFFu) == 0xFFu) { /* NaN or Inf: exponent all ones */
        return 0;
    }
    memcpy(bias_mps2, &bits, sizeof(*bias_mps2));
    return 1;
}

void mrobs_retain_encode(uint8_t buf[MROBS_RETAIN_BYTES], uint32_t gains_crc32, float bias_mps2)
{
    record_encode(buf, MROBS_RETAIN_MAGIC, gains_crc32, bias_mps2);
}

int mrobs_retain_decode(const uint8_t buf[MROBS_RETAIN_BYTES], uint32_t gains_crc32, float *bias_mps2)
{
    return record_decode(buf, MROBS_RETAIN_MAGIC, gains_crc32, bias_mps2);
}

void mrobs_bias_store_encode(uint8_t buf[MROBS_RETAIN_BYTES], uint32_t gains_crc32, float bias_mps2)
{
    record_encode(buf, MROBS_BIAS_STORE_MAGIC, gains_crc32, bias_mps2);
}

int mrobs_bias_store_decode(const uint8_t buf[MROBS_RETAIN_BYTES], uint32_t gains_crc32, float *bias_mps2)
{
    return record_decode(buf, MROBS_BIAS_STORE_MAGIC, gains_crc32, bias_mps2);
}
