/*
 * 32-bit register access for the S32K144 drivers. On the target: volatile loads and stores at
 * base + offset. With MROBS_REG_FAKE defined (host tests): calls into a register fake that models
 * the peripheral (write-1-to-clear flags, freeze handshake, mailbox locking, reception), so the
 * same driver source is tested without hardware.
 */
#ifndef MROBS_REG_ACCESS_H
#define MROBS_REG_ACCESS_H

#include <stdint.h>

#ifdef MROBS_REG_FAKE
uint32_t mrobs_reg_fake_read(uintptr_t base, uint32_t offset);
void mrobs_reg_fake_write(uintptr_t base, uint32_t offset, uint32_t value);
#define MROBS_REG_RD(base, off) mrobs_reg_fake_read((base), (off))
#define MROBS_REG_WR(base, off, v) mrobs_reg_fake_write((base), (off), (v))
#else
#define MROBS_REG_RD(base, off) (*(volatile const uint32_t *)((base) + (uintptr_t)(off)))
#define MROBS_REG_WR(base, off, v) (*(volatile uint32_t *)((base) + (uintptr_t)(off)) = (v))
#endif

#endif /* MROBS_REG_ACCESS_H */
