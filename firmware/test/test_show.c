// Host tests of standalone playback (SHOWIMAGE.md): every vector of showimage-vectors.txt, then
// the behaviour: the power-up cue, loops, the idle cue, debounced triggers, a host taking over
// and leaving, and an image that breaks a rule playing nothing.
#include <stdio.h>  // FILE, fopen, fgets, printf
#include <stdlib.h> // strtoul
#include <string.h> // strncmp, strchr, strstr, memcpy

#include "../src/core/controller.h" // controller_t and its interface
#include "../src/core/crc16.h"      // crc16_update
#include "../src/core/show.h"       // show_player_t and its interface
#include "check.h"                  // CHECK, checks, failures


static uint8_t image[4096];

static uint8_t
read_ram(uint16_t at)
{
    return at < sizeof image ? image[at] : 0;
}

static uint8_t
ignore(void *ctx, const uint8_t *frame, uint8_t len)
{
    (void)ctx;
    (void)frame;
    (void)len;
    return 1;
}

static uint16_t
hex_bytes(const char *text, uint8_t *out)
{
    uint16_t n = 0;
    while (*text && *text != '|') {
        char *end;
        unsigned long v = strtoul(text, &end, 16);
        if (end == text) {
            text++;
            continue;
        }
        out[n++] = (uint8_t)v;
        text = end;
    }
    return n;
}

static const struct {
    const char *rule;
    uint8_t status;
} RULES[] = {
    {"magic", SHOW_MAGIC},     {"version", SHOW_VERSION_}, {"length", SHOW_HEADER},
    {"crc", SHOW_CRC},         {"dt", SHOW_STREAM},        {"range", SHOW_STREAM},
    {"duration", SHOW_STREAM}, {"flags", SHOW_CUES},       {"trigger", SHOW_CUES},
};

// pulses@T=a,b,...: each channel's pulse at tick T of the show
static void
check_pulses(show_player_t *p, const char *name, const char *meaning)
{
    const char *at = meaning;
    while ((at = strstr(at, "pulses@"))) {
        char *end;
        uint16_t tick = (uint16_t)strtoul(at + 7, &end, 10);
        const char *v = end + 1;
        show_seek(p, tick);
        for (uint8_t e = 0; e < p->channels; e++) {
            unsigned long want = strtoul(v, &end, 10);
            uint16_t got = show_pulse(p, e);
            CHECK(got == want, "%s: channel entry %u at tick %u: %u, not %lu", name, e, tick, got,
                  want);
            v = end + 1;
        }
        at = end;
    }
}

static void
run_vectors(const char *path)
{
    FILE *f = fopen(path, "r");
    CHECK(f != NULL, "cannot open %s", path);
    if (!f) return;
    static char line[16384];
    int count = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || line[0] == '\n') continue;
        char name[64], kind[16];
        if (sscanf(line, "%63s %15s", name, kind) != 2) continue;
        const char *bytes = strstr(line, kind) + strlen(kind);
        const char *meaning = strchr(line, '|');
        uint16_t n = hex_bytes(bytes, image);
        controller_t c;
        controller_init(&c, 2, 0, 0, ignore, NULL);
        show_player_t p;
        uint8_t status = show_load(&p, &c, read_ram, n);
        count++;
        if (!strcmp(kind, "accept")) {
            CHECK(status == SHOW_OK, "%s: status %u", name, status);
            CHECK(p.channels == strtoul(strstr(meaning, "channels=") + 9, NULL, 10), "%s", name);
            CHECK(p.duration == strtoul(strstr(meaning, "duration=") + 9, NULL, 10), "%s", name);
            check_pulses(&p, name, meaning);
        } else {
            const char *rule = strstr(meaning, "rule=") + 5;
            uint8_t want = 0xFF;
            for (size_t i = 0; i < sizeof RULES / sizeof RULES[0]; i++)
                if (!strncmp(rule, RULES[i].rule, strlen(RULES[i].rule))) want = RULES[i].status;
            CHECK(status == want, "%s: status %u, not %u", name, status, want);
            CHECK(p.cue == SHOW_NO_CUE && c.show_status == status, "%s: it plays nothing", name);
            for (uint8_t ch = 0; ch < CTRL_CHANNELS; ch++)
                CHECK(!c.ch[ch].configured, "%s: channel %u configured", name, ch);
        }
    }
    fclose(f);
    CHECK(count >= 10, "%d vectors", count);
    printf("%d show image vectors\n", count);
}

/* ---------------------------------------------------------------- images made here */

static uint16_t len;

static void
put(uint8_t b)
{
    image[len++] = b;
}

static void
put16(uint16_t v)
{
    put((uint8_t)v);
    put((uint8_t)(v >> 8));
}

// One channel (0 on pin 2, 500..2500 us, speed `speed`), keys every `dt` ticks alternating
// 1000 and 2000 us, over `duration` ticks; cues as given (name, start, end, flags, pin).
typedef struct {
    const char *name;
    uint16_t start, end;
    uint8_t flags, pin;
} cue_t;

static void
make(uint16_t speed, uint16_t duration, uint8_t dt, const cue_t *cues, uint8_t m)
{
    len = 0;
    put('P'), put('P'), put('S'), put('I'), put(1), put(1), put(20), put(m);
    put16(0), put16(duration);
    uint16_t stream_at = (uint16_t)(12 + 14 + 14 * m);
    put(0), put(2), put16(500), put16(2500), put16(speed), put16(1500), put16(stream_at);
    uint16_t size_at = len;
    put16(0);
    for (uint8_t i = 0; i < m; i++) {
        uint8_t k = 0;
        for (; cues[i].name[k]; k++) put((uint8_t)cues[i].name[k]);
        for (; k < 8; k++) put(0);
        put16(cues[i].start), put16(cues[i].end), put(cues[i].flags), put(cues[i].pin);
    }
    put16(2000);
    uint16_t tick = 0;
    int up = 1;
    while (tick < duration) {
        uint8_t step = (uint8_t)(duration - tick < dt ? duration - tick : dt);
        put(step);
        int16_t d = up ? 2000 : -2000; // 1000 us either way, in half-us: two bytes
        uint16_t u = (uint16_t)d & 0x7FFF;
        put((uint8_t)(0x80 | (u >> 8)));
        put((uint8_t)u);
        up = !up;
        tick = (uint16_t)(tick + step);
    }
    uint16_t size = (uint16_t)(len - stream_at);
    image[size_at] = (uint8_t)size, image[size_at + 1] = (uint8_t)(size >> 8);
    uint16_t total = (uint16_t)(len + 2);
    image[8] = (uint8_t)total, image[9] = (uint8_t)(total >> 8);
    uint16_t crc = CRC16_INIT;
    for (uint16_t i = 0; i < len; i++) crc = crc16_update(crc, image[i]);
    put((uint8_t)(crc >> 8)), put((uint8_t)crc);
}

static void
frame(show_player_t *p, controller_t *c, uint32_t *now, uint32_t pins_low)
{
    c->now_ms = *now;
    show_frame(p, c, pins_low);
    controller_frame(c, *now);
    *now += 20;
}

static void
send(controller_t *c, uint8_t seq, const uint8_t *payload, uint8_t n, uint32_t now)
{
    uint8_t f[LINK_MAX_LEN];
    uint8_t l = link_encode(seq, payload, n, f);
    controller_receive(c, f, l, now);
}

static void
test_power_up_loop(void)
{
    cue_t cues[] = {{"show", 0, 100, 1 | 2, 0}};
    make(0, 100, 50, cues, 1);
    controller_t c;
    controller_init(&c, 2, 0, 0, ignore, NULL);
    show_player_t p;
    CHECK(show_load(&p, &c, read_ram, len) == SHOW_OK, "loads");
    CHECK(c.ch[0].configured && c.ch[0].pin == 2 && c.ch[0].current == 3000, "configured");
    uint32_t now = 0;
    uint16_t seen[250];
    for (int i = 0; i < 250; i++) {
        frame(&p, &c, &now, 0);
        seen[i] = controller_pulse(&c, 0);
    }
    // keys: 0 -> 2000, 50 -> 4000, 100 -> 2000 half-us; a lap is 100 ticks
    CHECK(seen[0] == 2000 && seen[25] == 3000 && seen[50] == 4000 && seen[75] == 3000,
          "the first lap: %u %u %u %u", seen[0], seen[25], seen[50], seen[75]);
    CHECK(seen[100] == 2000 && seen[150] == 4000 && seen[199] == 2040, "the second lap: %u %u %u",
          seen[100], seen[150], seen[199]);
    CHECK(c.failsafes == 0 && !c.relaxed, "no failsafe while the show plays (%u)", c.failsafes);
    CHECK(c.show_flags == 1 && c.show_cue == 0, "STATUS says it plays");
}

static void
test_end_idle_and_hold(void)
{
    cue_t cues[] = {{"once", 0, 50, 2, 0}, {"idle", 50, 100, 4, 0}};
    make(0, 100, 50, cues, 2);
    controller_t c;
    controller_init(&c, 2, 0, 0, ignore, NULL);
    show_player_t p;
    show_load(&p, &c, read_ram, len);
    uint32_t now = 0;
    for (int i = 0; i <= 50; i++) frame(&p, &c, &now, 0);
    CHECK(controller_pulse(&c, 0) == 4000, "the cue's end: %u", controller_pulse(&c, 0));
    frame(&p, &c, &now, 0);
    CHECK(p.cue == 1 && controller_pulse(&c, 0) == 4000, "then the idle cue from its start");
    for (int i = 0; i < 25; i++) frame(&p, &c, &now, 0);
    CHECK(controller_pulse(&c, 0) == 3000, "idle plays: %u", controller_pulse(&c, 0));
    cue_t alone[] = {{"once", 0, 50, 2, 0}};
    make(0, 100, 50, alone, 1);
    show_load(&p, &c, read_ram, len);
    for (int i = 0; i < 80; i++) frame(&p, &c, &now, 0);
    CHECK(p.held && controller_pulse(&c, 0) == 4000 && c.show_flags == 5,
          "no idle: the last pulse held (%u, flags %u)", controller_pulse(&c, 0), c.show_flags);
}

static void
test_triggers_are_debounced(void)
{
    cue_t cues[] = {{"a", 0, 50, 0, 0}, {"b", 50, 100, 0, 14}};
    make(0, 100, 50, cues, 2);
    controller_t c;
    controller_init(&c, 2, 0, 0, ignore, NULL);
    show_player_t p;
    show_load(&p, &c, read_ram, len);
    CHECK(p.cue == SHOW_NO_CUE && p.triggers == (1UL << 14), "nothing at power-up");
    uint32_t now = 0;
    frame(&p, &c, &now, 1UL << 14); // one frame low: a bounce
    frame(&p, &c, &now, 0);
    frame(&p, &c, &now, 1UL << 14);
    frame(&p, &c, &now, 0);
    CHECK(p.cue == SHOW_NO_CUE, "a bounce starts nothing");
    frame(&p, &c, &now, 1UL << 14);
    frame(&p, &c, &now, 1UL << 14);
    CHECK(p.cue == 1, "low at two frames: its cue (%u)", p.cue);
    frame(&p, &c, &now, (1UL << 14) | (1UL << 3)); // held down, and a pin with no cue
    for (int i = 0; i < 30; i++) frame(&p, &c, &now, 1UL << 14);
    CHECK(p.cue == 1 && p.tick == 50 + 32, "held down: not started again (tick %u)", p.tick);
    frame(&p, &c, &now, 0);
    frame(&p, &c, &now, 0);
    frame(&p, &c, &now, 1UL << 14);
    frame(&p, &c, &now, 1UL << 14);
    CHECK(p.cue == 1 && p.tick == 51, "pressed again: from its start (tick %u)", p.tick);
}

static void
test_a_host_takes_over_and_leaves(void)
{
    cue_t cues[] = {{"show", 0, 100, 1 | 2, 0}};
    make(500, 100, 50, cues, 1); // 500 us/s: 20 half-us a frame
    controller_t c;
    controller_init(&c, 2, 0, 0, ignore, NULL);
    show_player_t p;
    show_load(&p, &c, read_ram, len);
    uint32_t now = 0;
    for (int i = 0; i < 10; i++) frame(&p, &c, &now, 0);
    uint16_t tick = p.tick;
    uint8_t t[4] = {CMD_TARGETS, 1, 0xF0, 0x0A}; // 1400 us
    for (int i = 0; i < 20; i++) {
        send(&c, 1, t, 4, now);
        frame(&p, &c, &now, 0);
    }
    CHECK(p.paused && p.tick == tick && c.ch[0].target == 2800 && c.show_flags == 3,
          "the host's targets win; the show waits (tick %u, target %u)", p.tick, c.ch[0].target);
    uint8_t relax = CMD_RELAX;
    send(&c, 2, &relax, 1, now);
    int frames = 0;
    while (p.paused && frames < 100) {
        frame(&p, &c, &now, 0);
        frames++;
    }
    CHECK(frames == 25 || frames == 26, "the show resumes 500 ms after the host's last command "
                                        "(%d frames)", frames);
    uint16_t before = controller_pulse(&c, 0);
    frame(&p, &c, &now, 0);
    uint16_t after = controller_pulse(&c, 0);
    CHECK(!c.relaxed && before != 0 && (after > before ? after - before : before - after) <= 20,
          "softly, at the channel's speed (%u -> %u)", before, after);
    CHECK(c.failsafes == 0 || c.failsafes == 1, "failsafes %u", c.failsafes);
}

static void
test_a_broken_image_plays_nothing(void)
{
    cue_t cues[] = {{"show", 0, 100, 1 | 2, 0}};
    make(0, 100, 50, cues, 1);
    image[20] ^= 1;
    controller_t c;
    controller_init(&c, 2, 0, 0, ignore, NULL);
    show_player_t p;
    CHECK(show_load(&p, &c, read_ram, len) == SHOW_CRC, "the CRC");
    uint32_t now = 0;
    for (int i = 0; i < 10; i++) frame(&p, &c, &now, 0);
    CHECK(!c.ch[0].configured && controller_pulse(&c, 0) == 0 && c.show_status == SHOW_CRC,
          "nothing pulses, STATUS says why");
    CHECK(show_load(&p, &c, read_ram, 0) == SHOW_NONE, "no image");
}

/* ---------------------------------------------------------------- the EEPROM upload */

static uint8_t eeprom[1024];
static int eeprom_queued; // bytes written but "still going in"
static uint8_t flash_copy[4096];
static uint16_t flash_len;

static uint8_t
ee_read(uint16_t at)
{
    return at < sizeof eeprom ? eeprom[at] : 0xFF;
}

static uint8_t
ee_write(uint16_t at, uint8_t b)
{
    eeprom[at] = b;
    eeprom_queued++;
    return 1;
}

static uint8_t
ee_busy(void)
{
    return eeprom_queued > 0;
}

static uint8_t
flash_read(uint16_t at)
{
    return flash_copy[at];
}

static const show_store_t STORE = {ee_read, ee_write, ee_busy, sizeof eeprom};

static uint8_t replies[16][LINK_MAX_LEN];
static int reply_count;

static uint8_t
keep(void *ctx, const uint8_t *f, uint8_t n)
{
    (void)ctx;
    if (reply_count < 16) memcpy(replies[reply_count], f, n);
    reply_count++;
    return 1;
}

// The reply code (REPLY_ACK, or the ERROR's code) to a command sent now
static int
command(controller_t *c, uint8_t seq, const uint8_t *payload, uint8_t n)
{
    reply_count = 0;
    send(c, seq, payload, n, c->now_ms);
    if (reply_count != 1) return -1;
    return replies[0][2] == REPLY_ERROR ? replies[0][3] : replies[0][2];
}

static void
upload(controller_t *c, const uint8_t *data, uint16_t n, int chunk)
{
    uint8_t seq = 1;
    for (uint16_t at = 0; at < n; at = (uint16_t)(at + chunk)) {
        uint8_t p[64] = {CMD_IMAGE_WRITE, (uint8_t)at, (uint8_t)(at >> 8)};
        uint8_t k = (uint8_t)(n - at < chunk ? n - at : chunk);
        memcpy(p + 3, data + at, k);
        eeprom_queued = 1; // the last chunk's bytes still going in
        int r = command(c, (uint8_t)(seq++ & 15), p, (uint8_t)(3 + k));
        CHECK(r == ERR_BUSY, "a write while the last is going in: busy (%d)", r);
        eeprom_queued = 0; // gone in
        r = command(c, (uint8_t)(seq++ & 15), p, (uint8_t)(3 + k));
        CHECK(r == REPLY_ACK, "written at %u: %d", at, r);
        eeprom_queued = 0;
    }
}

static void
test_an_image_uploaded_into_eeprom_plays_and_survives_a_reset(void)
{
    cue_t flash_cues[] = {{"flash", 0, 100, 1 | 2, 0}};
    make(0, 100, 50, flash_cues, 1);
    memcpy(flash_copy, image, len);
    flash_len = len;
    cue_t cues[] = {{"eeprom", 0, 100, 1 | 2, 0}};
    make(0, 100, 25, cues, 1); // another show: keys every 25 ticks
    memset(eeprom, 0xFF, sizeof eeprom);
    eeprom_queued = 0;
    controller_t c;
    controller_init(&c, 2, 0, 0, keep, NULL);
    show_player_t p;
    CHECK(show_boot(&p, &c, &STORE, flash_read, flash_len) == SHOW_OK && !p.from_store,
          "no image in the EEPROM: the flash's");
    upload(&c, image, len, 40);
    uint8_t commit[3] = {CMD_IMAGE_COMMIT, (uint8_t)len, (uint8_t)(len >> 8)};
    CHECK(command(&c, 5, commit, 3) == REPLY_ACK && p.from_store && p.cue == 0,
          "committed: it plays (status %u)", c.show_status);
    uint32_t now = c.now_ms;
    for (int i = 0; i < 26; i++) frame(&p, &c, &now, 0);
    // reset: a new controller and player over the same EEPROM
    controller_t c2;
    controller_init(&c2, 2, 0, 0, keep, NULL);
    show_player_t p2;
    CHECK(show_boot(&p2, &c2, &STORE, flash_read, flash_len) == SHOW_OK && p2.from_store,
          "after a reset: the EEPROM's image");
    now = 0;
    uint16_t seen[60];
    for (int i = 0; i < 60; i++) {
        frame(&p2, &c2, &now, 0);
        seen[i] = controller_pulse(&c2, 0);
    }
    CHECK(seen[25] == 4000 && seen[50] == 2000, "the uploaded show plays: %u %u", seen[25],
          seen[50]);
    // a broken upload: refused, nothing plays, STATUS says why
    uint8_t bad[64];
    memcpy(bad, image, 64);
    bad[30] ^= 1;
    upload(&c2, bad, 64, 32);
    CHECK(p2.status == SHOW_NONE && p2.cue == SHOW_NO_CUE, "written over: it stopped");
    CHECK(command(&c2, 6, commit, 3) == ERR_IMAGE && c2.show_status == SHOW_CRC,
          "a damaged image is refused (status %u)", c2.show_status);
    uint8_t clear = CMD_IMAGE_CLEAR;
    eeprom_queued = 1;
    CHECK(command(&c2, 7, &clear, 1) == ERR_BUSY, "clear waits for the writes");
    eeprom_queued = 0;
    CHECK(command(&c2, 8, &clear, 1) == REPLY_ACK && !p2.from_store && p2.status == SHOW_OK,
          "cleared: the flash's image again");
    uint8_t past[5] = {CMD_IMAGE_WRITE, 0xFF, 0x03, 1, 2}; // bytes 1023 and 1024
    CHECK(command(&c2, 9, past, 5) == ERR_ARGUMENTS, "a write past the EEPROM");
    eeprom_queued = 0;
    uint8_t too_long[3] = {CMD_IMAGE_COMMIT, 0x01, 0x04};
    CHECK(command(&c2, 10, too_long, 3) == ERR_ARGUMENTS, "a commit longer than the EEPROM");
    controller_t c3;
    controller_init(&c3, 2, 0, 0, keep, NULL);
    show_player_t p3;
    uint8_t unknown = CMD_IMAGE_CLEAR;
    CHECK(command(&c3, 1, &unknown, 1) == ERR_UNKNOWN, "no EEPROM: an unknown command");
    (void)p3;
}

// One channel on `pin` (channel `ch`), a power-up loop: for images on other pins than the last
static void
make_on(uint8_t ch, uint8_t pin)
{
    cue_t cues[] = {{"show", 0, 100, 1 | 2, 0}};
    make(0, 100, 50, cues, 1);
    image[12] = ch;
    image[13] = pin;
    uint16_t crc = CRC16_INIT;
    for (uint16_t i = 0; i < len - 2; i++) crc = crc16_update(crc, image[i]);
    image[len - 2] = (uint8_t)(crc >> 8), image[len - 1] = (uint8_t)crc;
}

static void
test_a_new_image_replaces_the_last_on_other_pins(void)
{
    memset(eeprom, 0xFF, sizeof eeprom);
    eeprom_queued = 0;
    controller_t c;
    controller_init(&c, 2, 0, 0, keep, NULL);
    show_player_t p;
    show_boot(&p, &c, &STORE, flash_read, 0);
    for (uint8_t ch = 0; ch < CTRL_CHANNELS; ch++) // a host's puppet on every channel
        controller_config(&c, ch, (uint8_t)(ch + 2), 500, 2500, 0, 1500);
    make_on(5, 9);
    upload(&c, image, len, 56);
    uint8_t commit[3] = {CMD_IMAGE_COMMIT, (uint8_t)len, (uint8_t)(len >> 8)};
    CHECK(command(&c, 5, commit, 3) == REPLY_ACK, "channel 5 on pin 9 (status %u)", c.show_status);
    make_on(0, 9); // the same pin on another channel: as a new board would take it
    upload(&c, image, len, 56);
    CHECK(command(&c, 6, commit, 3) == REPLY_ACK && c.ch[0].pin == 9,
          "the next image on other pins (status %u)", c.show_status);
    uint8_t pulsing = 0;
    for (uint8_t ch = 0; ch < CTRL_CHANNELS; ch++) pulsing += c.ch[ch].configured;
    CHECK(pulsing == 1, "only the new image's channel pulses (%u)", pulsing);
    // a write past the image playing leaves it playing; one over it stops it
    uint8_t far[4] = {CMD_IMAGE_WRITE, 0xE8, 0x03, 7}; // byte 1000
    CHECK(command(&c, 7, far, 4) == REPLY_ACK && p.status == SHOW_OK && p.cue == 0,
          "a write past the image: it plays on");
    eeprom_queued = 0;
    // a refused commit: nothing plays now, STATUS says so, and nothing at the next boot
    image[len - 1] ^= 1;
    upload(&c, image, len, 56);
    CHECK(command(&c, 8, commit, 3) == ERR_IMAGE, "refused");
    CHECK(c.show_cue == SHOW_NO_CUE && c.show_flags == 0 && c.show_status == SHOW_CRC,
          "STATUS: no cue, nothing plays (cue %u, flags %u)", c.show_cue, c.show_flags);
    CHECK(eeprom[0] == 0xFF, "erased: it does not play at the next boot");
    eeprom_queued = 0;
    controller_t c2;
    controller_init(&c2, 2, 0, 0, keep, NULL);
    show_player_t p2;
    CHECK(show_boot(&p2, &c2, &STORE, flash_read, 0) == SHOW_NONE, "the next boot: no image");
}

static void
test_the_idle_cue_plays_at_boot_without_a_power_up_one(void)
{
    cue_t cues[] = {{"wave", 0, 50, 0, 14}, {"idle", 50, 100, 1 | 4, 0}};
    make(0, 100, 50, cues, 2);
    controller_t c;
    controller_init(&c, 2, 0, 0, ignore, NULL);
    show_player_t p;
    show_load(&p, &c, read_ram, len);
    CHECK(p.cue == 1 && c.show_cue == 1 && c.show_flags == 1, "idle plays (cue %u)", p.cue);
}

int
main(int argc, char **argv)
{
    run_vectors(argc > 1 ? argv[1] : "showimage-vectors.txt");
    test_power_up_loop();
    test_end_idle_and_hold();
    test_triggers_are_debounced();
    test_a_host_takes_over_and_leaves();
    test_a_broken_image_plays_nothing();
    test_an_image_uploaded_into_eeprom_plays_and_survives_a_reset();
    test_a_new_image_replaces_the_last_on_other_pins();
    test_the_idle_cue_plays_at_boot_without_a_power_up_one();
    printf("%d checks: %d passed, %d failed\n", checks, checks - failures, failures);
    return failures ? 1 : 0;
}
