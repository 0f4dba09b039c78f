// The watchdog: it resets a hung main loop, and its resets are counted across reboots.
#ifndef PENPUPPET_AVR_WATCHDOG_H
#define PENPUPPET_AVR_WATCHDOG_H

#include <avr/wdt.h> // wdt_reset
#include <stdint.h>  // uint16_t

// At boot, before anything else: stops a watchdog left running by the reset, and returns how
// many times it has reset the chip since power-up.
uint16_t watchdog_boot(void);

// Starts it in interrupt-then-reset mode: after 250 ms without a kick the pulses end, after
// another 250 ms the chip resets.
void watchdog_start(void);

// The main loop's kick, every turn: one instruction, inline.
static inline void
watchdog_kick(void)
{
    wdt_reset();
}

#endif
