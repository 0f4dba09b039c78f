// CRC-16/CCITT for the link frames (PROTOCOL.md): avr-libc's own routine on the chip, the same
// arithmetic written out for the host build.
#include "crc16.h" // crc16_update

#ifdef __AVR__
#include <util/crc16.h> // _crc_ccitt_update

uint16_t
crc16_update(uint16_t crc, uint8_t byte)
{
    return _crc_ccitt_update(crc, byte);
}
#else
uint16_t
crc16_update(uint16_t crc, uint8_t byte)
{
    byte ^= (uint8_t)(crc & 0xFF);
    byte ^= (uint8_t)(byte << 4);
    return (uint16_t)((((uint16_t)byte << 8) | (crc >> 8)) ^ (uint8_t)(byte >> 4)
                      ^ ((uint16_t)byte << 3));
}
#endif
