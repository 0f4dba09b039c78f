// The whole firmware as a Linux process: the portable core behind a pseudo-terminal, with a
// 20 ms frame clock, for fast tests and rehearsals. Prints "pty: PATH" first; with --pulses FILE
// it writes every pulse as a JSON line {"t_us", "channel", "width_us"}; with --image FILE it
// plays that show image as the chip plays the one in its flash; --eeprom FILE keeps the 1 KB
// EEPROM an image may be uploaded into in FILE (made if missing), across runs as the chip keeps
// it across resets; --trigger PIN@MS pulls a trigger pin low for 100 ms from MS milliseconds on
// (repeatable).
#define _GNU_SOURCE
#include <errno.h>   // errno, EINTR
#include <fcntl.h>   // open, fcntl, O_RDWR, O_NOCTTY, O_NONBLOCK
#include <poll.h>    // poll
#include <signal.h>  // signal, SIGTERM, SIGINT
#include <stdio.h>   // printf, fopen, fprintf
#include <stdlib.h>  // posix_openpt, grantpt, unlockpt, ptsname
#include <string.h>  // strcmp, memcpy, memmove
#include <termios.h> // cfmakeraw, tcsetattr
#include <time.h>    // clock_gettime
#include <unistd.h>  // read, write, close

#include "../core/controller.h" // controller_t and its interface
#include "../core/show.h"       // show_player_t, show_load, show_frame

#define MCU_HOST 2
#define BUILD_ID 0x686f7374u // "host"

static volatile sig_atomic_t stopping;
static uint8_t image[65536];

static uint8_t
read_image(uint16_t at)
{
    return image[at];
}

#define TRIGGERS 16
#define PRESS_MS 100

// The EEPROM, in a file: every byte written goes to the file at once (never busy)
#define EEPROM_SIZE 1024
static uint8_t eeprom[EEPROM_SIZE];
static int eeprom_fd = -1;

static uint8_t
ee_read(uint16_t at)
{
    return at < EEPROM_SIZE ? eeprom[at] : 0xFF;
}

static uint8_t
ee_write(uint16_t at, uint8_t b)
{
    if (at >= EEPROM_SIZE) return 0;
    eeprom[at] = b;
    return pwrite(eeprom_fd, &b, 1, at) == 1;
}

static uint8_t
ee_busy(void)
{
    return 0;
}

static const show_store_t EEPROM_STORE = {ee_read, ee_write, ee_busy, EEPROM_SIZE};

static void
on_signal(int sig)
{
    (void)sig;
    stopping = 1;
}

static uint64_t
now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

// Replies wait in a transmit queue, written out as the pty takes them (the master is
// non-blocking): a reply that does not fit is dropped whole and counted by the core, as on the
// chip, and the loop never waits on a reader that does not read.
#define TX_SIZE 256
static uint8_t tx_buf[TX_SIZE];
static unsigned tx_len;

static uint8_t
send_frame(void *ctx, const uint8_t *frame, uint8_t len)
{
    (void)ctx;
    if (tx_len + len > TX_SIZE) return 0;
    memcpy(tx_buf + tx_len, frame, len);
    tx_len += len;
    return 1;
}

static void
flush_tx(int fd)
{
    while (tx_len) {
        ssize_t n = write(fd, tx_buf, tx_len);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) return; // full (EAGAIN): the rest goes when the pty has room
        memmove(tx_buf, tx_buf + n, tx_len - (unsigned)n);
        tx_len -= (unsigned)n;
    }
}

int
main(int argc, char **argv)
{
    const char *pulses_path = NULL, *image_path = NULL, *eeprom_path = NULL;
    unsigned trigger_pin[TRIGGERS], trigger_ms[TRIGGERS], triggers = 0;
    for (int i = 1; i < argc; i++) {
        unsigned pin, ms;
        if (!strcmp(argv[i], "--pulses") && i + 1 < argc) pulses_path = argv[++i];
        else if (!strcmp(argv[i], "--image") && i + 1 < argc) image_path = argv[++i];
        else if (!strcmp(argv[i], "--eeprom") && i + 1 < argc) eeprom_path = argv[++i];
        else if (!strcmp(argv[i], "--trigger") && i + 1 < argc && triggers < TRIGGERS
                 && sscanf(argv[i + 1], "%u@%u", &pin, &ms) == 2 && pin >= 2 && pin < 20) {
            trigger_pin[triggers] = pin;
            trigger_ms[triggers++] = ms;
            i++;
        } else {
            fprintf(stderr, "usage: %s [--pulses FILE] [--image FILE] [--eeprom FILE] [--trigger PIN@MS]...\n",
                    argv[0]);
            return 2;
        }
    }
    uint16_t image_size = 0;
    if (image_path) {
        FILE *f = fopen(image_path, "rb");
        if (!f) {
            perror(image_path);
            return 1;
        }
        size_t n = fread(image, 1, sizeof image, f);
        fclose(f);
        if (n >= sizeof image) {
            fprintf(stderr, "%s: more than 65535 bytes: not a show image\n", image_path);
            return 1;
        }
        image_size = (uint16_t)n;
    }
    memset(eeprom, 0xFF, sizeof eeprom); // an erased EEPROM, as a new chip's
    if (eeprom_path) {
        eeprom_fd = open(eeprom_path, O_RDWR | O_CREAT, 0644);
        if (eeprom_fd < 0) {
            perror(eeprom_path);
            return 1;
        }
        ssize_t n = pread(eeprom_fd, eeprom, sizeof eeprom, 0);
        if (n < (ssize_t)sizeof eeprom) { // new (or short): the rest erased, on disk too
            if (n < 0) n = 0;
            if (pwrite(eeprom_fd, eeprom + n, sizeof eeprom - (size_t)n, n) < 0) {
                perror(eeprom_path);
                return 1;
            }
        }
    }
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) || unlockpt(master)) {
        perror("pty");
        return 1;
    }
    const char *name = ptsname(master);
    int slave = open(name, O_RDWR | O_NOCTTY); // held open: clients may close and reopen
    struct termios tio;
    if (slave < 0 || tcgetattr(slave, &tio)) {
        perror("pty slave");
        return 1;
    }
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    FILE *pulses = pulses_path ? fopen(pulses_path, "w") : NULL;
    if (pulses_path && !pulses) {
        perror(pulses_path);
        return 1;
    }
    printf("pty: %s\n", name);
    fflush(stdout);
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);

    controller_t c;
    controller_init(&c, MCU_HOST, BUILD_ID, 0, send_frame, NULL);
    show_player_t show;
    show_boot(&show, &c, eeprom_path ? &EEPROM_STORE : NULL, read_image, image_size);
    uint64_t start = now_us(), next = start + CTRL_FRAME_MS * 1000u;
    uint8_t buf[256];
    while (!stopping) {
        uint64_t t = now_us();
        int wait = t >= next ? 0 : (int)((next - t) / 1000u);
        struct pollfd pfd = {master, (short)(POLLIN | (tx_len ? POLLOUT : 0)), 0};
        int r = poll(&pfd, 1, wait);
        t = now_us();
        if (r > 0 && (pfd.revents & POLLIN)) {
            ssize_t n = read(master, buf, sizeof buf);
            if (n > 0) controller_receive(&c, buf, (uint16_t)n, (uint32_t)((t - start) / 1000u));
        }
        if (tx_len) flush_tx(master);
        if (t >= next) { // a frame boundary: targets take effect here, never mid-pulse
            uint32_t ms = (uint32_t)((next - start) / 1000u);
            uint32_t low = 0;
            for (unsigned k = 0; k < triggers; k++)
                if (ms >= trigger_ms[k] && ms < trigger_ms[k] + PRESS_MS)
                    low |= 1UL << trigger_pin[k];
            controller_set_time(&c, ms);
            show_frame(&show, &c, low);
            controller_frame(&c, ms);
            if (pulses) {
                for (uint8_t ch = 0; ch < CTRL_CHANNELS; ch++) {
                    uint16_t half_us = controller_pulse(&c, ch);
                    if (half_us)
                        fprintf(pulses, "{\"t_us\": %llu, \"channel\": %u, \"width_us\": %.1f}\n",
                                (unsigned long long)(next - start), ch, half_us / 2.0);
                }
                fflush(pulses);
            }
            next += CTRL_FRAME_MS * 1000u;
            if (t > next + 1000000u) next = t; // asleep for a second: do not catch up
        }
    }
    if (pulses) fclose(pulses);
    close(slave);
    close(master);
    return 0;
}
