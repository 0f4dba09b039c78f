// The watchdog resets a hung main loop; its resets are counted across reboots. It runs in
// interrupt-then-reset mode: the first timeout (250 ms without a kick) ends the pulses after
// the frame in progress, the second resets the chip, so that the reset never cuts a pulse
// short (a servo would take the short pulse for a position).
#include <avr/interrupt.h> // ISR
#include <avr/io.h>        // MCUSR, WDTCSR and their bits
#include <avr/wdt.h>       // wdt_disable, wdt_reset

#include "servo.h"    // servo_stop
#include "watchdog.h" // the interface this file implements

static uint32_t resets __attribute__((section(".noinit")));
static uint32_t resets_check __attribute__((section(".noinit")));

// The watchdog's first timeout: the main loop has hung. This frame's pulses end whole; from the
// next frame none (widths of 0 taken in each bank's gap, as new widths always are). The next
// timeout resets the chip.
ISR(WDT_vect)
{
    servo_stop();
}

uint16_t
watchdog_boot(void)
{
    uint8_t reset_cause = MCUSR;
    MCUSR = 0;
    wdt_disable();
    if (resets_check != ~resets) resets = 0; // RAM was not kept: a power-up
    if (reset_cause & (1 << WDRF)) resets++;
    resets_check = ~resets;
    return (uint16_t)resets;
}

void
watchdog_start(void)
{
    wdt_reset(); // interrupt, then reset, after 250 ms (the timed sequence, interrupts off)
    WDTCSR = (1 << WDCE) | (1 << WDE);
    WDTCSR = (1 << WDIE) | (1 << WDE) | (1 << WDP2);
}
