// The firmware's logic, apart from any board: commands, channel state, slew, failsafe.
#ifndef PENPUPPET_CONTROLLER_H
#define PENPUPPET_CONTROLLER_H

#include <stdint.h> // uint8_t, uint16_t, uint32_t

#include "link.h" // link_parser_t

#define CTRL_CHANNELS 12
#define CTRL_FRAME_MS 20
#define CTRL_MIN_US 100  // the narrowest min_us CONFIG_CHANNEL accepts
#define CTRL_MAX_US 3000 // the widest max_us: six of them and their gaps fit a 20 ms frame
#define CTRL_PIN_LO 2    // pins 0 and 1 are the UART
#define CTRL_PIN_HI 13
#define FW_MAJOR 0
#define FW_MINOR 3

enum { CMD_IDENTIFY = 1, CMD_CONFIG = 2, CMD_TARGETS = 3, CMD_HOLD = 4, CMD_RELAX = 5,
       CMD_STATUS = 6, CMD_FAILSAFE = 7 };
enum { REPLY_ACK = 0x80, REPLY_IDENTITY = 0x81, REPLY_STATUS = 0x86, REPLY_ERROR = 0x8F };
enum { ERR_UNKNOWN = 1, ERR_ARGUMENTS = 2, ERR_CHANNEL = 3, ERR_BUSY = 4, ERR_IMAGE = 5 };
enum { CMD_IMAGE_WRITE = 8, CMD_IMAGE_COMMIT = 9, CMD_IMAGE_CLEAR = 10 };
#define CTRL_NOT_MINE 0xFF // what an extra command handler returns for a command it does not know
enum { FAILSAFE_HOLD = 0, FAILSAFE_REST = 1, FAILSAFE_RELAX = 2 };
enum { FLAG_CONFIGURED = 1, FLAG_FAILSAFE = 2, FLAG_RELAXED = 4 };

typedef struct {
    uint8_t configured;
    uint8_t pin;
    uint16_t min, max, rest; // half-microseconds
    uint16_t speed;          // us per second (0: no limit)
    uint8_t rem;             // the slew's carried remainder, in 1/25 half-microseconds
    uint16_t target, current;
} channel_t;

// Commands a board adds (standalone playback's image upload, show.c): 0 applied (ACK), an ERR_*
// code, or CTRL_NOT_MINE for a command it does not know (ERR_UNKNOWN).
typedef uint8_t (*ctrl_extra_fn)(void *ctx, uint8_t cmd, const uint8_t *args, uint8_t n);

// Called with each reply frame to send; returns 1 if the whole frame was queued, 0 if it was
// dropped (no room): it must never wait.
typedef uint8_t (*ctrl_send_fn)(void *ctx, const uint8_t *frame, uint8_t len);

typedef struct {
    channel_t ch[CTRL_CHANNELS];
    link_parser_t parser;
    uint8_t relaxed;
    uint8_t failsafe_active, failsafe_action;
    uint16_t failsafe_timeout_ms;
    uint16_t failsafes, watchdog_resets;
    uint16_t replies_dropped; // replies that did not fit the transmit queue
    uint32_t last_good_ms, now_ms;
    uint8_t last_seq;  // of the last acknowledged command, 0xFF: none yet
    uint16_t last_crc; // and the CRC of its payload: a resend is the same seq and payload
    uint8_t mcu;
    uint32_t build_id;
    uint8_t host_seen;  // a host's command came (show.c: it has the channels while present)
    uint8_t standalone; // the show drives the channels this frame: no failsafe
    uint8_t show_status, show_cue, show_flags; // standalone playback, for STATUS (show.h)
    uint16_t show_tick;
    ctrl_send_fn send;
    void *send_ctx;
    ctrl_extra_fn extra; // none: 0 (controller_init leaves it so)
    void *extra_ctx;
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
// Once a 20 ms frame, at a pulse boundary: the failsafe, then each channel's slew step (none
// while relaxed: a channel resumes from the pulse it gave last). The board calls it once for
// each frame whose widths reach the pins, so that no step is ever skipped on the pins.
void controller_frame(controller_t *c, uint32_t now_ms);
// The pulse channel ch gives this frame, in half-microseconds; 0 for none.
uint16_t controller_pulse(const controller_t *c, uint8_t ch);
uint8_t controller_flags(const controller_t *c);
// A channel configured as CONFIG_CHANNEL does it (0, or ERR_CHANNEL / ERR_ARGUMENTS); values in
// microseconds. For the show a board plays on its own.
uint8_t controller_config(controller_t *c, uint8_t ch, uint8_t pin, uint16_t min_us,
                          uint16_t max_us, uint16_t speed, uint16_t rest_us);
// Every channel unconfigured (no pulses; a pin may go to another channel after): a new show
// image replacing the one that configured them.
void controller_release(controller_t *c);
// A configured channel's target (half-microseconds), clamped into its range, as SET_TARGETS
// sets it; nothing for a channel not configured.
void controller_target(controller_t *c, uint8_t ch, uint16_t half_us);

#endif
