// Reads bytes on stdin into a controller with all 12 channels configured (500..2500 us, no speed
// limit) and prints the 12 targets after every SET_TARGETS it applies: the C half of the noisy-
// link tests, which check that only targets the host really sent are ever applied.
#include <stdio.h> // getchar, printf

#include "../src/core/controller.h" // controller_t and its interface

static uint8_t
discard(void *ctx, const uint8_t *frame, uint8_t len)
{
    (void)ctx, (void)frame, (void)len;
    return 1;
}

int
main(void)
{
    controller_t c;
    controller_init(&c, 2, 0, 0, discard, NULL);
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) {
        uint8_t cfg[11] = {CMD_CONFIG, i, (uint8_t)(i + 2), 0xF4, 0x01, 0xC4, 0x09, 0, 0, 0xDC, 0x05};
        uint8_t f[LINK_MAX_LEN];
        uint8_t len = link_encode(i, cfg, 11, f);
        controller_receive(&c, f, len, 0);
    }
    uint32_t good = c.parser.good;
    uint16_t before[CTRL_CHANNELS];
    int ch;
    for (uint8_t i = 0; i < CTRL_CHANNELS; i++) before[i] = c.ch[i].target;
    while ((ch = getchar()) != EOF) {
        uint8_t b = (uint8_t)ch;
        controller_receive(&c, &b, 1, 0);
        if (c.parser.good != good) { // a frame came through: print what it left
            good = c.parser.good;
            int changed = 0;
            for (uint8_t i = 0; i < CTRL_CHANNELS; i++) changed |= c.ch[i].target != before[i];
            for (uint8_t i = 0; i < CTRL_CHANNELS; i++) before[i] = c.ch[i].target;
            (void)changed;
            for (uint8_t i = 0; i < CTRL_CHANNELS; i++) printf("%u%c", c.ch[i].target, i == 11 ? '\n' : ' ');
        }
    }
    printf("good %u bad %u resyncs %u\n", (unsigned)c.parser.good, (unsigned)c.parser.bad,
           (unsigned)c.parser.resyncs);
    return 0;
}
