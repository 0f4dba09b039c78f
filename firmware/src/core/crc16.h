// CRC-16/CCITT, bit-reflected (0x8408), as avr-libc's _crc_ccitt_update computes it: that
// routine on the chip, the same arithmetic written out for the host build. Inline: the parser
// runs it once per received byte.
#ifndef PENPUPPET_CRC16_H
#define PENPUPPET_CRC16_H

#include <stdint.h> // uint8_t, uint16_t

#define CRC16_INIT 0xFFFF

#ifdef __AVR__
#include <util/crc16.h> // _crc_ccitt_update

static inline uint16_t
crc16_update(uint16_t crc, uint8_t byte)
{
    return _crc_ccitt_update(crc, byte);
}
#else
static inline uint16_t
crc16_update(uint16_t crc, uint8_t byte)
{
    byte ^= (uint8_t)(crc & 0xFF);
    byte ^= (uint8_t)(byte << 4);
    return (uint16_t)((((uint16_t)byte << 8) | (crc >> 8)) ^ (uint8_t)(byte >> 4)
                      ^ ((uint16_t)byte << 3));
}
#endif

#endif
