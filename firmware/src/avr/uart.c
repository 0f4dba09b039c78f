// The UART at 115200 (U2X). The receive interrupt reads the byte (clearing its flag),
// re-enables interrupts so that a servo edge is not held up, and queues it; the main loop feeds
// the core (uart.h). Replies go out through a transmit ring and the data-register-empty
// interrupt: the main loop never waits on the UART (a reply that does not fit is dropped, and
// counted by the core).
#include <avr/interrupt.h> // ISR, ISR_NAKED
#include <avr/io.h>        // UBRR0, UCSR0A..C, UDR0 and their bits

#include "uart.h" // the interface this file implements, UART_RX_SIZE, the receive ring

#define BAUD_UBRR 16 // 16 MHz / (8 * 117647): 115200 within 2.1 %
#define TX_SIZE 64   // a power of two: two status reports (29 bytes each) fit

volatile uint8_t uart_rx_buf[UART_RX_SIZE];
volatile uint8_t uart_rx_head, uart_rx_tail;
static volatile uint8_t tx_buf[TX_SIZE];
static volatile uint8_t tx_head, tx_tail; // head: the main loop's; tail: the interrupt's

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
        [head] "i"(&uart_rx_head), [tail] "i"(&uart_rx_tail), [buf] "i"(uart_rx_buf),
        [wrap] "M"(UART_RX_SIZE - 1));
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

/* ---------------------------------------------------------------- interface */

void
uart_init(void)
{
    UBRR0 = BAUD_UBRR;
    UCSR0A = (1 << U2X0);
    UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
}

// Queues a reply whole for the transmit interrupt, or drops it (returns 0) when it does not fit:
// never a wait, so that a flood of requests cannot hold the main loop up.
uint8_t
uart_send(void *ctx, const uint8_t *frame, uint8_t len)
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
