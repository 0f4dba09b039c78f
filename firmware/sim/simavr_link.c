// The simavr harness: runs the real firmware ELF on a simulated ATmega328P at 16 MHz, bridges its
// UART to a pseudo-terminal (printed first as "pty: PATH"), and timestamps every edge of the
// servo pins (D2..D13) in CPU cycles; with --pulses FILE each pulse becomes a JSON line
// {"t_us", "channel", "width_us"} (simulated time). A separate tool: simavr is GPL-3.
//
// The bridge is a model of the wire and of the chip's receiver, not simavr's uart_pty (which
// stalls for good once more than its 512-byte FIFO arrives at once):
// - bytes from the pty cross the wire one per 10 bit times at --baud (115200 by default), as
//   from a USB-serial adapter; each reaches the UART at its stop bit, raising RXC at once;
// - the receive buffer holds two bytes, as the ATmega328P's does: a byte that completes while
//   two are unread is lost (a data overrun), counted and reported at exit. simavr's own 64-byte
//   FIFO would hide a firmware too slow to keep up;
// - simavr 1.6 counts a parity bit that 8N1 does not have (11 bits a byte): the harness sets
//   the UART's byte time to 10 bit times of the firmware's UBRR0.
// With --profile FILE, for every byte the firmware's core takes, one JSON line in CPU cycles:
// {"isr": its receive interrupt, "core": its controller_receive_byte call, each without the
// interrupts nested in them (the interrupt response and vector jump not included), "arrived":
// the cycle of its stop bit, "done": the cycle that call returned}.
// --trigger PIN@MS (repeatable) pulls pin PIN (2..19; 14..19 are A0..A5) low for 100 ms from MS
// simulated milliseconds on, as a button would; the pin is high (its pull-up) before and after.
// --eeprom FILE: the chip's 1 KB EEPROM read from FILE at start (erased if it is missing) and
// written back at exit, as a chip keeps it across resets and power cycles.
// --hang-at MS hangs the main loop at that simulated time (at its next watchdog kick, with
// interrupts on): a jump to a loop that never returns, interrupts still running, as a wait
// that never ends would. The watchdog must stop the pulses and reset the chip.
#include <fcntl.h>  // fcntl, O_NONBLOCK
#include <pty.h>    // openpty
#include <termios.h> // cfmakeraw
#include <errno.h>  // errno, EINTR
#include <signal.h> // signal
#include <stdint.h> // uint64_t
#include <stdarg.h> // va_list
#include <stdio.h>  // printf, fprintf, vfprintf
#include <stdlib.h> // exit
#include <string.h> // strcmp
#include <unistd.h> // dup, dup2

#include <avr_ioport.h> // AVR_IOCTL_IOPORT_GETIRQ
#include <sim_avr.h>    // avr_t, avr_run, avr_global_logger_set
#include <sim_elf.h>    // elf_read_firmware
#include <avr_uart.h>   // AVR_IOCTL_UART_GETIRQ, UART_IRQ_*
#include <avr_eeprom.h> // AVR_IOCTL_EEPROM_GET, AVR_IOCTL_EEPROM_SET

static avr_t *avr;
static int master = -1;
static avr_irq_t *uart_in;
static avr_uart_t *uart;
static uint8_t wire[256]; // read from the pty, not yet on the wire
static int wire_len, wire_done;
static int on_wire = -1;   // the byte being shifted in, -1 while the line is idle
static uint64_t next_byte; // the cycle of the next byte boundary (a stop bit, a start bit)
static uint64_t received, overruns;
static uint64_t arrival[256]; // stop bits of the bytes in the UART and the firmware's ring
static unsigned arrival_head, arrival_tail;
static FILE *pulses, *profile;
static uint64_t hang_at; // the cycle to hang the program at (0: never)
static uint32_t hung_at_pc, rx_isr_at, timer_isr_at, receive_at; // byte addresses in flash
static uint64_t rise[14];
#define TRIGGERS 16
#define PRESS_CYCLES (100ull * 16000ull)
static struct {
    avr_irq_t *irq;
    uint64_t at; // the cycle it goes low
    int state;   // 0 before, 1 low, 2 released
} trigger[TRIGGERS];
static int triggers;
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

// One 8N1 frame (10 bits) on the wire in CPU cycles, at the host's baud.
static uint64_t wire_cycles_per_byte = (16000000ull * 10 + 115200 / 2) / 115200; // 1389

// The byte time of the firmware's UART setting, 8N1: 10 bits (simavr 1.6 counts 11).
static void
uart_byte_time(void)
{
    uint32_t ubrr = avr_regbit_get(avr, uart->ubrrl) | (uint32_t)avr_regbit_get(avr, uart->ubrrh) << 8;
    uart->cycles_per_byte = (ubrr + 1) * (avr_regbit_get(avr, uart->u2x) ? 8 : 16) * 10;
}

// Bytes in the UART's receive buffer that the firmware has not read.
static unsigned
unread(void)
{
    return ((uart->input.write + uart_fifo_fifo_size) - uart->input.read) % uart_fifo_fifo_size;
}

// Called between instructions: at each byte boundary the byte on the wire (if any) completes
// into the receive buffer, and the next one (if the pty has one) starts.
static void
wire_step(void)
{
    if (avr->cycle < next_byte) return;
    if (on_wire >= 0) { // its stop bit
        received++;
        if (unread() >= 2) {
            overruns++; // the chip's two-byte buffer is full: this byte is lost
        } else {
            avr_cycle_count_t byte_time = uart->cycles_per_byte;
            uart->cycles_per_byte = 1; // simavr raises RXC one byte time after a byte arrives;
            unsigned before = unread();
            avr_raise_irq(uart_in, (uint8_t)on_wire); // the chip at the stop bit
            if (unread() > before) arrival[arrival_head++ % 256] = avr->cycle; // (else the
            // receiver is not on yet: the byte is lost, as on the chip)
            uart_byte_time();
            if (uart->cycles_per_byte < 2) uart->cycles_per_byte = byte_time;
        }
        on_wire = -1;
    }
    if (wire_done == wire_len) {
        ssize_t n = read(master, wire, sizeof wire);
        wire_len = n > 0 ? (int)n : 0;
        wire_done = 0;
    }
    if (wire_done < wire_len) { // back to back: the next start bit follows the stop bit
        on_wire = wire[wire_done++];
        next_byte = (next_byte + wire_cycles_per_byte > avr->cycle ? next_byte : avr->cycle) +
                    wire_cycles_per_byte;
    } else { // an idle line: look again in a byte time
        next_byte = avr->cycle + wire_cycles_per_byte;
    }
}

/* ---------------------------------------------------------------- profile */

enum { IN_RX_ISR, IN_TIMER_ISR, IN_RECEIVE };
static struct {
    int kind;
    uint16_t sp; // the stack pointer on entry: the call is over once SP is above it
    uint64_t start, nested;
} calls[8];
static int depth;
static uint64_t isr_cost[64]; // receive interrupts not yet matched to their core call
static unsigned isr_head, isr_tail;

static void
profile_step(void)
{
    uint16_t sp = (uint16_t)(avr->data[R_SPL] | avr->data[R_SPH] << 8);
    if (avr->pc == 0) depth = 0, isr_tail = isr_head, arrival_tail = arrival_head; // a reset
    while (depth && sp > calls[depth - 1].sp) {
        depth--;
        uint64_t took = avr->cycle - calls[depth].start, own = took - calls[depth].nested;
        if (depth) calls[depth - 1].nested += took;
        if (calls[depth].kind == IN_RX_ISR) {
            isr_cost[isr_head++ % 64] = own;
        } else if (calls[depth].kind == IN_RECEIVE) {
            uint64_t isr = isr_tail != isr_head ? isr_cost[isr_tail++ % 64] : 0;
            uint64_t at = arrival_tail != arrival_head ? arrival[arrival_tail++ % 256] : 0;
            fprintf(profile,
                    "{\"isr\": %llu, \"core\": %llu, \"arrived\": %llu, \"done\": %llu}\n",
                    (unsigned long long)isr, (unsigned long long)own, (unsigned long long)at,
                    (unsigned long long)avr->cycle);
            fflush(profile);
        }
    }
    int kind = avr->pc == rx_isr_at      ? IN_RX_ISR
               : avr->pc == timer_isr_at ? IN_TIMER_ISR
               : avr->pc == receive_at   ? IN_RECEIVE
                                         : -1;
    if (kind >= 0 && depth < 8) {
        calls[depth].kind = kind;
        calls[depth].sp = sp;
        calls[depth].start = avr->cycle;
        calls[depth].nested = 0;
        depth++;
    }
}

static uint32_t
symbol(const elf_firmware_t *fw, const char *name)
{
    for (uint32_t i = 0; i < fw->symbolcount; i++)
        if (!strcmp(fw->symbol[i]->symbol, name)) return fw->symbol[i]->addr;
    fprintf(stderr, "the firmware has no symbol %s\n", name);
    exit(1);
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

// simavr's own chatter ("Loaded 5670 .text at address 0x0", said before there is a chip) is
// not for the user: its errors and warnings go to stderr, marked as simavr's, the rest nowhere;
// the chip's own messages as its log level says (as simavr's logger does)
static void
quiet_logger(avr_t *avr_, const int level, const char *format, va_list ap)
{
    if (avr_ ? level > avr_->log : level > LOG_WARNING) return;
    fputs("simavr: ", stderr);
    vfprintf(stderr, format, ap);
}

int
main(int argc, char **argv)
{
    const char *elf = NULL, *pulse_path = NULL, *profile_path = NULL, *eeprom_path = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--pulses") && i + 1 < argc) pulse_path = argv[++i];
        else if (!strcmp(argv[i], "--profile") && i + 1 < argc) profile_path = argv[++i];
        else if (!strcmp(argv[i], "--eeprom") && i + 1 < argc) eeprom_path = argv[++i];
        else if (!strcmp(argv[i], "--trigger") && i + 1 < argc && triggers < TRIGGERS) {
            unsigned pin, ms;
            if (sscanf(argv[++i], "%u@%u", &pin, &ms) != 2 || pin < 2 || pin > 19) {
                fprintf(stderr, "--trigger PIN@MS: a pin 2..19 and milliseconds\n");
                return 2;
            }
            trigger[triggers].irq = (avr_irq_t *)(uintptr_t)pin; // the IRQ once the MCU exists
            trigger[triggers++].at = 16000ull * ms;
        }
        else if (!strcmp(argv[i], "--hang-at") && i + 1 < argc && atol(argv[i + 1]) > 0)
            hang_at = 16000ull * (uint64_t)atol(argv[++i]);
        else if (!strcmp(argv[i], "--baud") && i + 1 < argc && atol(argv[i + 1]) > 0)
        {
            uint64_t baud = (uint64_t)atol(argv[++i]);
            wire_cycles_per_byte = (16000000ull * 10 + baud / 2) / baud;
        }
        else if (!elf) elf = argv[i];
        else {
            fprintf(stderr, "usage: %s FIRMWARE.elf [--pulses FILE] [--profile FILE] [--baud N] [--hang-at MS] [--trigger PIN@MS] [--eeprom FILE]\n", argv[0]);
            return 2;
        }
    }
    if (!elf) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [--pulses FILE] [--profile FILE] [--baud N] [--hang-at MS] [--trigger PIN@MS] [--eeprom FILE]\n", argv[0]);
        return 2;
    }
    // simavr talks on stdout; the first line there must be ours: send its chatter to stderr
    fflush(stdout);
    int out = dup(1);
    dup2(2, 1);
    avr_global_logger_set(quiet_logger);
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
    static uint8_t eeprom[1024];
    memset(eeprom, 0xFF, sizeof eeprom); // erased, as a new chip's
    if (eeprom_path) {
        FILE *f = fopen(eeprom_path, "rb");
        if (f) {
            size_t got = fread(eeprom, 1, sizeof eeprom, f);
            (void)got; // a short file: the rest stays erased
            fclose(f);
        }
        avr_eeprom_desc_t ee = {.ee = eeprom, .offset = 0, .size = sizeof eeprom};
        avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &ee);
    }
    if (pulse_path && !(pulses = fopen(pulse_path, "w"))) {
        perror(pulse_path);
        return 1;
    }
    if (profile_path && !(profile = fopen(profile_path, "w"))) {
        perror(profile_path);
        return 1;
    }
    rx_isr_at = symbol(&fw, "__vector_18");   // USART_RX_vect
    timer_isr_at = symbol(&fw, "__vector_11"); // TIMER1_COMPA_vect
    receive_at = symbol(&fw, "controller_receive_byte");
    hung_at_pc = symbol(&fw, "_exit") + 2; // avr-libc's _exit: cli, then a jump to itself
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (!strcmp(io->kind, "uart") && ((avr_uart_t *)io)->name == '0') uart = (avr_uart_t *)io;
    if (!uart) {
        fprintf(stderr, "simavr has no UART0\n");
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
    fflush(stdout);
    dprintf(out, "pty: %s\n", name);
    close(out);
    for (int pin = 2; pin <= 13; pin++) {
        char port = pin < 8 ? 'D' : 'B';
        int bit = pin < 8 ? pin : pin - 8;
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), edge,
                                (void *)(intptr_t)pin);
    }
    for (int k = 0; k < triggers; k++) {
        unsigned pin = (unsigned)(uintptr_t)trigger[k].irq;
        char port = pin < 8 ? 'D' : pin < 14 ? 'B' : 'C';
        int bit = pin < 8 ? (int)pin : pin < 14 ? (int)pin - 8 : (int)pin - 14;
        trigger[k].irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit);
        avr_raise_irq(trigger[k].irq, 1); // its pull-up: high until pressed
    }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    while (!stopping) {
        wire_step();
        for (int k = 0; k < triggers; k++) {
            if (trigger[k].state == 0 && avr->cycle >= trigger[k].at) {
                avr_raise_irq(trigger[k].irq, 0);
                trigger[k].state = 1;
            } else if (trigger[k].state == 1 && avr->cycle >= trigger[k].at + PRESS_CYCLES) {
                avr_raise_irq(trigger[k].irq, 1);
                trigger[k].state = 2;
            }
        }
        if (profile) profile_step();
        if (hang_at && avr->cycle >= hang_at && avr->sreg[S_I] && avr->flash[avr->pc] == 0xa8 &&
            avr->flash[avr->pc + 1] == 0x95) { // the main loop's next watchdog kick (WDR)
            fprintf(stderr, "hanging the program at %llu ms\n",
                    (unsigned long long)(avr->cycle / 16000));
            avr->pc = hung_at_pc;
            hang_at = 0;
        }
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "the simulated MCU stopped (state %d)\n", state);
            break;
        }
    }
    if (pulses) fclose(pulses);
    if (profile) fclose(profile);
    if (eeprom_path) { // kept for the next run, as the chip keeps it
        avr_eeprom_desc_t ee = {.ee = NULL, .offset = 0, .size = sizeof eeprom};
        avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &ee);
        FILE *f = fopen(eeprom_path, "wb");
        if (!f || (ee.ee && fwrite(ee.ee, 1, sizeof eeprom, f) != sizeof eeprom)) {
            perror(eeprom_path);
        }
        if (f) fclose(f);
    }
    fprintf(stderr, "uart: %llu bytes received, %llu overruns\n", (unsigned long long)received,
            (unsigned long long)overruns);
    _exit(0);
}
