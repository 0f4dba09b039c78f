// The simavr harness: runs the real firmware ELF on a simulated ATmega328P at 16 MHz, bridges its
// UART to a pseudo-terminal (printed first as "pty: PATH"), and timestamps every edge of the
// servo pins (D2..D13) in CPU cycles; with --pulses FILE each pulse becomes a JSON line
// {"t_us", "channel", "width_us"} (simulated time). A separate tool: simavr is GPL-3.
//
// The bridge is a model of the wire, not simavr's uart_pty: bytes from the pty reach the UART
// one per frame time at --baud (115200 by default), as from a USB-serial adapter. uart_pty
// stalls for good once more than its 512-byte FIFO arrives at once (its thread only refills
// after a select() that did not time out).
#include <fcntl.h>  // fcntl, O_NONBLOCK
#include <pty.h>    // openpty
#include <termios.h> // cfmakeraw
#include <errno.h>  // errno, EINTR
#include <signal.h> // signal
#include <stdint.h> // uint64_t
#include <stdio.h>  // printf, fprintf
#include <stdlib.h> // exit
#include <string.h> // strcmp
#include <unistd.h> // dup, dup2

#include <avr_ioport.h> // AVR_IOCTL_IOPORT_GETIRQ
#include <sim_avr.h>    // avr_t, avr_run
#include <sim_elf.h>    // elf_read_firmware
#include <avr_uart.h>   // AVR_IOCTL_UART_GETIRQ, UART_IRQ_*

static avr_t *avr;
static int master = -1;
static avr_irq_t *uart_in;
static uint8_t wire[256]; // read from the pty, not yet on the wire
static int wire_len, wire_done;
static uint64_t next_byte; // the cycle the wire can deliver its next byte
static int uart_full;      // simavr's receive FIFO said it is full (XOFF)
static FILE *pulses;
static uint64_t rise[14];
static volatile sig_atomic_t stopping;

static void
on_signal(int sig)
{
    (void)sig;
    stopping = 1;
}

static void
uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    uint8_t b = (uint8_t)value;
    while (write(master, &b, 1) < 0 && errno == EINTR) {
    }
}

// One 8N1 frame (10 bits) in CPU cycles at the host's baud. (simavr 1.6 derives its own byte
// time from UBRR0 wrongly, about 100 cycles at 115200, so the wire sets the pace, not it.)
static uint64_t wire_cycles_per_byte = 16000000ull * 10 / 115200;

static uint64_t
cycles_per_byte(void)
{
    return wire_cycles_per_byte;
}

static void
uart_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (value) uart_full = 1;
}

// Called between instructions: puts the next byte on the wire when its time has come.
static void
wire_step(void)
{
    if (avr->cycle < next_byte) return;
    if (uart_full) { // simavr hands bytes to the firmware slower than the line delivers them
        uart_full = 0; // (and raises XON only when UCSR0A is read): wait, then try again
        next_byte = avr->cycle + 8 * cycles_per_byte();
        return;
    }
    if (wire_done == wire_len) {
        ssize_t n = read(master, wire, sizeof wire);
        wire_len = n > 0 ? (int)n : 0;
        wire_done = 0;
        if (!wire_len) { // idle line: look again in a byte time
            next_byte = avr->cycle + cycles_per_byte();
            return;
        }
    }
    avr_raise_irq(uart_in, wire[wire_done++]);
    next_byte = avr->cycle + cycles_per_byte();
}

static void
edge(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    int pin = (int)(intptr_t)param;
    uint64_t now = avr->cycle;
    if (value) {
        rise[pin] = now;
    } else if (rise[pin] && pulses) {
        fprintf(pulses, "{\"t_us\": %.3f, \"channel\": %d, \"width_us\": %.4f, \"cycles\": %llu}\n",
                rise[pin] / 16.0, pin - 2, (now - rise[pin]) / 16.0,
                (unsigned long long)(now - rise[pin]));
        fflush(pulses);
    }
}

int
main(int argc, char **argv)
{
    const char *elf = NULL, *pulse_path = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--pulses") && i + 1 < argc) pulse_path = argv[++i];
        else if (!strcmp(argv[i], "--baud") && i + 1 < argc && atol(argv[i + 1]) > 0)
            wire_cycles_per_byte = 16000000ull * 10 / (uint64_t)atol(argv[++i]);
        else if (!elf) elf = argv[i];
        else {
            fprintf(stderr, "usage: %s FIRMWARE.elf [--pulses FILE] [--baud N]\n", argv[0]);
            return 2;
        }
    }
    if (!elf) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [--pulses FILE] [--baud N]\n", argv[0]);
        return 2;
    }
    // simavr talks on stdout; the first line there must be ours: send its chatter to stderr
    fflush(stdout);
    int out = dup(1);
    dup2(2, 1);
    elf_firmware_t fw = {0};
    if (elf_read_firmware(elf, &fw)) {
        fprintf(stderr, "cannot read %s\n", elf);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) return 1;
    avr_init(avr);
    avr->frequency = 16000000;
    avr->log = 0;
    avr_load_firmware(avr, &fw);
    if (pulse_path && !(pulses = fopen(pulse_path, "w"))) {
        perror(pulse_path);
        return 1;
    }
    char name[128];
    int slave;
    struct termios tio;
    if (openpty(&master, &slave, name, NULL, NULL) < 0) { // slave held open: clients may reopen
        perror("openpty");
        return 1;
    }
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    tcsetattr(master, TCSANOW, &tio);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    uint32_t flags = 0; // no stdio dump of the UART: the bytes are binary
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~AVR_UART_FLAG_STDIO;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            uart_xoff, NULL);
    fflush(stdout);
    dprintf(out, "pty: %s\n", name);
    close(out);
    for (int pin = 2; pin <= 13; pin++) {
        char port = pin < 8 ? 'D' : 'B';
        int bit = pin < 8 ? pin : pin - 8;
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), edge,
                                (void *)(intptr_t)pin);
    }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    while (!stopping) {
        wire_step();
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "the simulated MCU stopped (state %d)\n", state);
            break;
        }
    }
    if (pulses) fclose(pulses);
    _exit(0);
}
