// CRC-16/CCITT, bit-reflected (0x8408), as avr-libc's _crc_ccitt_update computes it
#ifndef PENPUPPET_CRC16_H
#define PENPUPPET_CRC16_H

#include <stdint.h> // uint8_t, uint16_t

#define CRC16_INIT 0xFFFF

uint16_t crc16_update(uint16_t crc, uint8_t byte);

#endif
