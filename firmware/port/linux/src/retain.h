/*
 * Retained bias record of mrobs-ecu (--retain FILE): the Linux stand-in for the retained RAM
 * (a no-init section) an ECU keeps over a watchdog or software reset but not over a power cycle.
 *
 * 16 bytes, little-endian: magic "MRBR" (0x5242524D), CRC-32 of the gain table it was learnt with,
 * the bias estimate b [m/s^2] (binary32), CRC-32/ISO-HDLC of the first 12 bytes. The process
 * rewrites it while it runs and zeroes it on a clean stop (SIGINT/SIGTERM, --duration-s,
 * --max-steps: the ignition is off, the next start is at rest); after a kill or crash it is
 * still valid and the next process warm-starts the core with it (observer.h,
 * mrobs_observer_warm_start). Keep FILE on a tmpfs (/run): it then also vanishes with the power.
 */
#ifndef MROBS_ECU_RETAIN_H
#define MROBS_ECU_RETAIN_H

#include <stdint.h>

#define MROBS_RETAIN_BYTES 16u
#define MROBS_RETAIN_MAGIC 0x5242524Du /* "MRBR" little-endian */

/* Encode a record of (gains_crc32, bias_mps2) into buf. */
void mrobs_retain_encode(uint8_t buf[MROBS_RETAIN_BYTES], uint32_t gains_crc32, float bias_mps2);

/* Decode buf: returns 1 and sets *bias_mps2 if the magic and CRC are right, the gain table CRC is
 * gains_crc32 and the bias is finite; 0 otherwise (zeroed, torn or foreign record: a cold start),
 * *bias_mps2 untouched. */
int mrobs_retain_decode(const uint8_t buf[MROBS_RETAIN_BYTES], uint32_t gains_crc32, float *bias_mps2);

/*
 * Stored bias record of mrobs-ecu (--bias-store FILE): the Linux stand-in for the non-volatile
 * memory (EEPROM / data flash) an ECU writes at ignition-off and reads at the next power-up. A
 * sensor bias is a property of the sensors, so the next drive can start with the b this one ended
 * with instead of learning it again (the core's start-up bias estimate is often not significant
 * under model mismatch; tools/mrobs warm-start-study measures what the stored b buys). Same 16-byte
 * layout as the retained record with the magic "MRBS" (0x5342524D), so that neither file is ever
 * taken for the other. Written once, at a clean stop, and only when the last output was VALID (a b
 * still in its hold or warm-up is not a learnt one: the old record is kept); never zeroed.
 */
#define MROBS_BIAS_STORE_MAGIC 0x5342524Du /* "MRBS" little-endian */

/* Encode / decode a stored bias record; decode as mrobs_retain_decode (1: valid for gains_crc32,
 * finite bias; 0 otherwise, *bias_mps2 untouched). */
void mrobs_bias_store_encode(uint8_t buf[MROBS_RETAIN_BYTES], uint32_t gains_crc32, float bias_mps2);
int mrobs_bias_store_decode(const uint8_t buf[MROBS_RETAIN_BYTES], uint32_t gains_crc32, float *bias_mps2);

#endif /* MROBS_ECU_RETAIN_H */
