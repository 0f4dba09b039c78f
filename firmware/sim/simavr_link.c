// The simavr harness: runs the real firmware ELF on a simulated ATmega328P at 16 MHz, bridges its
// UART to a pseudo-terminal (printed first as "pty: PATH"), and timestamps every edge of the
// servo pins (D2..D13) in CPU cycles; with --pulses FILE each pulse becomes a JSON line
// {"t_us", "channel", "width_us"} (simulated time). A separate tool: simavr is GPL-3.
#include <signal.h> // signal
#include <stdint.h> // uint64_t
#include <stdio.h>  // printf, fprintf
#include <stdlib.h> // exit
#include <string.h> // strcmp
#include <unistd.h> // dup, dup2

#include <avr_ioport.h> // AVR_IOCTL_IOPORT_GETIRQ
#include <sim_avr.h>    // avr_t, avr_run
#include <sim_elf.h>    // elf_read_firmware
#include <uart_pty.h>   // uart_pty_t

static avr_t *avr;
static uart_pty_t uart;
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
        else if (!elf) elf = argv[i];
        else {
            fprintf(stderr, "usage: %s FIRMWARE.elf [--pulses FILE]\n", argv[0]);
            return 2;
        }
    }
    if (!elf) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [--pulses FILE]\n", argv[0]);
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
    uart_pty_init(avr, &uart);
    uart_pty_connect(&uart, '0');
    fflush(stdout);
    dprintf(out, "pty: %s\n", uart.pty.slavename);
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
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "the simulated MCU stopped (state %d)\n", state);
            break;
        }
    }
    if (pulses) fclose(pulses);
    // no uart_pty_stop(): it joins a thread that may sit in select() for ever; exiting closes all
    _exit(0);
}
