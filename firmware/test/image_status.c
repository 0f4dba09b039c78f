// For the Python tests: the C reader's verdict on a show image read from standard input, and
// each channel's pulse at the ticks given as arguments, so that the two readers can be held
// to each other on any bytes. Prints "status N" then, for a good image, "pulses T P0 P1 ...".
#include <stdio.h>  // fread, printf
#include <stdlib.h> // strtoul

#include "../src/core/controller.h" // controller_t, controller_init
#include "../src/core/show.h"       // show_player_t, show_load, show_seek, show_pulse

static uint8_t image[65536];

static uint8_t
read_ram(uint16_t at)
{
    return image[at];
}

static uint8_t
ignore(void *ctx, const uint8_t *frame, uint8_t len)
{
    (void)ctx;
    (void)frame;
    (void)len;
    return 1;
}

int
main(int argc, char **argv)
{
    size_t n = fread(image, 1, sizeof image - 1, stdin);
    controller_t c;
    controller_init(&c, 2, 0, 0, ignore, NULL);
    show_player_t p;
    uint8_t status = show_load(&p, &c, read_ram, (uint16_t)n);
    printf("status %u\n", status);
    if (status != SHOW_OK) return 0;
    for (int i = 1; i < argc; i++) {
        uint16_t tick = (uint16_t)strtoul(argv[i], NULL, 10);
        show_seek(&p, tick);
        printf("pulses %u", tick);
        for (uint8_t e = 0; e < p.channels; e++) printf(" %u", show_pulse(&p, e));
        printf("\n");
    }
    return 0;
}
