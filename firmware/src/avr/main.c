// The ATmega328P board layer (16 MHz): UART, servo pulses, watchdog, around the portable core.
// - UART at 115200 (U2X): the receive interrupt reads the byte (clearing its flag), re-enables
//   interrupts so that a servo edge is not held up, and queues it; the main loop feeds the core.
//   Replies go out through a transmit ring and the data-register-empty interrupt: the main loop
//   never waits on the UART (a reply that does not fit is dropped, and counted by the core).
// - Timer1 at /8 (0.5 us ticks) in normal mode, in two banks of six channels: compare A pulses
//   channels 0..5 one after the other (Arduino Servo style), compare B channels 6..11, each bank
//   in its own 20 ms frame (B half a frame after A), so that six pulses of at most 3000 us and
//   their gap always fit: the frame is 20 ms for any widths, and millis() counts bank A's frames.
//   Each compare is scheduled from the previous compare, not from the counter, so interrupt
//   latency does not add up. New widths are taken in each bank's gap: never mid-pulse.
// - An edge is a store to the pin's PIN register (which toggles it): the compare interrupt's first
//   instructions make the edges prepared for it (the pulse ending, the next starting), then
//   re-enable interrupts, so that one bank's edges wait for the other's only those few cycles.
//   A pin never changes channel (the core refuses it), so a toggle always finds the pin it expects.
// - The watchdog resets a hung main loop; its resets are counted across reboots. It runs in
//   interrupt-then-reset mode: the first timeout (250 ms without a kick) ends the pulses after
//   the frame in progress, the second resets the chip, so that the reset never cuts a pulse
//   short (a servo would take the short pulse for a position).
#include <avr/interrupt.h> // ISR, sei, cli
#include <avr/io.h>        // registers
#include <avr/wdt.h>       // wdt_disable, wdt_reset

#include "../core/controller.h" // controller_t and its interface

#define BAUD_UBRR 16        // 16 MHz / (8 * 117647): 115200 within 2.1 %
#define FRAME_TICKS 40000u  // 20 ms of 0.5 us
#define IDLE_TICKS 100u     // an unconfigured channel's slot (50 us: the interrupt fits in it)
#define BANK 6              // channels a bank
#define GAP BANK            // a bank's slot after its last channel: the frame's gap
#define BANK_B_AT 20000u    // bank B's frames start half a frame after bank A's
// The rising edge is made 8 cycles (one tick) after the falling one in the same interrupt, so a
// pulse is one tick short of its compares' distance: made up here (measured in simavr, see
// tests/test_firmware_sim.py).
#define SKEW 1u
#define RX_SIZE 128 // a power of two: the receive interrupt wraps with a mask
#define TX_SIZE 64  // a power of two: two status reports (29 bytes each) fit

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

static volatile uint8_t rx_buf[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
static volatile uint8_t tx_buf[TX_SIZE];
static volatile uint8_t tx_head, tx_tail; // head: the main loop's; tail: the interrupt's
static volatile bank_t bank[2];
static volatile uint8_t nothing; // the register an edge of no pin writes: a RAM byte
static volatile uint16_t width[CTRL_CHANNELS], pending[CTRL_CHANNELS];
static volatile uint8_t *volatile pin_reg[CTRL_CHANNELS], *volatile pending_reg[CTRL_CHANNELS];
static volatile uint8_t mask[CTRL_CHANNELS], pending_mask[CTRL_CHANNELS];
static volatile uint8_t frame_tick;
static volatile uint32_t frames;     // bank A's, since boot
static volatile uint8_t clock_seq;   // odd while frames and bank A's frame_start change
static uint32_t resets __attribute__((section(".noinit")));
static uint32_t resets_check __attribute__((section(".noinit")));

static controller_t c;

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

// Naked and in assembly, so that its first instructions read the byte (which clears the
// receive flag: re-enabling interrupts before that would re-enter at once on the chip) and
// re-enable interrupts, before anything else is saved: a servo edge waits only those few
// cycles. Then the byte goes into the ring (dropped if the ring is full), saving only the four
// registers that takes: about 50 cycles in all.
ISR(USART_RX_vect, ISR_NAKED)
{
    asm volatile(
        "push r24\n\t"
        "lds r24, %[udr]\n\t"
        "sei\n\t"
        "push r25\n\t"
        "in r25, __SREG__\n\t"
        "push r25\n\t"
        "push r30\n\t"
        "push r31\n\t"
        "lds r30, %[head]\n\t"  // rx_buf[head] = byte, unless head + 1 == tail
        "mov r25, r30\n\t"
        "inc r25\n\t"
        "andi r25, %[wrap]\n\t"
        "lds r31, %[tail]\n\t"
        "cp r25, r31\n\t"
        "breq 1f\n\t"
        "ldi r31, 0\n\t"
        "subi r30, lo8(-(%[buf]))\n\t"
        "sbci r31, hi8(-(%[buf]))\n\t"
        "st Z, r24\n\t"
        "sts %[head], r25\n\t"
        "1:\n\t"
        "pop r31\n\t"
        "pop r30\n\t"
        "pop r25\n\t"
        "out __SREG__, r25\n\t"
        "pop r25\n\t"
        "pop r24\n\t"
        "reti\n\t" ::[udr] "n"(_SFR_MEM_ADDR(UDR0)),
        [head] "i"(&rx_head), [tail] "i"(&rx_tail), [buf] "i"(rx_buf), [wrap] "M"(RX_SIZE - 1));
}

// The transmit interrupt (data register empty), naked for the same reason: it turns itself off
// and re-enables interrupts first (the flag stays set while the register is empty, so it would
// re-enter at once), then sends the ring's next byte and turns itself on again while bytes are
// left. The main loop only queues a reply and turns it on: it never waits on the UART.
ISR(USART_UDRE_vect, ISR_NAKED)
{
    asm volatile(
        "push r24\n\t"
        "in r24, __SREG__\n\t"
        "push r24\n\t"
        "lds r24, %[ucsrb]\n\t"
        "andi r24, %[off]\n\t"
        "sts %[ucsrb], r24\n\t"
        "sei\n\t"
        "push r25\n\t"
        "push r30\n\t"
        "push r31\n\t"
        "lds r30, %[tail]\n\t"
        "lds r25, %[head]\n\t"
        "cp r30, r25\n\t"
        "breq 1f\n\t"           // empty: stays off
        "ldi r31, 0\n\t"
        "subi r30, lo8(-(%[buf]))\n\t"
        "sbci r31, hi8(-(%[buf]))\n\t"
        "ld r24, Z\n\t"
        "sts %[udr], r24\n\t"
        "lds r30, %[tail]\n\t"
        "inc r30\n\t"
        "andi r30, %[wrap]\n\t"
        "sts %[tail], r30\n\t"
        "cp r30, r25\n\t"
        "breq 1f\n\t"           // that was the last one
        "lds r24, %[ucsrb]\n\t"
        "ori r24, %[on]\n\t"
        "sts %[ucsrb], r24\n\t"
        "1:\n\t"
        "pop r31\n\t"
        "pop r30\n\t"
        "pop r25\n\t"
        "pop r24\n\t"
        "out __SREG__, r24\n\t"
        "pop r24\n\t"
        "reti\n\t" ::[udr] "n"(_SFR_MEM_ADDR(UDR0)),
        [ucsrb] "n"(_SFR_MEM_ADDR(UCSR0B)), [off] "M"(0xFF & ~(1 << UDRIE0)),
        [on] "M"(1 << UDRIE0), [head] "i"(&tx_head), [tail] "i"(&tx_tail), [buf] "i"(tx_buf),
        [wrap] "M"(TX_SIZE - 1));
}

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
                frame_tick = 1;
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

__attribute__((used)) void
bank_a_next(void)
{
    bank_next(0, &OCR1A);
}

__attribute__((used)) void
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

// The watchdog's first timeout: the main loop has hung. This frame's pulses end whole; from the
// next frame none (widths of 0 taken in each bank's gap, as new widths always are). The next
// timeout resets the chip.
ISR(WDT_vect)
{
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) pending[i] = 0;
    bank[0].pending_ready = bank[1].pending_ready = 1;
}

/* ---------------------------------------------------------------- board */

// Queues a reply whole for the transmit interrupt, or drops it (returns 0) when it does not fit:
// never a wait, so that a flood of requests cannot hold the main loop up.
static uint8_t
send(void *ctx, const uint8_t *frame, uint8_t len)
{
    (void)ctx;
    uint8_t head = tx_head, used = (uint8_t)((head - tx_tail) & (TX_SIZE - 1));
    if (len > TX_SIZE - 1 - used) return 0;
    for (uint8_t i = 0; i < len; i++) {
        tx_buf[head] = frame[i];
        head = (uint8_t)((head + 1) & (TX_SIZE - 1));
    }
    tx_head = head;
    UCSR0B |= (1 << UDRIE0); // (the interrupt only ever clears this bit back: no race harms)
    return 1;
}

// Bank A's frames are exactly 20 ms of the timer: millis() is true to it.
static uint32_t
millis(void)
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

int
main(void)
{
    uint8_t reset_cause = MCUSR;
    MCUSR = 0;
    wdt_disable();
    if (resets_check != ~resets) resets = 0; // RAM was not kept: a power-up
    if (reset_cause & (1 << WDRF)) resets++;
    resets_check = ~resets;

    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
        pin_reg[i] = pending_reg[i] = &nothing;
        mask[i] = pending_mask[i] = 0;
    }
    for (uint8_t b = 0; b < 2; b++) {
        bank[b].fall_pin = bank[b].rise_pin = &nothing;
        bank[b].fall_mask = bank[b].rise_mask = 0;
        bank[b].slot = GAP; // the first compare starts a frame
    }
    UBRR0 = BAUD_UBRR;
    UCSR0A = (1 << U2X0);
    UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
    TCCR1A = 0;
    TCCR1B = (1 << CS11); // /8: 0.5 us ticks
    OCR1A = 1000;
    OCR1B = 1000 + BANK_B_AT;
    TIMSK1 = (1 << OCIE1A) | (1 << OCIE1B);
    controller_init(&c, 1, 0x61767231u /* "avr1" */, (uint16_t)resets, send, 0);
    wdt_reset(); // interrupt, then reset, after 250 ms (the timed sequence, interrupts off)
    WDTCSR = (1 << WDCE) | (1 << WDE);
    WDTCSR = (1 << WDIE) | (1 << WDE) | (1 << WDP2);
    sei();
    for (;;) {
        wdt_reset();
        if (rx_tail != rx_head) {
            controller_set_time(&c, millis());
            do {
                uint8_t b = rx_buf[rx_tail];
                rx_tail = (uint8_t)((rx_tail + 1) & (RX_SIZE - 1));
                controller_receive_byte(&c, b);
            } while (rx_tail != rx_head);
        }
        // once both banks have taken the last widths: each slew step reaches the pins, never
        // two in one frame (a late main loop repeats a frame's widths instead)
        if (frame_tick && !bank[0].pending_ready && !bank[1].pending_ready) {
            frame_tick = 0;
            controller_frame(&c, millis());
            for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
                pending[i] = controller_pulse(&c, i);
                if (c.ch[i].configured) { // its pin an output (low) before its first pulse
                    uint8_t pin = c.ch[i].pin;
                    pending_reg[i] = pin_reg_of(pin);
                    pending_mask[i] = mask_of(pin);
                    if (pin < 8) DDRD |= mask_of(pin);
                    else DDRB |= mask_of(pin);
                }
            }
            bank[0].pending_ready = bank[1].pending_ready = 1;
        }
    }
}
