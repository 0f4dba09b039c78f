// Link framing (PROTOCOL.md): len, seq, payload, CRC-16 high byte first, 0x7E
#ifndef PENPUPPET_LINK_H
#define PENPUPPET_LINK_H

#include <stdint.h> // uint8_t, uint16_t, uint32_t

#define LINK_SYNC 0x7E
#define LINK_MIN_LEN 5
#define LINK_MAX_LEN 64
#define LINK_MAX_PAYLOAD (LINK_MAX_LEN - LINK_MIN_LEN)

typedef void (*link_frame_fn)(void *ctx, uint8_t seq, const uint8_t *payload, uint8_t len);

typedef struct {
    uint8_t buf[LINK_MAX_LEN];
    uint8_t len;       // bytes collected
    uint8_t skipping;  // dropping bytes up to the next sync after a bad frame
    uint32_t good, bad, resyncs;
} link_parser_t;

void link_init(link_parser_t *p);
// Feeds received bytes; calls on_frame for each good frame. Never blocks, never overruns.
void link_feed(link_parser_t *p, const uint8_t *data, uint16_t n, link_frame_fn on_frame, void *ctx);
// Writes a whole frame into out (LINK_MAX_LEN bytes); returns its length, 0 if too long.
uint8_t link_encode(uint8_t seq, const uint8_t *payload, uint8_t n, uint8_t *out);

#endif
