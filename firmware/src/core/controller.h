// The firmware's logic, apart from any board: commands, channel state, slew, failsafe.
#ifndef PENPUPPET_CONTROLLER_H
#define PENPUPPET_CONTROLLER_H

#include <stdint.h> // uint8_t, uint16_t, uint32_t

#include "link.h" // link_parser_t

#define CTRL_CHANNELS 12
#define CTRL_FRAME_MS 20
#define FW_MAJOR 0
#define FW_MINOR 1

enum { CMD_IDENTIFY = 1, CMD_CONFIG = 2, CMD_TARGETS = 3, CMD_HOLD = 4, CMD_RELAX = 5,
       CMD_STATUS = 6, CMD_FAILSAFE = 7 };
enum { REPLY_ACK = 0x80, REPLY_IDENTITY = 0x81, REPLY_STATUS = 0x86, REPLY_ERROR = 0x8F };
enum { ERR_UNKNOWN = 1, ERR_ARGUMENTS = 2, ERR_CHANNEL = 3 };
enum { FAILSAFE_HOLD = 0, FAILSAFE_REST = 1, FAILSAFE_RELAX = 2 };
enum { FLAG_CONFIGURED = 1, FLAG_FAILSAFE = 2, FLAG_RELAXED = 4 };

typedef struct {
    uint8_t configured;
    uint8_t pin;
    uint16_t min, max, rest; // half-microseconds
    uint16_t step;           // largest change per 20 ms frame, half-microseconds (0: no limit)
    uint16_t target, current;
} channel_t;

// Called with each reply frame to send.
typedef void (*ctrl_send_fn)(void *ctx, const uint8_t *frame, uint8_t len);

typedef struct {
    channel_t ch[CTRL_CHANNELS];
    link_parser_t parser;
    uint8_t relaxed;
    uint8_t failsafe_active, failsafe_action;
    uint16_t failsafe_timeout_ms;
    uint16_t failsafes, watchdog_resets;
    uint32_t last_good_ms, now_ms;
    uint8_t last_seq; // of the last acknowledged command, 0xFF: none yet
    uint8_t mcu;
    uint32_t build_id;
    ctrl_send_fn send;
    void *send_ctx;
} controller_t;

void controller_init(controller_t *c, uint8_t mcu, uint32_t build_id, uint16_t watchdog_resets,
                     ctrl_send_fn send, void *send_ctx);
// Received bytes, at time now_ms: frames are checked and their commands applied.
void controller_receive(controller_t *c, const uint8_t *data, uint16_t n, uint32_t now_ms);
// The same for one byte, at the time last given to controller_set_time: for a byte in the
// middle of a frame, a store and a CRC step.
void controller_receive_byte(controller_t *c, uint8_t b);
static inline void
controller_set_time(controller_t *c, uint32_t now_ms)
{
    c->now_ms = now_ms;
}
// Once a 20 ms frame, at a pulse boundary: the failsafe, then each channel's slew step.
void controller_frame(controller_t *c, uint32_t now_ms);
// The pulse channel ch gives this frame, in half-microseconds; 0 for none.
uint16_t controller_pulse(const controller_t *c, uint8_t ch);
uint8_t controller_flags(const controller_t *c);

#endif
