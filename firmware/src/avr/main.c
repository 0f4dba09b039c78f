// The ATmega328P board layer (16 MHz): UART, servo pulses, watchdog, around the portable core.
// - UART at 115200 (U2X): the receive interrupt reads the byte (clearing its flag), re-enables
//   interrupts so that a servo edge is not held up, and queues it; the main loop feeds the core.
// - Timer1 at /8 (0.5 us ticks) in normal mode; its compare-A interrupt ends one channel's pulse
//   and starts the next (Arduino Servo style, channel n on pin D(n+2)). Each compare is scheduled
//   from the previous compare, not from the counter, so interrupt latency does not add up. New
//   widths are taken only at the start of a 20 ms frame: never mid-pulse.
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
#define IDLE_TICKS 40u      // an unconfigured channel's slot
// The rising edge comes a fixed number of cycles after the compare, more when the previous
// channel's falling edge came first in the same interrupt; these ticks make up for it
// (measured in simavr, see tests/test_firmware_sim.py).
#define SKEW_AFTER_FALL 5u // the previous channel's pulse ended in this interrupt
#define SKEW_AFTER_IDLE 3u // the previous channel is not pulsing
#define SKEW_ALONE 1u      // channel 0, after the frame's gap
#define RX_SIZE 128 // a power of two: the receive interrupt wraps with a mask
#define TX_SIZE 64  // a power of two: two status reports (29 bytes each) fit

static volatile uint8_t rx_buf[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
static volatile uint8_t tx_buf[TX_SIZE];
static volatile uint8_t tx_head, tx_tail; // head: the main loop's; tail: the interrupt's
static volatile uint16_t width[CTRL_CHANNELS], pending[CTRL_CHANNELS];
static volatile uint8_t pending_ready, frame_tick;
static volatile uint32_t frames;
static volatile uint8_t slot = CTRL_CHANNELS + 1;
static volatile uint16_t frame_start;
static uint8_t pin_of[CTRL_CHANNELS];
static volatile uint8_t *volatile port[CTRL_CHANNELS]; // precomputed: an edge is a few cycles
static volatile uint8_t mask[CTRL_CHANNELS];
static uint32_t resets __attribute__((section(".noinit")));
static uint32_t resets_check __attribute__((section(".noinit")));

static controller_t c;

/* ---------------------------------------------------------------- pins */

static volatile uint8_t *
port_of(uint8_t pin)
{
    return pin < 8 ? &PORTD : &PORTB;
}

static uint8_t
mask_of(uint8_t pin)
{
    return (uint8_t)(1 << (pin < 8 ? pin : pin - 8));
}

static void
pin_low(uint8_t ch)
{
    *port_of(pin_of[ch]) &= (uint8_t)~mask_of(pin_of[ch]);
}

static void
set_pin(uint8_t ch, uint8_t pin)
{
    pin_of[ch] = pin;
    port[ch] = port_of(pin);
    mask[ch] = mask_of(pin);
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

ISR(TIMER1_COMPA_vect)
{
    uint16_t at = OCR1A; // when this compare was due
    uint8_t s = slot, skew = SKEW_ALONE;
    if (s < CTRL_CHANNELS) {
        if (width[s]) {
            *port[s] &= (uint8_t)~mask[s]; // the falling edge
            skew = SKEW_AFTER_FALL;
        } else {
            skew = SKEW_AFTER_IDLE;
        }
    }
    s++;
    if (s > CTRL_CHANNELS) s = 0; // a new frame
    if (s < CTRL_CHANNELS) {
        uint16_t w = width[s];
        if (w) {
            *port[s] |= mask[s]; // the rising edge
            OCR1A = (uint16_t)(at + w + skew);
        } else {
            OCR1A = (uint16_t)(at + IDLE_TICKS);
        }
        if (s == 0) { // after the edge: nothing may delay it
            frame_start = at;
            frames++;
            frame_tick = 1;
        }
    } else { // the gap to the frame's end: no pulse is on, so the newest widths go in here
        if (pending_ready) {
            for (uint8_t i = 0; i < CTRL_CHANNELS; i++) width[i] = pending[i];
            pending_ready = 0;
        }
        OCR1A = (uint16_t)(frame_start + FRAME_TICKS);
    }
    slot = s;
}

// The watchdog's first timeout: the main loop has hung. This frame's pulses end whole; from the
// next frame none (widths of 0 taken in the frame's gap, as new widths always are; the timer
// interrupt does not nest with this one). The next timeout resets the chip.
ISR(WDT_vect)
{
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) pending[i] = 0;
    pending_ready = 1;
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

static uint32_t
millis(void)
{
    uint32_t f;
    uint16_t since;
    do { // read again if a frame began meanwhile: no cli, so no delayed servo edge
        f = frames;
        since = (uint16_t)(TCNT1 - frame_start);
    } while (f != frames);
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

    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) set_pin(i, (uint8_t)(i + 2));
    UBRR0 = BAUD_UBRR;
    UCSR0A = (1 << U2X0);
    UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
    TCCR1A = 0;
    TCCR1B = (1 << CS11); // /8: 0.5 us ticks
    OCR1A = 1000;
    TIMSK1 = (1 << OCIE1A);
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
        // once the interrupt has taken the last widths: each slew step reaches the pins, never
        // two in one frame (a late main loop repeats a frame's widths instead)
        if (frame_tick && !pending_ready) {
            frame_tick = 0;
            controller_frame(&c, millis());
            uint16_t next[CTRL_CHANNELS];
            for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
                next[i] = controller_pulse(&c, i);
                if (c.ch[i].configured) { // its pin an output; pins 2..13 only
                    uint8_t pin = c.ch[i].pin < 2 || c.ch[i].pin > 13 ? (uint8_t)(i + 2) : c.ch[i].pin;
                    if (pin != pin_of[i]) {
                        cli();
                        pin_low(i);
                        set_pin(i, pin);
                        sei();
                    }
                    if (pin < 8) DDRD |= mask_of(pin);
                    else DDRB |= mask_of(pin);
                }
            }
            if (!pending_ready) { // the ISR has taken the last ones: these may be written freely
                for (uint8_t i = 0; i < CTRL_CHANNELS; i++) pending[i] = next[i];
                pending_ready = 1;
            }
        }
    }
}
