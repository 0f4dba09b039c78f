// Host tests of the firmware core: every vector in vectors.txt, then the behaviour PROTOCOL.md
// describes (clamping, slew, no pulses before configuration, resends, the failsafe).
#include <stdio.h>  // FILE, fopen, fgets, printf
#include <stdlib.h> // strtoul, exit
#include <string.h> // strncmp, strchr, strstr, memcmp

#include "../src/core/controller.h" // controller_t and its interface
#include "../src/core/crc16.h"      // crc16_update

static int failures, checks;

#define CHECK(cond, ...)                                                                      \
    do {                                                                                       \
        checks++;                                                                              \
        if (!(cond)) {                                                                         \
            failures++;                                                                        \
            printf("FAIL %s:%d: ", __FILE__, __LINE__);                                        \
            printf(__VA_ARGS__);                                                               \
            printf("\n");                                                                      \
        }                                                                                      \
    } while (0)

/* ---------------------------------------------------------------- capture of replies */

static uint8_t sent[8][LINK_MAX_LEN];
static uint8_t sent_len[8];
static int sent_count;

static void
capture(void *ctx, const uint8_t *frame, uint8_t len)
{
    (void)ctx;
    if (sent_count < 8) {
        memcpy(sent[sent_count], frame, len);
        sent_len[sent_count] = len;
    }
    sent_count++;
}

static void
fresh(controller_t *c)
{
    controller_init(c, 1, 0x12345678, 0, capture, NULL);
    sent_count = 0;
}

static void
send_frame(controller_t *c, uint8_t seq, const uint8_t *payload, uint8_t n, uint32_t now)
{
    uint8_t f[LINK_MAX_LEN];
    uint8_t len = link_encode(seq, payload, n, f);
    controller_receive(c, f, len, now);
}

static void
configure_all(controller_t *c)
{
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
        // ch, pin, min 500 us, max 2500 us, no speed limit, rest 1500 us
        uint8_t p[11] = {CMD_CONFIG, i, (uint8_t)(2 + i), 0xF4, 0x01, 0xC4, 0x09, 0, 0, 0xDC, 0x05};
        send_frame(c, (uint8_t)(i % 15), p, 11, 0);
    }
    sent_count = 0;
    c->last_seq = 0xFF;
}

/* ---------------------------------------------------------------- the vectors */

static long
meaning(const char *m, const char *key, long fallback)
{
    char pattern[32];
    snprintf(pattern, sizeof pattern, " %s=", key);
    const char *at = strstr(m, pattern);
    if (!at) return fallback;
    return (long)strtoul(at + strlen(pattern), NULL, 0);
}

static int
list(const char *m, const char *key, long *out, int max)
{
    char pattern[32];
    snprintf(pattern, sizeof pattern, " %s=", key);
    const char *at = strstr(m, pattern);
    int n = 0;
    if (!at) return 0;
    at += strlen(pattern);
    while (n < max) {
        char *end;
        out[n++] = (long)strtoul(at, &end, 0);
        if (*end != ',') break;
        at = end + 1;
    }
    return n;
}

static int frames_seen;

static void
count_frame(void *ctx, uint8_t seq, const uint8_t *payload, uint8_t len)
{
    (void)ctx, (void)seq, (void)payload, (void)len;
    frames_seen++;
}

static void
check_h2m(const char *name, const uint8_t *bytes, int n, const char *m)
{
    controller_t c;
    fresh(&c);
    long cmd = meaning(m, "cmd", -1), seq = meaning(m, "seq", -1);
    if (cmd == CMD_TARGETS) configure_all(&c);
    controller_receive(&c, bytes, (uint16_t)n, 1000);
    CHECK(c.parser.good == (cmd == CMD_TARGETS ? 1 + CTRL_CHANNELS : 1u), "%s: not one good frame", name);
    if (cmd == CMD_TARGETS) {
        long t[CTRL_CHANNELS];
        int k = list(m, "targets", t, CTRL_CHANNELS);
        for (int i = 0; i < k; i++)
            CHECK(c.ch[i].target == t[i], "%s: target %d is %u, not %ld", name, i, c.ch[i].target, t[i]);
        CHECK(sent_count == 0, "%s: targets are never acknowledged", name);
        return;
    }
    CHECK(sent_count == 1, "%s: %d replies", name, sent_count);
    if (sent_count) CHECK((sent[0][1] & 0x0F) == seq, "%s: the reply has another seq", name);
    if (cmd == CMD_CONFIG) {
        channel_t *ch = &c.ch[meaning(m, "ch", 0)];
        CHECK(ch->configured && ch->pin == meaning(m, "pin", -1), "%s: pin", name);
        CHECK(ch->min == 2 * meaning(m, "min", -1) && ch->max == 2 * meaning(m, "max", -1), "%s: range", name);
        CHECK(ch->rest == 2 * meaning(m, "rest", -1) && ch->current == ch->rest, "%s: rest", name);
        CHECK(ch->step == (meaning(m, "speed", -1) + 24) / 25, "%s: step", name);
    } else if (cmd == CMD_FAILSAFE) {
        CHECK(c.failsafe_timeout_ms == meaning(m, "timeout", -1), "%s: timeout", name);
        CHECK(c.failsafe_action == meaning(m, "action", -1), "%s: action", name);
    } else if (cmd == CMD_RELAX) {
        CHECK(c.relaxed, "%s: not relaxed", name);
    }
}

static void
check_m2h(const char *name, const uint8_t *bytes, int n, const char *m)
{
    controller_t c;
    fresh(&c);
    uint8_t seq = (uint8_t)meaning(m, "seq", 0);
    long cmd = meaning(m, "cmd", -1);
    if (cmd == REPLY_ACK) {
        uint8_t p = CMD_HOLD;
        send_frame(&c, seq, &p, 1, 0);
    } else if (cmd == REPLY_IDENTITY) {
        uint8_t p = CMD_IDENTIFY;
        send_frame(&c, seq, &p, 1, 0);
    } else if (cmd == REPLY_STATUS) {
        configure_all(&c);
        c.parser.good = (uint32_t)meaning(m, "good", 0) - 1; // the STATUS frame itself is good
        c.parser.bad = (uint32_t)meaning(m, "bad", 0);
        c.parser.resyncs = (uint32_t)meaning(m, "resyncs", 0);
        c.failsafes = (uint16_t)meaning(m, "failsafes", 0);
        c.watchdog_resets = (uint16_t)meaning(m, "wdt", 0);
        c.failsafe_active = (meaning(m, "flags", 0) & FLAG_FAILSAFE) != 0;
        uint8_t p = CMD_STATUS;
        send_frame(&c, seq, &p, 1, (uint32_t)meaning(m, "uptime", 0));
    } else if (cmd == REPLY_ERROR) {
        uint8_t p = 0x55; // no such command
        send_frame(&c, seq, &p, 1, 0);
    }
    CHECK(sent_count == 1, "%s: %d replies", name, sent_count);
    CHECK(sent_count && sent_len[0] == n && memcmp(sent[0], bytes, (size_t)n) == 0,
          "%s: the reply is not byte for byte the vector", name);
}

static void
check_stream(const char *name, const uint8_t *bytes, int n, const char *m)
{
    link_parser_t p;
    link_init(&p);
    frames_seen = 0;
    link_feed(&p, bytes, (uint16_t)n, count_frame, NULL);
    CHECK(frames_seen == meaning(m, "frames", -1), "%s: %d frames", name, frames_seen);
    long resyncs = meaning(m, "resyncs", -1);
    if (resyncs >= 0) CHECK((long)p.resyncs == resyncs, "%s: %u resyncs", name, (unsigned)p.resyncs);
    // and byte by byte, as a UART delivers them, the same
    link_init(&p);
    frames_seen = 0;
    for (int i = 0; i < n; i++) link_feed(&p, bytes + i, 1, count_frame, NULL);
    CHECK(frames_seen == meaning(m, "frames", -1), "%s: byte by byte, %d frames", name, frames_seen);
}

static int
run_vectors(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        printf("cannot open %s\n", path);
        exit(2);
    }
    char line[1024];
    int count = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || line[0] == '\n') continue;
        char name[64], kind[16];
        int used = 0;
        if (sscanf(line, "%63s %15s %n", name, kind, &used) != 2) continue;
        char *bar = strchr(line, '|');
        if (!bar) continue;
        char m[512] = " ";
        strncat(m, bar + 1, sizeof m - 2);
        uint8_t bytes[256];
        int n = 0;
        for (char *p = line + used; p < bar && n < 256;) {
            char *end;
            unsigned long v = strtoul(p, &end, 16);
            if (end == p) break;
            bytes[n++] = (uint8_t)v;
            p = end;
        }
        if (!strcmp(kind, "crc")) {
            uint16_t crc = CRC16_INIT;
            for (int i = 0; i < n; i++) crc = crc16_update(crc, bytes[i]);
            CHECK(crc == meaning(m, "crc", -1), "%s: crc %04x", name, crc);
        } else if (!strcmp(kind, "h2m")) {
            check_h2m(name, bytes, n, m);
        } else if (!strcmp(kind, "m2h")) {
            check_m2h(name, bytes, n, m);
        } else {
            check_stream(name, bytes, n, m);
        }
        count++;
    }
    fclose(f);
    return count;
}

/* ---------------------------------------------------------------- behaviour */

static void
test_behaviour(void)
{
    controller_t c;
    fresh(&c);
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) CHECK(controller_pulse(&c, i) == 0, "pulse before config");
    // channel 0: 1000..2000 us, 600 us/s, rest 1500
    uint8_t cfg[11] = {CMD_CONFIG, 0, 2, 0xE8, 0x03, 0xD0, 0x07, 0x58, 0x02, 0xDC, 0x05};
    send_frame(&c, 1, cfg, 11, 0);
    CHECK(controller_pulse(&c, 0) == 3000 && controller_pulse(&c, 1) == 0, "rest after config");
    // a target beyond the range is clamped, and reached at 600 us/s: 12 us a frame
    uint8_t tg[4] = {CMD_TARGETS, 1, 0x70, 0x17}; // 6000 half-us = 3000 us
    send_frame(&c, 2, tg, 4, 0);
    CHECK(c.ch[0].target == 4000, "clamped to 2000 us, got %u", c.ch[0].target);
    controller_frame(&c, 20);
    CHECK(controller_pulse(&c, 0) == 3024, "one slew step, got %u", controller_pulse(&c, 0));
    for (int k = 2; k <= 60; k++) { // the host streams its targets every frame
        send_frame(&c, 2, tg, 4, (uint32_t)(20 * k - 10));
        controller_frame(&c, (uint32_t)(20 * k));
    }
    CHECK(controller_pulse(&c, 0) == 4000, "arrived, got %u", controller_pulse(&c, 0));
    // a resend of an applied command is acknowledged but not applied twice
    sent_count = 0;
    uint8_t fs[4] = {CMD_FAILSAFE, 0xF4, 0x01, FAILSAFE_REST};
    send_frame(&c, 3, fs, 4, 1200);
    c.failsafe_action = FAILSAFE_HOLD; // as if something changed it since
    send_frame(&c, 3, fs, 4, 1200);
    CHECK(sent_count == 2 && c.failsafe_action == FAILSAFE_HOLD, "a resend was applied again");
    c.failsafe_action = FAILSAFE_REST;
    // the failsafe: 500 ms after the last good frame, to rest, once
    controller_frame(&c, 1680);
    CHECK(!c.failsafe_active, "failsafe early");
    controller_frame(&c, 1700);
    CHECK(c.failsafe_active && c.failsafes == 1 && c.ch[0].target == 3000, "failsafe on time");
    controller_frame(&c, 1720);
    controller_frame(&c, 5000);
    CHECK(c.failsafes == 1, "the failsafe fired twice");
    send_frame(&c, 4, tg, 4, 5010);
    CHECK(!c.failsafe_active && c.ch[0].target == 4000, "targets end the failsafe");
    // relax stops the pulses; targets bring them back
    uint8_t rx = CMD_RELAX;
    send_frame(&c, 5, &rx, 1, 5020);
    CHECK(controller_pulse(&c, 0) == 0 && (controller_flags(&c) & FLAG_RELAXED), "relaxed");
    send_frame(&c, 6, tg, 4, 5040);
    CHECK(controller_pulse(&c, 0) != 0, "pulsing again");
    // a target for an unconfigured channel is counted bad, the others still set
    uint32_t bad = c.parser.bad;
    uint8_t two[6] = {CMD_TARGETS, 2, 0xB8, 0x0B, 0xB8, 0x0B};
    send_frame(&c, 7, two, 6, 5060);
    CHECK(c.parser.bad == bad + 1 && c.ch[0].target == 3000, "partial targets");
    // configuration errors are answered
    sent_count = 0;
    uint8_t badcfg[11] = {CMD_CONFIG, 12, 2, 0xE8, 0x03, 0xD0, 0x07, 0, 0, 0xDC, 0x05};
    send_frame(&c, 8, badcfg, 11, 5080);
    CHECK(sent_count == 1 && sent[0][2] == REPLY_ERROR && sent[0][3] == ERR_CHANNEL, "channel 12");
}

int
main(int argc, char **argv)
{
    const char *vectors = argc > 1 ? argv[1] : "vectors.txt";
    int n = run_vectors(vectors);
    test_behaviour();
    printf("%d vectors, %d checks: %d passed, %d failed\n", n, checks, checks - failures, failures);
    return failures ? 1 : 0;
}
