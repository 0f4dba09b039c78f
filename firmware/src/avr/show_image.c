// The show image in flash (show_image.h). show_image.inc is made by the Makefile from SHOW: the
// image's bytes as a C initialiser list, or nothing.
#include <avr/pgmspace.h> // PROGMEM, pgm_read_byte

#include "show_image.h" // the interface this file implements

static const uint8_t image[] PROGMEM = {
#include "show_image.inc"
    0, // never an empty array; not part of the image
};

uint8_t
show_image_read(uint16_t at)
{
    return pgm_read_byte(&image[at]);
}

uint16_t
show_image_size(void)
{
    return (uint16_t)(sizeof image - 1);
}
