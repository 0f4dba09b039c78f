// libFuzzer target: any bytes into the firmware's receive path (framing, commands, channel state,
// replies), then a frame step, with AddressSanitizer and UBSan watching for anything out of
// bounds or undefined. Every pulse must stay inside its channel's configured range.
#include <stddef.h> // size_t
#include <stdint.h> // uint8_t
#include <stdlib.h> // abort

#include "../src/core/controller.h" // controller_t and its interface

static uint8_t
discard(void *ctx, const uint8_t *frame, uint8_t len)
{
    (void)ctx, (void)frame, (void)len;
    return 1;
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    controller_t c;
    controller_init(&c, 2, 0, 0, discard, NULL);
    uint32_t now = 0;
    while (size) {
        uint16_t n = (uint16_t)(size > 37 ? 37 : size); // in pieces, as a UART delivers them
        controller_receive(&c, data, n, now);
        controller_frame(&c, now);
        for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
            uint16_t pulse = controller_pulse(&c, i);
            const channel_t *ch = &c.ch[i];
            if (pulse && (pulse < ch->min || pulse > ch->max)) abort();
        }
        data += n;
        size -= n;
        now += 20;
    }
    return 0;
}
