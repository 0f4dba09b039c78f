// The servo pulses, from Timer1 at /8 (0.5 us ticks) in normal mode, in two banks of six
// channels: compare A pulses channels 0..5 one after the other (Arduino Servo style), compare B
// channels 6..11, each bank in its own 20 ms frame (B half a frame after A), so that six pulses
// of at most 3000 us and their gap always fit: the frame is 20 ms for any widths, and
// servo_millis() counts bank A's frames. Each compare is scheduled from the previous compare,
// not from the counter, so interrupt latency does not add up. New widths are taken in each
// bank's gap: never mid-pulse.
// An edge is a store to the pin's PIN register (which toggles it): the compare interrupt's first
// instructions make the edges prepared for it (the pulse ending, the next starting), then
// re-enable interrupts, so that one bank's edges wait for the other's only those few cycles.
// A pin never changes channel (the core refuses it), so a toggle always finds the pin it expects.
#include <avr/interrupt.h> // ISR, ISR_NAKED, sei, cli
#include <avr/io.h>        // Timer1's registers, PINB, PIND, DDRB, DDRD

#include "../core/controller.h" // controller_t, controller_pulse, CTRL_CHANNELS, CTRL_FRAME_MS
#include "servo.h"              // the interface this file implements

#define FRAME_TICKS 40000u  // 20 ms of 0.5 us
#define IDLE_TICKS 100u     // an unconfigured channel's slot (50 us: the interrupt fits in it)
#define BANK 6              // channels a bank
#define GAP BANK            // a bank's slot after its last channel: the frame's gap
#define BANK_B_AT 20000u    // bank B's frames start half a frame after bank A's
// The rising edge is made 8 cycles (one tick) after the falling one in the same interrupt, so a
// pulse is one tick short of its compares' distance: made up here (measured in simavr, see
// tests/test_firmware_sim.py).
#define SKEW 1u

// What a bank's next compare does, read by its interrupt's first instructions (offsets fixed:
// fall pin register 0..1, its mask 2, rise pin register 3..4, its mask 5). A mask of 0 toggles
// nothing: every compare takes the same cycles to its edges.
typedef struct {
    volatile uint8_t *fall_pin;
    uint8_t fall_mask;
    volatile uint8_t *rise_pin;
    uint8_t rise_mask;
    uint8_t slot; // 0..5 a channel's pulse, GAP the frame's gap
    uint16_t frame_start;
    volatile uint8_t pending_ready; // the main loop's widths wait for this bank's gap
} bank_t;

static volatile bank_t bank[2];
static volatile uint8_t nothing; // the register an edge of no pin writes: a RAM byte
static volatile uint16_t width[CTRL_CHANNELS], pending[CTRL_CHANNELS];
static volatile uint8_t *volatile pin_reg[CTRL_CHANNELS], *volatile pending_reg[CTRL_CHANNELS];
static volatile uint8_t mask[CTRL_CHANNELS], pending_mask[CTRL_CHANNELS];
volatile uint8_t servo_frame_tick;
static volatile uint32_t frames;   // bank A's, since boot
static volatile uint8_t clock_seq; // odd while frames and bank A's frame_start change

/* ---------------------------------------------------------------- pins */

static volatile uint8_t *
pin_reg_of(uint8_t pin)
{
    return pin < 8 ? &PIND : &PINB;
}

static uint8_t
mask_of(uint8_t pin)
{
    return (uint8_t)(1 << (pin < 8 ? pin : pin - 8));
}

/* ---------------------------------------------------------------- interrupts */

// A compare's first instructions: the edges prepared for it, then interrupts on again; then the
// rest in C (bank_next), with every register C may use saved.
#define EDGES_THEN(b, next)                                                                   \
    asm volatile("push r24\n\t"                                                               \
                 "push r30\n\t"                                                               \
                 "push r31\n\t"                                                               \
                 "lds r30, %[e]\n\t"                                                          \
                 "lds r31, %[e]+1\n\t"                                                        \
                 "lds r24, %[e]+2\n\t"                                                        \
                 "st Z, r24\n\t" /* the pulse ending */                                      \
                 "lds r30, %[e]+3\n\t"                                                        \
                 "lds r31, %[e]+4\n\t"                                                        \
                 "lds r24, %[e]+5\n\t"                                                        \
                 "st Z, r24\n\t" /* the next one starting, 8 cycles later */                 \
                 "sei\n\t"                                                                    \
                 "in r24, __SREG__\n\t"                                                       \
                 "push r24\n\t"                                                               \
                 "push r0\n\t"                                                                \
                 "push r1\n\t"                                                                \
                 "clr r1\n\t"                                                                 \
                 "push r18\n\tpush r19\n\tpush r20\n\tpush r21\n\tpush r22\n\tpush r23\n\t"    \
                 "push r25\n\tpush r26\n\tpush r27\n\t"                                         \
                 "call " next "\n\t"                                                          \
                 "pop r27\n\tpop r26\n\tpop r25\n\t"                                            \
                 "pop r23\n\tpop r22\n\tpop r21\n\tpop r20\n\tpop r19\n\tpop r18\n\t"          \
                 "pop r1\n\t"                                                                 \
                 "pop r0\n\t"                                                                 \
                 "pop r24\n\t"                                                                \
                 "out __SREG__, r24\n\t"                                                      \
                 "pop r31\n\t"                                                                \
                 "pop r30\n\t"                                                                \
                 "pop r24\n\t"                                                                \
                 "reti\n\t" ::[e] "i"(&bank[b]))

// After a compare of bank b (its edges made): the bank's next slot, its compare and its edges.
// Interrupts are on: the other bank and the UART may run meanwhile, but not this bank's compare
// again (the next one is at least IDLE_TICKS away).
static inline void
bank_next(uint8_t b, volatile uint16_t *ocr)
{
    volatile bank_t *k = &bank[b];
    uint16_t at = *ocr; // when this compare was due (reading OCR1x does not use TEMP)
    uint8_t s = (uint8_t)(k->slot + 1), first = (uint8_t)(b * BANK), ch = (uint8_t)(first + s);
    uint16_t next;
    if (s > GAP) s = 0, ch = first; // a new frame
    if (s < GAP) {
        if (s == 0) {
            if (b == 0) {
                clock_seq++;
                frames++;
                k->frame_start = at;
                clock_seq++;
                servo_frame_tick = 1;
            } else {
                k->frame_start = at;
            }
        }
        uint16_t w = width[ch];
        next = (uint16_t)(at + (w ? w + SKEW : IDLE_TICKS));
        k->fall_pin = w ? pin_reg[ch] : &nothing;
        k->fall_mask = w ? mask[ch] : 0;
        uint8_t up = s + 1 < GAP && width[ch + 1];
        k->rise_pin = up ? pin_reg[ch + 1] : &nothing;
        k->rise_mask = up ? mask[ch + 1] : 0;
    } else { // the gap: no pulse of this bank is on, so its newest widths and pins go in here
        if (k->pending_ready) {
            for (uint8_t i = first; i < first + BANK; i++) {
                width[i] = pending[i];
                pin_reg[i] = pending_reg[i];
                mask[i] = pending_mask[i];
            }
            k->pending_ready = 0;
        }
        next = (uint16_t)(k->frame_start + FRAME_TICKS);
        k->fall_pin = &nothing;
        k->fall_mask = 0;
        k->rise_pin = width[first] ? pin_reg[first] : &nothing;
        k->rise_mask = width[first] ? mask[first] : 0;
    }
    k->slot = s;
    cli(); // a 16-bit write goes through TEMP, which the other bank's write would overwrite
    *ocr = next;
    sei();
}

static __attribute__((used)) void
bank_a_next(void)
{
    bank_next(0, &OCR1A);
}

static __attribute__((used)) void
bank_b_next(void)
{
    bank_next(1, &OCR1B);
}

ISR(TIMER1_COMPA_vect, ISR_NAKED)
{
    EDGES_THEN(0, "bank_a_next");
}

ISR(TIMER1_COMPB_vect, ISR_NAKED)
{
    EDGES_THEN(1, "bank_b_next");
}

/* ---------------------------------------------------------------- interface */

void
servo_init(void)
{
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
        pin_reg[i] = pending_reg[i] = &nothing;
        mask[i] = pending_mask[i] = 0;
    }
    for (uint8_t b = 0; b < 2; b++) {
        bank[b].fall_pin = bank[b].rise_pin = &nothing;
        bank[b].fall_mask = bank[b].rise_mask = 0;
        bank[b].slot = GAP; // the first compare starts a frame
    }
    TCCR1A = 0;
    TCCR1B = (1 << CS11); // /8: 0.5 us ticks
    OCR1A = 1000;
    OCR1B = 1000 + BANK_B_AT;
    TIMSK1 = (1 << OCIE1A) | (1 << OCIE1B);
}

uint8_t
servo_widths_taken(void)
{
    return !bank[0].pending_ready && !bank[1].pending_ready;
}

void
servo_update(const controller_t *c)
{
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
        pending[i] = controller_pulse(c, i);
        if (c->ch[i].configured) { // its pin an output (low) before its first pulse
            uint8_t pin = c->ch[i].pin;
            pending_reg[i] = pin_reg_of(pin);
            pending_mask[i] = mask_of(pin);
            if (pin < 8) DDRD |= mask_of(pin);
            else DDRB |= mask_of(pin);
        }
    }
    bank[0].pending_ready = bank[1].pending_ready = 1;
}

void
servo_stop(void)
{
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) pending[i] = 0;
    bank[0].pending_ready = bank[1].pending_ready = 1;
}

// Bank A's frames are exactly 20 ms of the timer: this clock is true to it.
uint32_t
servo_millis(void)
{
    uint32_t f;
    uint16_t since;
    uint8_t seq;
    do { // read again if a frame began meanwhile
        seq = clock_seq;
        f = frames;
        uint16_t start = bank[0].frame_start;
        cli(); // TCNT1's two bytes go through TEMP: no compare's OCR write between them
        uint16_t now = TCNT1;
        sei();
        since = (uint16_t)(now - start);
    } while ((seq & 1) || seq != clock_seq);
    // since / 2000, exact for every 16-bit value, as (since * 33555) >> 26 in byte steps:
    // without the division's 200 cycles or a 26-step shift loop
    uint8_t top = (uint8_t)(((uint32_t)since * 33555u) >> 24);
    return f * CTRL_FRAME_MS + (uint8_t)(top >> 2);
}
