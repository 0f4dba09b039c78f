// Link framing (PROTOCOL.md): len, seq, payload, CRC-16 high byte first, 0x7E
#ifndef PENPUPPET_LINK_H
#define PENPUPPET_LINK_H

#include <stdint.h> // uint8_t, uint16_t, uint32_t

#include "crc16.h" // crc16_update

#define LINK_SYNC 0x7E
#define LINK_MIN_LEN 5
#define LINK_MAX_LEN 64
#define LINK_MAX_PAYLOAD (LINK_MAX_LEN - LINK_MIN_LEN)

typedef void (*link_frame_fn)(void *ctx, uint8_t seq, const uint8_t *payload, uint8_t len);

typedef struct {
    uint8_t buf[LINK_MAX_LEN];
    uint8_t len;       // bytes collected
    uint8_t skipping;  // dropping bytes up to the next sync after a bad frame
    uint8_t crc_len;   // how many of buf's first bytes crc covers (0 after a shift)
    uint16_t crc;      // the CRC kept as a frame's bytes arrive, so its check is short
    uint32_t good, bad, resyncs;
} link_parser_t;

void link_init(link_parser_t *p);
// Takes one received byte into the frame buffer; returns 1 when link_process must look at the
// buffer (a frame is complete, or its first byte is no length). Inline: for a byte in the
// middle of a frame this is all the work, a store and a CRC step.
static inline uint8_t
link_take(link_parser_t *p, uint8_t b)
{
    if (p->skipping) {
        if (b == LINK_SYNC) p->skipping = 0;
        return 0;
    }
    uint8_t at = p->len; // link_process leaves fewer than LINK_MAX_LEN bytes: this fits
    p->buf[at] = b;
    p->len = (uint8_t)(at + 1);
    if (at == 0) { // a frame's length, or not
        if (b < LINK_MIN_LEN || b > LINK_MAX_LEN) return 1; // a stray sync, or a resync
        p->crc = crc16_update(CRC16_INIT, b);
        p->crc_len = 1;
        return 0;
    }
    uint8_t n = p->buf[0];
    if (at < n - 3 && p->crc_len == at) { // a byte the CRC covers
        p->crc = crc16_update(p->crc, b);
        p->crc_len = (uint8_t)(at + 1);
    }
    return p->len >= n;
}
// Checks the buffer: calls on_frame for each good frame in it, drops what is bad.
void link_process(link_parser_t *p, link_frame_fn on_frame, void *ctx);
// Feeds received bytes; calls on_frame for each good frame. Never blocks, never overruns.
void link_feed(link_parser_t *p, const uint8_t *data, uint16_t n, link_frame_fn on_frame, void *ctx);
// Writes a whole frame into out (LINK_MAX_LEN bytes); returns its length, 0 if too long.
uint8_t link_encode(uint8_t seq, const uint8_t *payload, uint8_t n, uint8_t *out);

#endif
