// The firmware's logic (PROTOCOL.md): commands in, replies out, channels slewing toward their
// targets one 20 ms frame at a time, and the link-loss failsafe. No board code here: the host
// build runs this same file under the C tests.
#include "controller.h" // controller_t, CMD_*, REPLY_*

static uint16_t
u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static void
put32(uint8_t *p, uint32_t v)
{
    for (uint8_t i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}

static uint16_t
clamp(uint16_t v, uint16_t lo, uint16_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* ---------------------------------------------------------------- replies */

// Queued whole or not at all: a reply that does not fit the board's transmit queue is dropped
// and counted, never waited for (a flood of requests must not stall the main loop).
static void
reply(controller_t *c, uint8_t seq, const uint8_t *payload, uint8_t n)
{
    uint8_t frame[LINK_MAX_LEN];
    uint8_t len = link_encode(seq, payload, n, frame);
    if (len && c->send && !c->send(c->send_ctx, frame, len)) c->replies_dropped++;
}

static void
reply_code(controller_t *c, uint8_t seq, uint8_t code)
{
    reply(c, seq, &code, 1);
}

static void
reply_error(controller_t *c, uint8_t seq, uint8_t err)
{
    uint8_t p[2] = {REPLY_ERROR, err};
    reply(c, seq, p, 2);
}

static void
reply_identity(controller_t *c, uint8_t seq)
{
    uint8_t p[10] = {REPLY_IDENTITY, 1, FW_MAJOR, FW_MINOR, c->mcu, CTRL_CHANNELS};
    put32(p + 6, c->build_id);
    reply(c, seq, p, 10);
}

static void
reply_status(controller_t *c, uint8_t seq)
{
    uint8_t p[29] = {REPLY_STATUS};
    put32(p + 1, c->parser.good);
    put32(p + 5, c->parser.bad);
    put32(p + 9, c->parser.resyncs);
    p[13] = (uint8_t)c->failsafes;
    p[14] = (uint8_t)(c->failsafes >> 8);
    p[15] = (uint8_t)c->watchdog_resets;
    p[16] = (uint8_t)(c->watchdog_resets >> 8);
    put32(p + 17, c->now_ms);
    p[21] = controller_flags(c);
    p[22] = (uint8_t)c->replies_dropped;
    p[23] = (uint8_t)(c->replies_dropped >> 8);
    p[24] = c->show_status;
    p[25] = c->show_cue;
    p[26] = (uint8_t)c->show_tick;
    p[27] = (uint8_t)(c->show_tick >> 8);
    p[28] = c->show_flags;
    reply(c, seq, p, 29);
}

/* ---------------------------------------------------------------- commands */

// 0, or ERR_ARGUMENTS for no count, a count of 0 or a count that does not match the length
static uint8_t
set_targets(controller_t *c, const uint8_t *a, uint8_t n)
{
    if (n < 1 || a[0] == 0 || n != 1 + 2 * a[0]) {
        c->parser.bad++;
        return ERR_ARGUMENTS;
    }
    uint8_t count = a[0];
    for (uint8_t i = 0; i < count; i++) {
        if (i >= CTRL_CHANNELS || !c->ch[i].configured) {
            c->parser.bad++; // counted, and the rest still set
            continue;
        }
        channel_t *ch = &c->ch[i];
        ch->target = clamp(u16(a + 1 + 2 * i), ch->min, ch->max);
    }
    c->relaxed = 0;
    c->failsafe_active = 0;
    return 0;
}

// A live channel keeps its present pulse and moves it into the new range at its (new) speed, as
// softly as any target: a narrowed range never jumps the servo. It keeps its pin too: a pin never
// changes channel until a reset (the board's edges toggle pins, and a pin handed over mid-frame
// could be left high).
uint8_t
controller_config(controller_t *c, uint8_t which, uint8_t pin, uint16_t min, uint16_t max,
                  uint16_t speed, uint16_t rest)
{
    if (which >= CTRL_CHANNELS || pin < CTRL_PIN_LO || pin > CTRL_PIN_HI) return ERR_CHANNEL;
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++)
        if (i != which && c->ch[i].configured && c->ch[i].pin == pin) return ERR_CHANNEL;
    if (c->ch[which].configured && c->ch[which].pin != pin) return ERR_CHANNEL;
    if (min < CTRL_MIN_US || min >= max || max > CTRL_MAX_US || rest < min || rest > max)
        return ERR_ARGUMENTS;
    channel_t *ch = &c->ch[which];
    ch->pin = pin;
    ch->min = (uint16_t)(2 * min);
    ch->max = (uint16_t)(2 * max);
    ch->rest = (uint16_t)(2 * rest);
    ch->speed = speed;
    ch->rem = 0;
    if (!ch->configured) ch->current = ch->rest;
    ch->target = clamp(ch->current, ch->min, ch->max);
    ch->configured = 1;
    return 0;
}

void
controller_release(controller_t *c)
{
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) c->ch[i].configured = 0;
}

void
controller_target(controller_t *c, uint8_t which, uint16_t half_us)
{
    if (which >= CTRL_CHANNELS || !c->ch[which].configured) return;
    channel_t *ch = &c->ch[which];
    ch->target = clamp(half_us, ch->min, ch->max);
}

// A live channel keeps its present pulse and moves it into the new range at its (new) speed, as
// softly as any target: a narrowed range never jumps the servo. It keeps its pin too: a pin never
// changes channel until a reset (the board's edges toggle pins, and a pin handed over mid-frame
// could be left high).
static uint8_t
configure(controller_t *c, const uint8_t *a, uint8_t n)
{
    if (n != 10) return ERR_ARGUMENTS;
    return controller_config(c, a[0], a[1], u16(a + 2), u16(a + 4), u16(a + 6), u16(a + 8));
}

static uint8_t
apply(controller_t *c, uint8_t cmd, const uint8_t *a, uint8_t n)
{
    switch (cmd) {
    case CMD_CONFIG:
        return configure(c, a, n);
    case CMD_HOLD:
        if (n) return ERR_ARGUMENTS;
        for (uint8_t i = 0; i < CTRL_CHANNELS; i++) c->ch[i].target = c->ch[i].current;
        return 0;
    case CMD_RELAX:
        if (n) return ERR_ARGUMENTS;
        c->relaxed = 1;
        return 0;
    case CMD_FAILSAFE:
        if (n != 3 || a[2] > FAILSAFE_RELAX) return ERR_ARGUMENTS;
        c->failsafe_timeout_ms = u16(a);
        c->failsafe_action = a[2];
        return 0;
    default: {
        uint8_t r = c->extra ? c->extra(c->extra_ctx, cmd, a, n) : CTRL_NOT_MINE;
        return r == CTRL_NOT_MINE ? ERR_UNKNOWN : r;
    }
    }
}

static uint16_t
crc_of(const uint8_t *data, uint8_t n)
{
    uint16_t crc = CRC16_INIT;
    for (uint8_t i = 0; i < n; i++) crc = crc16_update(crc, data[i]);
    return crc;
}

// Only the host's commands keep the failsafe off: good SET_TARGETS and the acknowledged commands
// that set something. Telemetry (IDENTIFY, STATUS), refused and empty frames do not, so a host
// whose targets stall while it goes on asking for the status still reaches the failsafe.
static void
on_frame(void *ctx, uint8_t seq, const uint8_t *payload, uint8_t len)
{
    controller_t *c = ctx;
    if (len == 0) return;
    uint8_t cmd = payload[0];
    const uint8_t *a = payload + 1;
    uint8_t n = (uint8_t)(len - 1);
    if (cmd == CMD_TARGETS) { // newest wins: applied at once, never acknowledged
        if (set_targets(c, a, n)) reply_error(c, seq, ERR_ARGUMENTS);
        else {
            c->last_good_ms = c->now_ms;
            c->host_seen = 1;
        }
        return;
    }
    if (cmd == CMD_IDENTIFY || cmd == CMD_STATUS) { // answered afresh every time; not remembered
        if (n) reply_error(c, seq, ERR_ARGUMENTS);
        else if (cmd == CMD_IDENTIFY) reply_identity(c, seq);
        else reply_status(c, seq);
        return;
    }
    uint16_t crc = crc_of(payload, len);
    if (seq == c->last_seq && crc == c->last_crc) { // a resend of what was applied: answer again,
        c->last_good_ms = c->now_ms;                 // do not apply twice
        c->host_seen = 1;
        reply_code(c, seq, REPLY_ACK);
        return;
    }
    uint8_t err = apply(c, cmd, a, n);
    if (err) {
        reply_error(c, seq, err);
        return;
    }
    c->last_seq = seq;
    c->last_crc = crc;
    c->last_good_ms = c->now_ms;
    c->host_seen = 1;
    reply_code(c, seq, REPLY_ACK);
}

/* ---------------------------------------------------------------- interface */

void
controller_init(controller_t *c, uint8_t mcu, uint32_t build_id, uint16_t watchdog_resets,
                ctrl_send_fn send, void *send_ctx)
{
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
        channel_t *ch = &c->ch[i];
        ch->configured = 0;
        ch->pin = 0;
        ch->min = ch->max = ch->rest = ch->speed = ch->target = ch->current = 0;
        ch->rem = 0;
    }
    link_init(&c->parser);
    c->relaxed = 0;
    c->failsafe_active = 0;
    c->failsafe_action = FAILSAFE_HOLD;
    c->failsafe_timeout_ms = 500;
    c->failsafes = 0;
    c->replies_dropped = 0;
    c->watchdog_resets = watchdog_resets;
    c->last_good_ms = c->now_ms = 0;
    c->last_seq = 0xFF;
    c->last_crc = 0;
    c->mcu = mcu;
    c->build_id = build_id;
    c->host_seen = c->standalone = 0;
    c->show_status = 1; // SHOW_NONE: no image until a board loads one
    c->show_cue = 0xFF; // SHOW_NO_CUE
    c->show_flags = 0;
    c->show_tick = 0;
    c->send = send;
    c->send_ctx = send_ctx;
    c->extra = 0;
    c->extra_ctx = 0;
}

void
controller_receive(controller_t *c, const uint8_t *data, uint16_t n, uint32_t now_ms)
{
    c->now_ms = now_ms;
    link_feed(&c->parser, data, n, on_frame, c);
}

void
controller_receive_byte(controller_t *c, uint8_t b)
{
    if (link_take(&c->parser, b)) link_process(&c->parser, on_frame, c);
}

static uint8_t
any_configured(const controller_t *c)
{
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++)
        if (c->ch[i].configured) return 1;
    return 0;
}

void
controller_frame(controller_t *c, uint32_t now_ms)
{
    c->now_ms = now_ms;
    // signed: a board may time a frame a little before the bytes it has just taken (the Linux
    // build frames at the boundary that passed): that is no time without frames
    int32_t quiet = (int32_t)(now_ms - c->last_good_ms);
    if (c->failsafe_timeout_ms && !c->failsafe_active && !c->standalone && any_configured(c)
        && quiet >= (int32_t)c->failsafe_timeout_ms) {
        c->failsafe_active = 1;
        c->failsafes++;
        for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
            channel_t *ch = &c->ch[i];
            if (c->failsafe_action == FAILSAFE_HOLD) ch->target = ch->current;
            else if (c->failsafe_action == FAILSAFE_REST) ch->target = ch->rest;
        }
        if (c->failsafe_action == FAILSAFE_RELAX) c->relaxed = 1;
    }
    if (c->relaxed) return; // no pulses: nothing moves until they resume, from where they were
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
        channel_t *ch = &c->ch[i];
        if (!ch->configured) continue;
        if (!ch->speed || ch->target == ch->current) {
            ch->current = ch->target;
            ch->rem = 0;
            continue;
        }
        // speed us/s over 20 ms is speed / 25 half-us: the whole half-us move now, the rest
        // carried to the next frame, so that the average is exactly the speed
        uint32_t budget = (uint32_t)ch->speed + ch->rem;
        uint16_t allowed = (uint16_t)(budget / 25);
        uint16_t d = ch->target > ch->current ? (uint16_t)(ch->target - ch->current)
                                              : (uint16_t)(ch->current - ch->target);
        if (d <= allowed) {
            ch->current = ch->target;
            ch->rem = 0;
        } else {
            ch->current = ch->target > ch->current ? (uint16_t)(ch->current + allowed)
                                                   : (uint16_t)(ch->current - allowed);
            ch->rem = (uint8_t)(budget - 25u * allowed);
        }
    }
}

uint16_t
controller_pulse(const controller_t *c, uint8_t ch)
{
    if (ch >= CTRL_CHANNELS || c->relaxed || !c->ch[ch].configured) return 0;
    return c->ch[ch].current;
}

uint8_t
controller_flags(const controller_t *c)
{
    return (uint8_t)((any_configured(c) ? FLAG_CONFIGURED : 0)
                     | (c->failsafe_active ? FLAG_FAILSAFE : 0) | (c->relaxed ? FLAG_RELAXED : 0));
}
