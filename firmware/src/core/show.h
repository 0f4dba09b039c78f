// Standalone playback (SHOWIMAGE.md): a show image checked rule by rule, then played into the
// controller's channel targets a frame at a time, so that the same slew, failsafe and pulse
// code moves the servos as for a host's SET_TARGETS. Cues start at power-up or from trigger
// pins (debounced here: the board only reads the pins), and a host that sends commands takes
// the channels over until it has been quiet for the failsafe's timeout.
#ifndef PENPUPPET_SHOW_H
#define PENPUPPET_SHOW_H

#include <stdint.h> // uint8_t, uint16_t, uint32_t

#include "controller.h" // controller_t, CTRL_CHANNELS

#define SHOW_VERSION 1
#define SHOW_TICK_MS 20
#define SHOW_MAX_CUES 16
#define SHOW_NO_CUE 0xFF
#define SHOW_TRIGGER_PINS 20 // pins 2..19 may start a cue (14..19 are A0..A5)

// What the image is: STATUS reports it (SHOWIMAGE.md, "What a player does")
enum {
    SHOW_OK = 0,       // an image, playable
    SHOW_NONE = 1,     // no image at all
    SHOW_MAGIC = 2,    // not a show image
    SHOW_VERSION_ = 3, // a version this firmware does not read
    SHOW_HEADER = 4,   // the header: too short, a count, the tick or the length field
    SHOW_CRC = 5,      // the CRC does not match the bytes
    SHOW_CHANNELS = 6, // the channel table breaks a rule
    SHOW_STREAM = 7,   // a key stream breaks a rule
    SHOW_CUES = 8,     // the cue table breaks a rule
};

// Reads byte `at` of the image: from flash, EEPROM or RAM, as the board keeps it
typedef uint8_t (*show_read_fn)(uint16_t at);

// The EEPROM an image may be uploaded into (SHOWIMAGE.md, "Upload"): reads at once, writes
// queued (an EEPROM byte takes 3.4 ms on the chip: the main loop never waits for it).
typedef struct {
    show_read_fn read;
    uint8_t (*write)(uint16_t at, uint8_t b); // queue one byte's write; 0 if the queue is full
    uint8_t (*busy)(void);                     // writes still queued or going in
    uint16_t size;                             // its bytes (1024 on the ATmega328P)
} show_store_t;

typedef struct {
    uint16_t at, end; // the next key's first byte, and the stream's end
    uint16_t a, b;    // the segment being played: from tick a to tick b
    uint16_t va, vb;  // and its pulses there (half-microseconds)
} show_cursor_t;

typedef struct {
    show_read_fn read;
    uint16_t size;
    controller_t *c;            // the controller it plays into
    const show_store_t *store;  // the EEPROM, or 0 for none
    show_read_fn flash;         // the image linked into flash, and its size (0: none)
    uint16_t flash_size;
    uint8_t from_store;         // the image playing is the EEPROM's
    uint8_t status;   // SHOW_OK or the rule broken
    uint8_t channels; // entries in the channel table
    uint8_t cues;
    uint16_t duration;
    uint8_t ch[CTRL_CHANNELS]; // each entry's channel number
    show_cursor_t cursor[CTRL_CHANNELS];
    uint8_t cue;       // the cue playing, SHOW_NO_CUE for none
    uint8_t held;      // it ended (no loop, no idle cue): its last pulses are held
    uint8_t paused;    // a host has the channels
    uint16_t tick;     // where the cue is, in ticks of the show
    uint32_t triggers; // the pins that start a cue
    uint32_t low;      // the pins read low at the last frame
    uint32_t stable;   // the pins read low at two frames in a row (debounced)
} show_player_t;

// Checks the image and, if it is good, configures its channels in the controller (as
// CONFIG_CHANNEL would) and starts its power-up cue. Returns the status.
uint8_t show_load(show_player_t *p, controller_t *c, show_read_fn read, uint16_t size);
// At boot: the EEPROM's image if it holds one (its first bytes the magic), else the flash's;
// and the upload commands (IMAGE_WRITE, IMAGE_COMMIT, IMAGE_CLEAR) given to the controller.
uint8_t show_boot(show_player_t *p, controller_t *c, const show_store_t *store, show_read_fn flash,
                  uint16_t flash_size);
// Starts cue i from its first tick (SHOW_NO_CUE stops playing).
void show_start(show_player_t *p, uint8_t cue);
// Once a 20 ms frame, before controller_frame: the trigger pins (bit n set: pin n reads low),
// then the cue's targets for this frame, unless a host has the channels.
void show_frame(show_player_t *p, controller_t *c, uint32_t pins_low);
// Every channel's cursor to `tick` of the show, walked from its stream's start (a cue's start).
void show_seek(show_player_t *p, uint16_t tick);
// The cue's pulse for entry e at the tick it is at (for tests and STATUS).
uint16_t show_pulse(const show_player_t *p, uint8_t e);
// 1 when a host has sent a command within the failsafe's timeout (it has the channels)
uint8_t show_host_present(const controller_t *c);

#endif
