// Standalone playback: the show image's rules (SHOWIMAGE.md) checked in the order the host's
// reader checks them, and its cues played into the channels' targets. About 150 bytes of RAM
// for twelve channels; the image itself stays where the board keeps it (flash or EEPROM).
#include "show.h" // show_player_t, SHOW_*

#include "crc16.h" // crc16_update, CRC16_INIT

#define HEADER 12
#define ENTRY 14 // a channel entry, and a cue entry
#define HOST_TIMEOUT_MS 500 // a host's presence, when its failsafe has no timeout

#ifdef __AVR__
#define SMALL __attribute__((noinline)) // called from many places: one copy, not many
#else
#define SMALL
#endif

static void report(const show_player_t *p, controller_t *c);

static SMALL uint16_t
rd16(const show_player_t *p, uint16_t at)
{
    return (uint16_t)(p->read(at) | (p->read((uint16_t)(at + 1)) << 8));
}

static uint16_t
cue_at(const show_player_t *p, uint8_t i)
{
    return (uint16_t)(HEADER + ENTRY * p->channels + ENTRY * i);
}

// A key's delta at `at`: its value into *d, its size (1 or 2) returned
static SMALL uint8_t
delta(const show_player_t *p, uint16_t at, int16_t *d)
{
    uint8_t b = p->read(at);
    if (b < 0x80) {
        *d = (int16_t)((b ^ 0x40) - 0x40);
        return 1;
    }
    uint16_t u = (uint16_t)(((b & 0x7F) << 8) | p->read((uint16_t)(at + 1)));
    *d = (int16_t)((int32_t)(u ^ 0x4000) - 0x4000);
    return 2;
}

/* ---------------------------------------------------------------- the rules */

static uint8_t
check_stream(const show_player_t *p, uint16_t at, uint16_t size, uint16_t lo, uint16_t hi)
{
    uint16_t end = (uint16_t)(at + size);
    if (size < 2) return SHOW_STREAM;
    int32_t value = rd16(p, at);
    uint32_t tick = 0;
    at = (uint16_t)(at + 2);
    for (;;) {
        if (value < 2 * (int32_t)lo || value > 2 * (int32_t)hi) return SHOW_STREAM;
        if (at == end) break;
        uint8_t dt = p->read(at);
        if (dt == 0 || (uint16_t)(at + 1) >= end) return SHOW_STREAM;
        if (p->read((uint16_t)(at + 1)) >= 0x80 && (uint16_t)(at + 2) >= end) return SHOW_STREAM;
        int16_t d;
        uint8_t n = delta(p, (uint16_t)(at + 1), &d);
        tick += dt;
        if (tick > p->duration) return SHOW_STREAM;
        value += d;
        at = (uint16_t)(at + 1 + n);
    }
    return tick == p->duration ? SHOW_OK : SHOW_STREAM;
}

static uint8_t
check_channels(show_player_t *p, uint16_t streams_at, uint16_t streams_end)
{
    uint16_t expected = streams_at;
    for (uint8_t i = 0; i < p->channels; i++) {
        uint16_t at = (uint16_t)(HEADER + ENTRY * i);
        uint8_t ch = p->read(at), pin = p->read((uint16_t)(at + 1));
        uint16_t lo = rd16(p, (uint16_t)(at + 2)), hi = rd16(p, (uint16_t)(at + 4));
        uint16_t rest = rd16(p, (uint16_t)(at + 8));
        uint16_t offset = rd16(p, (uint16_t)(at + 10)), size = rd16(p, (uint16_t)(at + 12));
        if (ch >= CTRL_CHANNELS || (i && ch <= p->ch[i - 1])) return SHOW_CHANNELS;
        if (pin < CTRL_PIN_LO || pin > CTRL_PIN_HI) return SHOW_CHANNELS;
        for (uint8_t j = 0; j < i; j++)
            if (p->read((uint16_t)(HEADER + ENTRY * j + 1)) == pin) return SHOW_CHANNELS;
        if (lo < CTRL_MIN_US || hi > CTRL_MAX_US || lo >= hi || rest < lo || rest > hi)
            return SHOW_CHANNELS;
        if (offset != expected || (uint32_t)offset + size > streams_end) return SHOW_CHANNELS;
        expected = (uint16_t)(offset + size);
        p->ch[i] = ch;
        uint8_t s = check_stream(p, offset, size, lo, hi);
        if (s) return s;
    }
    return expected == streams_end ? SHOW_OK : SHOW_STREAM;
}

static uint8_t
name_char(uint8_t b)
{
    return (b >= 'A' && b <= 'Z') || (b >= 'a' && b <= 'z') || (b >= '0' && b <= '9') || b == '-'
           || b == '_';
}

static uint8_t
check_cues(show_player_t *p)
{
    uint8_t power_up = 0, idle = 0;
    p->triggers = 0;
    for (uint8_t i = 0; i < p->cues; i++) {
        uint16_t at = cue_at(p, i);
        uint8_t len = 0;
        while (len < 8 && p->read((uint16_t)(at + len))) len++;
        if (len == 0) return SHOW_CUES;
        for (uint8_t k = 0; k < 8; k++) {
            uint8_t b = p->read((uint16_t)(at + k));
            if (k < len ? !name_char(b) : b != 0) return SHOW_CUES;
        }
        for (uint8_t j = 0; j < i; j++) { // a second cue of the same name
            uint8_t k = 0;
            while (k < 8 && p->read((uint16_t)(at + k)) == p->read((uint16_t)(cue_at(p, j) + k)))
                k++;
            if (k == 8) return SHOW_CUES;
        }
        uint16_t start = rd16(p, (uint16_t)(at + 8)), end = rd16(p, (uint16_t)(at + 10));
        uint8_t flags = p->read((uint16_t)(at + 12)), pin = p->read((uint16_t)(at + 13));
        if (!(start < end && end <= p->duration)) return SHOW_CUES;
        if (flags & ~7) return SHOW_CUES;
        if (pin) {
            if (pin < 2 || pin >= SHOW_TRIGGER_PINS || (p->triggers & (1UL << pin)))
                return SHOW_CUES;
            for (uint8_t e = 0; e < p->channels; e++)
                if (p->read((uint16_t)(HEADER + ENTRY * e + 1)) == pin) return SHOW_CUES;
            p->triggers |= 1UL << pin;
        }
        if ((flags & 2) && power_up++) return SHOW_CUES;
        if ((flags & 4) && idle++) return SHOW_CUES;
    }
    return SHOW_OK;
}

static uint8_t
check(show_player_t *p)
{
    if (p->size == 0) return SHOW_NONE;
    if (p->size < HEADER + 2) return SHOW_HEADER;
    if (p->read(0) != 'P' || p->read(1) != 'P' || p->read(2) != 'S' || p->read(3) != 'I')
        return SHOW_MAGIC;
    if (p->read(4) != SHOW_VERSION) return SHOW_VERSION_;
    p->channels = p->read(5);
    p->cues = p->read(7);
    uint16_t length = rd16(p, 8);
    if (p->channels < 1 || p->channels > CTRL_CHANNELS || p->read(6) != SHOW_TICK_MS
        || p->cues > SHOW_MAX_CUES || length != p->size)
        return SHOW_HEADER;
    uint16_t crc = CRC16_INIT;
    for (uint16_t i = 0; i < (uint16_t)(length - 2); i++) crc = crc16_update(crc, p->read(i));
    uint16_t stored = (uint16_t)((p->read((uint16_t)(length - 2)) << 8)
                                 | p->read((uint16_t)(length - 1)));
    if (crc != stored) return SHOW_CRC;
    p->duration = rd16(p, 10);
    if (p->duration < 1) return SHOW_HEADER;
    uint32_t tables_end = HEADER + (uint32_t)ENTRY * (p->channels + p->cues);
    if (tables_end > (uint32_t)length - 2) return SHOW_HEADER;
    uint8_t s = check_channels(p, (uint16_t)tables_end, (uint16_t)(length - 2));
    return s ? s : check_cues(p);
}

/* ---------------------------------------------------------------- playing */

static void advance(show_player_t *p, uint8_t e);

// The cursor of entry e at its stream's start, then on the segment holding the player's tick
static void
seek(show_player_t *p, uint8_t e)
{
    show_cursor_t *k = &p->cursor[e];
    uint16_t entry = (uint16_t)(HEADER + ENTRY * e);
    uint16_t at = rd16(p, (uint16_t)(entry + 10));
    k->end = (uint16_t)(at + rd16(p, (uint16_t)(entry + 12)));
    k->va = k->vb = rd16(p, at);
    k->a = k->b = 0;
    k->at = (uint16_t)(at + 2);
    advance(p, e);
}

uint16_t
show_pulse(const show_player_t *p, uint8_t e)
{
    const show_cursor_t *k = &p->cursor[e];
    if (p->tick >= k->b || k->b == k->a) return p->tick >= k->b ? k->vb : k->va;
    int32_t d = (int32_t)k->vb - (int32_t)k->va, span = (int32_t)(k->b - k->a);
    int32_t x = d * (int32_t)(p->tick - k->a);
    int32_t q = (2 * (x < 0 ? -x : x) + span) / (2 * span); // rounded half away from zero
    return (uint16_t)((int32_t)k->va + (x < 0 ? -q : q));
}

// On to the segment holding the player's tick (the last key held past the stream's end)
static void
advance(show_player_t *p, uint8_t e)
{
    show_cursor_t *k = &p->cursor[e];
    while (p->tick >= k->b && k->at < k->end) {
        int16_t d;
        uint8_t dt = p->read(k->at);
        uint8_t n = delta(p, (uint16_t)(k->at + 1), &d);
        k->a = k->b;
        k->va = k->vb;
        k->b = (uint16_t)(k->b + dt);
        k->vb = (uint16_t)(k->vb + d);
        k->at = (uint16_t)(k->at + 1 + n);
    }
    if (p->tick >= k->b) { // the last key: held
        k->a = k->b;
        k->va = k->vb;
    }
}

void
show_start(show_player_t *p, uint8_t cue)
{
    p->held = 0;
    if (p->status != SHOW_OK || cue >= p->cues) {
        p->cue = SHOW_NO_CUE;
        if (p->c) report(p, p->c);
        return;
    }
    p->cue = cue;
    show_seek(p, rd16(p, (uint16_t)(cue_at(p, cue) + 8)));
    if (p->c) report(p, p->c); // STATUS says so at once, not a frame later
}

void
show_seek(show_player_t *p, uint16_t tick)
{
    p->tick = tick;
    for (uint8_t e = 0; e < p->channels; e++) seek(p, e);
}

static uint8_t
find_cue(const show_player_t *p, uint8_t flag, uint8_t pin)
{
    for (uint8_t i = 0; i < p->cues; i++) {
        uint16_t at = cue_at(p, i);
        if (flag ? (p->read((uint16_t)(at + 12)) & flag) : p->read((uint16_t)(at + 13)) == pin)
            return i;
    }
    return SHOW_NO_CUE;
}

uint8_t
show_load(show_player_t *p, controller_t *c, show_read_fn read, uint16_t size)
{
    p->read = read;
    p->size = size;
    p->c = c;
    p->tick = 0;
    p->channels = p->cues = 0;
    p->cue = SHOW_NO_CUE;
    p->held = p->paused = 0;
    p->triggers = p->low = p->stable = 0;
    p->status = check(p);
    c->show_status = p->status;
    if (p->status != SHOW_OK) {
        p->channels = p->cues = 0;
        p->triggers = 0;
        report(p, c);
        return p->status;
    }
    for (uint8_t e = 0; e < p->channels; e++) {
        uint16_t at = (uint16_t)(HEADER + ENTRY * e);
        if (controller_config(c, p->read(at), p->read((uint16_t)(at + 1)),
                              rd16(p, (uint16_t)(at + 2)), rd16(p, (uint16_t)(at + 4)),
                              rd16(p, (uint16_t)(at + 6)), rd16(p, (uint16_t)(at + 8)))) {
            // a pin already pulsing another channel (it never changes channel until a reset)
            p->status = c->show_status = SHOW_CHANNELS;
            p->channels = p->cues = 0;
            p->triggers = 0;
            report(p, c);
            return p->status;
        }
    }
    uint8_t first = find_cue(p, 2, 0); // the power-up cue, else the idle one
    show_start(p, first != SHOW_NO_CUE ? first : find_cue(p, 4, 0));
    return p->status;
}

/* ---------------------------------------------------------------- the EEPROM's image */

static uint8_t
store_has_image(const show_store_t *s)
{
    return s && s->size >= HEADER + 2 && s->read(0) == 'P' && s->read(1) == 'P'
           && s->read(2) == 'S' && s->read(3) == 'I';
}

static uint8_t
load_from(show_player_t *p)
{
    const show_store_t *s = p->store;
    p->from_store = store_has_image(s);
    if (!p->from_store) return show_load(p, p->c, p->flash, p->flash_size);
    uint16_t length = (uint16_t)(s->read(8) | (s->read(9) << 8));
    // a length past the EEPROM: refused by the header rule, as an image too short to read is
    return show_load(p, p->c, s->read, length <= s->size ? length : (uint16_t)(HEADER + 1));
}

// IMAGE_WRITE, IMAGE_COMMIT, IMAGE_CLEAR (PROTOCOL.md): the upload of an image into the EEPROM
static uint8_t
show_command(void *ctx, uint8_t cmd, const uint8_t *a, uint8_t n)
{
    show_player_t *p = ctx;
    const show_store_t *s = p->store;
    if (cmd != CMD_IMAGE_WRITE && cmd != CMD_IMAGE_COMMIT && cmd != CMD_IMAGE_CLEAR)
        return CTRL_NOT_MINE;
    if (cmd == CMD_IMAGE_WRITE) {
        if (n < 3) return ERR_ARGUMENTS;
        uint16_t at = (uint16_t)(a[0] | (a[1] << 8));
        if ((uint32_t)at + (uint32_t)(n - 2) > s->size) return ERR_ARGUMENTS;
        if (s->busy()) return ERR_BUSY;
        if (p->from_store && at < p->size) { // the image playing is written over: it stops
            p->status = SHOW_NONE;
            p->cue = SHOW_NO_CUE;
            p->held = p->paused = 0;
            p->channels = p->cues = 0;
            p->triggers = 0;
            report(p, p->c);
        }
        for (uint8_t i = 2; i < n; i++)
            if (!s->write((uint16_t)(at + i - 2), a[i])) return ERR_BUSY; // never: it holds 64
        return 0;
    }
    if (s->busy()) return ERR_BUSY;
    if (cmd == CMD_IMAGE_CLEAR) {
        if (n) return ERR_ARGUMENTS;
        s->write(0, 0xFF);        // no magic: the flash's image (or none) from now on
        p->store = 0;             // (the write is still going in)
        controller_release(p->c); // the old image's channels: free for the new one's
        load_from(p);
        p->store = s;
        return 0;
    }
    if (n != 2) return ERR_ARGUMENTS;
    uint16_t length = (uint16_t)(a[0] | (a[1] << 8));
    if (length > s->size) return ERR_ARGUMENTS;
    p->from_store = 1;
    controller_release(p->c); // the old image's channels (or a host's): free for the new one's
    if (show_load(p, p->c, s->read, length) == SHOW_OK) return 0;
    s->write(0, 0xFF); // refused: erased, so that it does not play at the next boot either
    return ERR_IMAGE;
}

uint8_t
show_boot(show_player_t *p, controller_t *c, const show_store_t *store, show_read_fn flash,
          uint16_t flash_size)
{
    p->c = c;
    p->store = store;
    p->flash = flash;
    p->flash_size = flash_size;
    if (store) {
        c->extra = show_command;
        c->extra_ctx = p;
    }
    return load_from(p);
}

uint8_t
show_host_present(const controller_t *c)
{
    uint16_t timeout = c->failsafe_timeout_ms ? c->failsafe_timeout_ms : HOST_TIMEOUT_MS;
    return c->host_seen && (int32_t)(c->now_ms - c->last_good_ms) < (int32_t)timeout;
}

static void
triggers(show_player_t *p, const controller_t *c, uint32_t pins_low)
{
    uint32_t pulsed = 0; // a pin a host has since given a channel pulses: never a trigger
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++)
        if (c->ch[i].configured) pulsed |= 1UL << c->ch[i].pin;
    pins_low &= p->triggers & ~pulsed;
    uint32_t steady = ~(pins_low ^ p->low); // the same at two frames in a row
    uint32_t was = p->stable;
    p->stable = (p->stable & ~steady) | (pins_low & steady);
    p->low = pins_low;
    uint32_t pressed = p->stable & ~was;
    for (uint8_t pin = 2; pressed && pin < SHOW_TRIGGER_PINS; pin++)
        if (pressed & (1UL << pin)) {
            show_start(p, find_cue(p, 0, pin));
            pressed = 0; // one cue a frame: the lowest pin's
        }
}

static void
report(const show_player_t *p, controller_t *c)
{
    c->show_status = p->status;
    c->show_cue = p->cue;
    c->show_tick = p->tick;
    c->show_flags = (uint8_t)((p->cue != SHOW_NO_CUE ? 1 : 0) | (p->paused ? 2 : 0)
                              | (p->held ? 4 : 0));
}

void
show_frame(show_player_t *p, controller_t *c, uint32_t pins_low)
{
    c->standalone = 0;
    if (p->status != SHOW_OK) return;
    triggers(p, c, pins_low);
    if (c->host_seen && !show_host_present(c)) c->host_seen = 0; // the host left
    p->paused = c->host_seen;
    if (p->cue == SHOW_NO_CUE || p->paused) {
        report(p, c);
        return;
    }
    c->standalone = 1; // the show has the channels: the failsafe waits for a host
    c->relaxed = 0;
    c->failsafe_active = 0;
    for (uint8_t e = 0; e < p->channels; e++) {
        advance(p, e);
        controller_target(c, p->ch[e], show_pulse(p, e));
    }
    report(p, c);
    if (p->held) return;
    uint16_t at = cue_at(p, p->cue);
    uint16_t end = rd16(p, (uint16_t)(at + 10));
    if (p->read((uint16_t)(at + 12)) & 1) { // a loop: its end is its start again, so that
        if ((uint16_t)(p->tick + 1) >= end) show_start(p, p->cue); // a lap is end - start ticks
        else p->tick++;
        return;
    }
    if (p->tick < end) {
        p->tick++;
        return;
    }
    uint8_t idle = find_cue(p, 4, 0);
    if (idle != SHOW_NO_CUE) show_start(p, idle);
    else p->held = 1; // the last pulses, held
}
