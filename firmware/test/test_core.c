// Host tests of the firmware core: every vector in vectors.txt, then the behaviour PROTOCOL.md
// describes (clamping, slew, no pulses before configuration, resends, the failsafe).
#include <stdio.h>  // FILE, fopen, fgets, printf
#include <stdlib.h> // strtoul, exit
#include <string.h> // strncmp, strchr, strstr, memcmp

#include "../src/core/controller.h" // controller_t and its interface
#include "../src/core/crc16.h"      // crc16_update
#include "check.h"                  // CHECK, checks, failures


/* ---------------------------------------------------------------- capture of replies */

static uint8_t sent[8][LINK_MAX_LEN];
static uint8_t sent_len[8];
static int sent_count;

static int queue_full; // capture refuses the frames, as a full transmit queue does

static uint8_t
capture(void *ctx, const uint8_t *frame, uint8_t len)
{
    (void)ctx;
    if (queue_full) return 0;
    if (sent_count < 8) {
        memcpy(sent[sent_count], frame, len);
        sent_len[sent_count] = len;
    }
    sent_count++;
    return 1;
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
        CHECK(ch->speed == meaning(m, "speed", -1), "%s: speed", name);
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
        c.replies_dropped = (uint16_t)meaning(m, "dropped", 0);
        c.show_status = (uint8_t)meaning(m, "show", 1);
        c.show_cue = (uint8_t)meaning(m, "cue", 0xFF);
        c.show_tick = (uint16_t)meaning(m, "show_tick", 0);
        c.show_flags = (uint8_t)meaning(m, "show_flags", 0);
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
unhex(const char *text, uint8_t *out, int max)
{
    int n = 0;
    while (n < max && text[0] && text[1] && text[0] != ' ' && text[0] != '\n') {
        char two[3] = {text[0], text[1], 0};
        out[n++] = (uint8_t)strtoul(two, NULL, 16);
        text += 2;
    }
    return n;
}

static void
check_exchange(const char *name, const uint8_t *bytes, int n, const char *m)
{
    controller_t c;
    fresh(&c);
    if (strstr(m, " setup=all")) configure_all(&c);
    uint8_t want[256], got[256];
    const char *at = strstr(m, " replies=");
    int want_n = at && strncmp(at + 9, "none", 4) ? unhex(at + 9, want, 256) : 0;
    controller_receive(&c, bytes, (uint16_t)n, 1000);
    int got_n = 0;
    for (int i = 0; i < sent_count && i < 8; i++) {
        memcpy(got + got_n, sent[i], sent_len[i]);
        got_n += sent_len[i];
    }
    CHECK(got_n == want_n && memcmp(got, want, (size_t)got_n) == 0,
          "%s: %d reply bytes, not the %d of the vector", name, got_n, want_n);
    // and byte by byte, as a UART delivers them
    fresh(&c);
    if (strstr(m, " setup=all")) configure_all(&c);
    controller_set_time(&c, 1000);
    for (int i = 0; i < n; i++) controller_receive_byte(&c, bytes[i]);
    got_n = 0;
    for (int i = 0; i < sent_count && i < 8; i++) {
        memcpy(got + got_n, sent[i], sent_len[i]);
        got_n += sent_len[i];
    }
    CHECK(got_n == want_n && memcmp(got, want, (size_t)got_n) == 0, "%s: byte by byte", name);
}

static int
run_vectors(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        printf("cannot open %s\n", path);
        exit(2);
    }
    char line[2048];
    int count = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || line[0] == '\n') continue;
        char name[64], kind[16];
        int used = 0;
        if (sscanf(line, "%63s %15s %n", name, kind, &used) != 2) continue;
        char *bar = strchr(line, '|');
        if (!bar) continue;
        char m[1024] = " ";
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
        } else if (!strcmp(kind, "exchange")) {
            check_exchange(name, bytes, n, m);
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

static void
config_one(controller_t *c, uint8_t seq, uint16_t speed)
{
    // channel 0 on pin 2: 500..2500 us, `speed` us/s, rest 1500 us
    uint8_t p[11] = {CMD_CONFIG, 0, 2, 0xF4, 0x01, 0xC4, 0x09, (uint8_t)speed, (uint8_t)(speed >> 8),
                     0xDC, 0x05};
    send_frame(c, seq, p, 11, 0);
}

static void
target_one(controller_t *c, uint16_t half_us, uint32_t now)
{
    uint8_t tg[4] = {CMD_TARGETS, 1, (uint8_t)half_us, (uint8_t)(half_us >> 8)};
    send_frame(c, 0, tg, 4, now);
}

// The slew carries its remainder: the average is exactly the speed, and no frame moves more than
// the speed's 20 ms rounded up to the next half-microsecond.
static void
test_exact_speed(void)
{
    static const uint16_t speeds[] = {130, 1, 24, 25, 26, 600, 1199, 1200, 65535};
    for (unsigned k = 0; k < sizeof speeds / sizeof speeds[0]; k++) {
        controller_t c;
        fresh(&c);
        uint16_t speed = speeds[k];
        config_one(&c, 1, speed);
        for (int dir = 0; dir < 2; dir++) { // up to 2500 us, then down to 500 us
            uint16_t start = controller_pulse(&c, 0), goal = dir ? 1000 : 5000;
            uint32_t limit = (speed + 24u) / 25u, n = 0;
            int bad = 0;
            while (controller_pulse(&c, 0) != goal && n < 100000) {
                target_one(&c, goal, 20 * n);
                uint16_t before = controller_pulse(&c, 0);
                controller_frame(&c, 20 * n + 20);
                n++;
                uint16_t now = controller_pulse(&c, 0);
                uint32_t step = now > before ? (uint32_t)(now - before) : (uint32_t)(before - now);
                uint32_t moved = now > start ? (uint32_t)(now - start) : (uint32_t)(start - now);
                uint32_t exact = (uint32_t)(((uint64_t)n * speed) / 25u); // half-us in n frames
                if (now != goal && moved != exact) bad |= 1;
                if (step > limit) bad |= 2;
            }
            CHECK(!(bad & 1), "speed %u: not exactly the speed on average", speed);
            CHECK(!(bad & 2), "speed %u: a frame moved more than the speed allows", speed);
            CHECK(controller_pulse(&c, 0) == goal, "speed %u: never arrived", speed);
        }
    }
    // at 130 us/s: 2.6 us a frame on average, 130 us a second, where the rounding up made 150
    controller_t c;
    fresh(&c);
    config_one(&c, 1, 130);
    for (uint32_t n = 1; n <= 50; n++) {
        target_one(&c, 5000, 20 * n - 10);
        controller_frame(&c, 20 * n);
    }
    CHECK(controller_pulse(&c, 0) == 3000 + 260, "130 us/s: %u after 1 s", controller_pulse(&c, 0));
}

// After a relaxing failsafe nothing moved unseen: the pulses resume where they stopped, one
// speed step at a time, as soft as the start.
static void
test_soft_resume(void)
{
    controller_t c;
    fresh(&c);
    config_one(&c, 1, 1200); // 24 us a frame
    uint8_t fs[4] = {CMD_FAILSAFE, 0xF4, 0x01, FAILSAFE_RELAX};
    send_frame(&c, 2, fs, 4, 0);
    uint32_t t = 0;
    uint16_t last = controller_pulse(&c, 0);
    int worst = 0;
    for (int round = 0; round < 3; round++) {
        uint16_t goal = round % 2 ? 1000 : 5000;
        for (int k = 0; k < 10; k++, t += 20) { // moving toward the goal
            target_one(&c, goal, t);
            controller_frame(&c, t + 20);
            uint16_t p = controller_pulse(&c, 0);
            int d = p > last ? p - last : last - p;
            if (d > worst) worst = d;
            last = p;
        }
        for (int k = 0; k < 40; k++, t += 20) { // silence: it goes on, then relaxes
            controller_frame(&c, t + 20);
            uint16_t p = controller_pulse(&c, 0);
            if (!p) continue;
            int d = p > last ? p - last : last - p;
            if (d > worst) worst = d;
            last = p;
        }
        CHECK(c.failsafe_active && controller_pulse(&c, 0) == 0, "the failsafe relaxed");
        goal = round % 2 ? 5000 : 1000; // and the host comes back with a target far away
        target_one(&c, goal, t);
        controller_frame(&c, t + 20);
        t += 20;
        uint16_t p = controller_pulse(&c, 0);
        int d = p > last ? p - last : last - p;
        if (d > worst) worst = d;
        last = p;
    }
    CHECK(worst <= 48, "a step of %d half-us where 48 are allowed", worst);
    // HOLD and REST failsafes go on pulsing and slewing: the same limit
    fresh(&c);
    config_one(&c, 1, 1200);
    uint8_t rest[4] = {CMD_FAILSAFE, 0x64, 0x00, FAILSAFE_REST};
    send_frame(&c, 2, rest, 4, 0);
    target_one(&c, 5000, 0);
    last = controller_pulse(&c, 0);
    worst = 0;
    for (uint32_t n = 1; n < 200; n++) {
        if (n % 50 == 0) target_one(&c, n % 100 ? 1000 : 5000, 20 * n);
        controller_frame(&c, 20 * n);
        uint16_t p = controller_pulse(&c, 0);
        int d = p > last ? p - last : last - p;
        if (d > worst) worst = d;
        last = p;
    }
    CHECK(c.failsafes >= 1 && worst <= 48, "rest failsafe: step %d", worst);
}

// Telemetry does not keep the failsafe off; the host's commands do.
static void
test_what_keeps_the_failsafe_off(void)
{
    controller_t c;
    fresh(&c);
    config_one(&c, 1, 0);
    target_one(&c, 4000, 0);
    uint8_t st = CMD_STATUS, id = CMD_IDENTIFY, bad_hold[2] = {CMD_HOLD, 0}, none = 0x55;
    for (uint32_t t = 20; t <= 1000; t += 20) {
        send_frame(&c, 3, &st, 1, t);
        send_frame(&c, 4, &id, 1, t);
        send_frame(&c, 5, bad_hold, 2, t);
        send_frame(&c, 6, &none, 1, t);
        send_frame(&c, 7, NULL, 0, t);
        controller_frame(&c, t);
    }
    CHECK(c.failsafes == 1, "telemetry kept the failsafe off (%u)", c.failsafes);
    // a malformed SET_TARGETS neither
    fresh(&c);
    config_one(&c, 1, 0);
    target_one(&c, 4000, 0);
    uint8_t zero[2] = {CMD_TARGETS, 0};
    for (uint32_t t = 20; t <= 1000; t += 20) {
        send_frame(&c, 0, zero, 2, t);
        controller_frame(&c, t);
    }
    CHECK(c.failsafes == 1 && c.ch[0].target == c.ch[0].current, "malformed targets");
    // HOLD does (a command), and so do targets
    fresh(&c);
    config_one(&c, 1, 0);
    uint8_t hold = CMD_HOLD;
    for (uint32_t t = 20; t <= 1000; t += 20) {
        if (t % 200 == 0) send_frame(&c, (uint8_t)(t / 200), &hold, 1, t);
        else if (t % 100 == 0) target_one(&c, 4000, t);
        controller_frame(&c, t);
    }
    CHECK(c.failsafes == 0, "commands did not keep the failsafe off");
    // a frame timed just before the targets it follows is no silence (the Linux build)
    fresh(&c);
    config_one(&c, 1, 0);
    for (uint32_t t = 20; t <= 1000; t += 20) {
        target_one(&c, 4000, t + 3);
        controller_frame(&c, t);
    }
    CHECK(c.failsafes == 0, "a frame timed before its targets fired the failsafe");
}

// A reply that does not fit is dropped and counted; a resend is known by its seq and payload.
static void
test_replies_and_resends(void)
{
    controller_t c;
    fresh(&c);
    uint8_t st = CMD_STATUS;
    queue_full = 1;
    for (int i = 0; i < 3; i++) send_frame(&c, 1, &st, 1, 0);
    queue_full = 0;
    CHECK(c.replies_dropped == 3 && sent_count == 0, "dropped %u", c.replies_dropped);
    send_frame(&c, 2, &st, 1, 0);
    CHECK(sent_count == 1 && sent_len[0] == 34 && sent[0][24] == 3 && sent[0][25] == 0
              && sent[0][26] == 1 && sent[0][27] == 0xFF,
          "the report carries the count, then no image and no cue");
    // a resend after a STATUS with the same seq is still a resend: ACK, not applied twice
    fresh(&c);
    uint8_t fs[4] = {CMD_FAILSAFE, 0xF4, 0x01, FAILSAFE_REST};
    send_frame(&c, 3, fs, 4, 0);
    c.failsafe_action = FAILSAFE_HOLD;
    send_frame(&c, 3, &st, 1, 0);
    send_frame(&c, 3, fs, 4, 0);
    CHECK(sent_count == 3 && sent[2][2] == REPLY_ACK && c.failsafe_action == FAILSAFE_HOLD,
          "a resend after STATUS was applied again");
    // the same seq sixteen commands later with another payload is a new command
    uint8_t relax = CMD_RELAX;
    send_frame(&c, 3, &relax, 1, 0);
    CHECK(c.relaxed && sent[3][2] == REPLY_ACK, "RELAX with the last command's seq was not applied");
    // reconfiguring a live channel keeps its pulse (clamped into the new range) and holds it
    fresh(&c);
    config_one(&c, 1, 0);
    target_one(&c, 4800, 0);
    controller_frame(&c, 20);
    sent_count = 0;
    uint8_t moved[11] = {CMD_CONFIG, 0, 5, 0xE8, 0x03, 0xD0, 0x07, 0, 0, 0xDC, 0x05};
    send_frame(&c, 2, moved, 11, 30); // another pin: refused, the channel keeps its own
    CHECK(sent_count == 1 && sent[0][2] == REPLY_ERROR && sent[0][3] == ERR_CHANNEL
              && c.ch[0].pin == 2 && c.ch[0].max == 5000,
          "a live channel moved to another pin");
    uint8_t narrow[11] = {CMD_CONFIG, 0, 2, 0xE8, 0x03, 0xD0, 0x07, 0, 0, 0xDC, 0x05};
    send_frame(&c, 3, narrow, 11, 30);
    controller_frame(&c, 40);
    CHECK(c.ch[0].pin == 2 && controller_pulse(&c, 0) == 4000 && c.ch[0].target == 4000,
          "reconfigured: pin %u pulse %u", c.ch[0].pin, controller_pulse(&c, 0));
    // a range narrowed under a channel with a speed limit brings it in at that speed, no jump
    fresh(&c);
    config_one(&c, 1, 0);
    target_one(&c, 4800, 0);
    controller_frame(&c, 20);
    uint8_t slow[11] = {CMD_CONFIG, 0, 2, 0xE8, 0x03, 0xD0, 0x07, 0x64, 0, 0xDC, 0x05};
    send_frame(&c, 4, slow, 11, 30); // 1000..2000 us at 100 us/s: 2 us (4 ticks) a frame
    CHECK(controller_pulse(&c, 0) == 4800 && c.ch[0].target == 4000,
          "a narrowed range moved the pulse at once: %u", controller_pulse(&c, 0));
    controller_frame(&c, 40);
    CHECK(controller_pulse(&c, 0) == 4796, "narrowed: %u after a frame", controller_pulse(&c, 0));
}

int
main(int argc, char **argv)
{
    const char *vectors = argc > 1 ? argv[1] : "vectors.txt";
    int n = run_vectors(vectors);
    test_behaviour();
    test_exact_speed();
    test_soft_resume();
    test_what_keeps_the_failsafe_off();
    test_replies_and_resends();
    printf("%d vectors, %d checks: %d passed, %d failed\n", n, checks, checks - failures, failures);
    return failures ? 1 : 0;
}
