// The link's frame parser and encoder. A bad frame (impossible length, bad CRC, no sync at its
// end) costs the bytes up to the first 0x7E in it, or up to the next one to arrive; the bytes
// after that sync are examined again, so a frame that starts after a sync is always found.
// One loop over the frame buffer, shifting in place: no recursion, no second buffer. A byte in
// the middle of a frame costs a store and a CRC step (the frame's CRC is kept as it arrives);
// only a frame's first and last bytes reach the full check.
#include "link.h"  // link_parser_t, LINK_*
#include "crc16.h" // crc16_update

#include <string.h> // memmove

void
link_init(link_parser_t *p)
{
    p->len = 0;
    p->skipping = 0;
    p->crc_len = 0;
    p->good = p->bad = p->resyncs = 0;
}

static uint16_t
crc_of(const uint8_t *data, uint8_t n)
{
    uint16_t crc = CRC16_INIT;
    for (uint8_t i = 0; i < n; i++) crc = crc16_update(crc, data[i]);
    return crc;
}

static void
drop(link_parser_t *p, uint8_t n)
{
    memmove(p->buf, p->buf + n, (size_t)(p->len - n));
    p->len = (uint8_t)(p->len - n);
    p->crc_len = 0; // the bytes moved: their CRC is recomputed at the check
}

/* A bad frame starts at buf[0]: drop through the first sync held, or wait for one. */
static void
resync(link_parser_t *p)
{
    p->bad++;
    p->resyncs++;
    uint8_t at = 0;
    while (at < p->len && p->buf[at] != LINK_SYNC) at++;
    if (at == p->len) {
        p->len = 0;
        p->skipping = 1;
    } else {
        drop(p, (uint8_t)(at + 1));
    }
}

void
link_process(link_parser_t *p, link_frame_fn on_frame, void *ctx)
{
    while (p->len > 0) {
        if (p->buf[0] == LINK_SYNC) { // stray syncs between frames
            drop(p, 1);
            continue;
        }
        uint8_t n = p->buf[0];
        if (n < LINK_MIN_LEN || n > LINK_MAX_LEN) {
            resync(p);
            continue;
        }
        if (p->len < n) return;
        uint16_t sent = (uint16_t)((p->buf[n - 3] << 8) | p->buf[n - 2]);
        if (p->buf[n - 1] != LINK_SYNC || (p->buf[1] & 0xF0) != 0x10
            || (p->crc_len == n - 3 ? p->crc : crc_of(p->buf, (uint8_t)(n - 3))) != sent) {
            resync(p);
            continue;
        }
        p->good++;
        on_frame(ctx, p->buf[1] & 0x0F, p->buf + 2, (uint8_t)(n - LINK_MIN_LEN));
        drop(p, n);
    }
}

void
link_feed(link_parser_t *p, const uint8_t *data, uint16_t n, link_frame_fn on_frame, void *ctx)
{
    for (uint16_t i = 0; i < n; i++)
        if (link_take(p, data[i])) link_process(p, on_frame, ctx);
}

uint8_t
link_encode(uint8_t seq, const uint8_t *payload, uint8_t n, uint8_t *out)
{
    if (n > LINK_MAX_PAYLOAD) return 0;
    uint8_t len = (uint8_t)(n + LINK_MIN_LEN);
    out[0] = len;
    out[1] = (uint8_t)(0x10 | (seq & 0x0F));
    for (uint8_t i = 0; i < n; i++) out[2 + i] = payload[i];
    uint16_t crc = crc_of(out, (uint8_t)(n + 2));
    out[n + 2] = (uint8_t)(crc >> 8);
    out[n + 3] = (uint8_t)(crc & 0xFF);
    out[n + 4] = LINK_SYNC;
    return len;
}
