// The UART at 115200 (U2X): a receive ring the main loop reads, and replies sent from a transmit
// ring by the data-register-empty interrupt, so that the main loop never waits on the UART.
#ifndef PENPUPPET_AVR_UART_H
#define PENPUPPET_AVR_UART_H

#include <stdint.h> // uint8_t

#define UART_RX_SIZE 128 // a power of two: the receive interrupt wraps with a mask

// Sets the baud rate and the frame format, and turns the receiver (with its interrupt) and the
// transmitter on. Interrupts stay off until the caller enables them.
void uart_init(void);

// Queues a reply whole for the transmit interrupt, or drops it (returns 0) when it does not fit:
// never a wait. The controller's send function (ctrl_send_fn); ctx is unused.
uint8_t uart_send(void *ctx, const uint8_t *frame, uint8_t len);

// The receive ring: written by the receive interrupt (head), read by the main loop (tail)
// through the two functions below. They are inline, so the ring is declared here for them: a
// call per byte would lengthen every byte's way to the core. Nothing else touches it.
extern volatile uint8_t uart_rx_buf[UART_RX_SIZE];
extern volatile uint8_t uart_rx_head, uart_rx_tail;

// Whether a received byte is waiting.
static inline uint8_t
uart_rx_ready(void)
{
    return uart_rx_tail != uart_rx_head;
}

// The oldest received byte, taken off the ring (only when uart_rx_ready).
static inline uint8_t
uart_rx_take(void)
{
    uint8_t b = uart_rx_buf[uart_rx_tail];
    uart_rx_tail = (uint8_t)((uart_rx_tail + 1) & (UART_RX_SIZE - 1));
    return b;
}

#endif
