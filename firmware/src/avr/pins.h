// The trigger pins: inputs with their pull-ups on, read low when a button or a sensor pulls
// them to ground. Pins 2..13 are D2..D13, 14..19 are A0..A5.
#ifndef PENPUPPET_AVR_PINS_H
#define PENPUPPET_AVR_PINS_H

#include <stdint.h> // uint32_t

// The pins of `mask` (bit n: pin n) made inputs with their pull-ups on.
void pins_pull_up(uint32_t mask);

// Of the pins of `mask`, those that read low (bit n: pin n).
uint32_t pins_low(uint32_t mask);

#endif
