// The trigger pins (pins.h): D2..D7 on port D, D8..D13 on port B, A0..A5 on port C.
#include <avr/io.h> // DDRx, PORTx, PINx

#include "pins.h" // the interface this file implements

void
pins_pull_up(uint32_t mask)
{
    for (uint8_t pin = 2; pin < 20; pin++) {
        if (!(mask & (1UL << pin))) continue;
        if (pin < 8) {
            DDRD &= (uint8_t)~(1 << pin);
            PORTD |= (uint8_t)(1 << pin);
        } else if (pin < 14) {
            DDRB &= (uint8_t)~(1 << (pin - 8));
            PORTB |= (uint8_t)(1 << (pin - 8));
        } else {
            DDRC &= (uint8_t)~(1 << (pin - 14));
            PORTC |= (uint8_t)(1 << (pin - 14));
        }
    }
}

uint32_t
pins_low(uint32_t mask)
{
    uint32_t high = ((uint32_t)PIND) | ((uint32_t)(PINB & 0x3F) << 8)
                    | ((uint32_t)(PINC & 0x3F) << 14);
    return ~high & mask;
}
