// The servo pulses: Timer1 at /8 (0.5 us ticks) pulsing two banks of six channels from its two
// compares, each bank in its own 20 ms frame; and the millisecond clock those frames keep.
#ifndef PENPUPPET_AVR_SERVO_H
#define PENPUPPET_AVR_SERVO_H

#include <stdint.h> // uint8_t, uint32_t

#include "../core/controller.h" // controller_t

// Starts Timer1 and both banks with no pin pulsed. Interrupts stay off until the caller
// enables them.
void servo_init(void);

// Set by bank A's compare when a frame begins; cleared by the main loop when it takes that
// frame's slew step. Polled on every turn of the main loop: a variable, not a call.
extern volatile uint8_t servo_frame_tick;

// Whether both banks have taken the widths last committed (each takes them in its gap).
uint8_t servo_widths_taken(void);

// The next frame's widths, the controller's pulses, and their pins (a configured channel's pin
// made an output, low, before its first pulse): each bank takes them in its next gap.
void servo_update(const controller_t *c);

// Ends the pulses: this frame's end whole, from the next frame none (for the watchdog's
// interrupt; the widths go in at each bank's gap, as new widths always do).
void servo_stop(void);

// Milliseconds since start: bank A's frames are exactly 20 ms of the timer, so this is true to
// it.
uint32_t servo_millis(void);

#endif
