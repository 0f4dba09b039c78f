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

static void
reply(controller_t *c, uint8_t seq, const uint8_t *payload, uint8_t n)
{
    uint8_t frame[LINK_MAX_LEN];
    uint8_t len = link_encode(seq, payload, n, frame);
    if (len && c->send) c->send(c->send_ctx, frame, len);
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
    uint8_t p[22] = {REPLY_STATUS};
    put32(p + 1, c->parser.good);
    put32(p + 5, c->parser.bad);
    put32(p + 9, c->parser.resyncs);
    p[13] = (uint8_t)c->failsafes;
    p[14] = (uint8_t)(c->failsafes >> 8);
    p[15] = (uint8_t)c->watchdog_resets;
    p[16] = (uint8_t)(c->watchdog_resets >> 8);
    put32(p + 17, c->now_ms);
    p[21] = controller_flags(c);
    reply(c, seq, p, 22);
}

/* ---------------------------------------------------------------- commands */

static void
set_targets(controller_t *c, const uint8_t *a, uint8_t n)
{
    if (n < 1 || n != 1 + 2 * a[0]) {
        c->parser.bad++;
        return;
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
}

static uint8_t
configure(controller_t *c, const uint8_t *a, uint8_t n)
{
    if (n != 10) return ERR_ARGUMENTS;
    if (a[0] >= CTRL_CHANNELS) return ERR_CHANNEL;
    uint16_t min = u16(a + 2), max = u16(a + 4), speed = u16(a + 6), rest = u16(a + 8);
    if (min >= max || rest < min || rest > max || max > 16000) return ERR_ARGUMENTS;
    channel_t *ch = &c->ch[a[0]];
    ch->pin = a[1];
    ch->min = (uint16_t)(2 * min);
    ch->max = (uint16_t)(2 * max);
    ch->rest = (uint16_t)(2 * rest);
    ch->step = (uint16_t)((speed + 24) / 25); // us/s -> half-us per 20 ms frame, rounded up
    if (!ch->configured) ch->current = ch->rest;
    ch->current = clamp(ch->current, ch->min, ch->max);
    ch->target = ch->current;
    ch->configured = 1;
    return 0;
}

static uint8_t
apply(controller_t *c, uint8_t cmd, const uint8_t *a, uint8_t n)
{
    switch (cmd) {
    case CMD_CONFIG:
        return configure(c, a, n);
    case CMD_HOLD:
        for (uint8_t i = 0; i < CTRL_CHANNELS; i++) c->ch[i].target = c->ch[i].current;
        return 0;
    case CMD_RELAX:
        c->relaxed = 1;
        return 0;
    case CMD_FAILSAFE:
        if (n != 3 || a[2] > FAILSAFE_RELAX) return ERR_ARGUMENTS;
        c->failsafe_timeout_ms = u16(a);
        c->failsafe_action = a[2];
        return 0;
    default:
        return ERR_UNKNOWN;
    }
}

static void
on_frame(void *ctx, uint8_t seq, const uint8_t *payload, uint8_t len)
{
    controller_t *c = ctx;
    c->last_good_ms = c->now_ms;
    if (len == 0) return;
    uint8_t cmd = payload[0];
    const uint8_t *a = payload + 1;
    uint8_t n = (uint8_t)(len - 1);
    if (cmd == CMD_TARGETS) { // newest wins: applied at once, never acknowledged
        set_targets(c, a, n);
        return;
    }
    if (cmd == CMD_IDENTIFY) {
        reply_identity(c, seq);
        return;
    }
    if (cmd == CMD_STATUS) {
        reply_status(c, seq);
        return;
    }
    if (seq == c->last_seq) { // a resend of what was applied: answer, do not apply twice
        reply_code(c, seq, REPLY_ACK);
        return;
    }
    uint8_t err = apply(c, cmd, a, n);
    if (err) {
        reply_error(c, seq, err);
        return;
    }
    c->last_seq = seq;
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
        ch->min = ch->max = ch->rest = ch->step = ch->target = ch->current = 0;
    }
    link_init(&c->parser);
    c->relaxed = 0;
    c->failsafe_active = 0;
    c->failsafe_action = FAILSAFE_HOLD;
    c->failsafe_timeout_ms = 500;
    c->failsafes = 0;
    c->watchdog_resets = watchdog_resets;
    c->last_good_ms = c->now_ms = 0;
    c->last_seq = 0xFF;
    c->mcu = mcu;
    c->build_id = build_id;
    c->send = send;
    c->send_ctx = send_ctx;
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
    if (c->failsafe_timeout_ms && !c->failsafe_active && any_configured(c)
        && now_ms - c->last_good_ms >= c->failsafe_timeout_ms) {
        c->failsafe_active = 1;
        c->failsafes++;
        for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
            channel_t *ch = &c->ch[i];
            if (c->failsafe_action == FAILSAFE_HOLD) ch->target = ch->current;
            else if (c->failsafe_action == FAILSAFE_REST) ch->target = ch->rest;
        }
        if (c->failsafe_action == FAILSAFE_RELAX) c->relaxed = 1;
    }
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
        channel_t *ch = &c->ch[i];
        if (!ch->configured) continue;
        int32_t d = (int32_t)ch->target - (int32_t)ch->current;
        if (ch->step && d > ch->step) d = ch->step;
        if (ch->step && d < -(int32_t)ch->step) d = -(int32_t)ch->step;
        ch->current = (uint16_t)((int32_t)ch->current + d);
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
