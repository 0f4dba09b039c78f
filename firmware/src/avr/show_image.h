// The show image linked into flash (SHOWIMAGE.md): `make avr SHOW=FILE` puts FILE's bytes in;
// without SHOW the image is empty and the firmware plays nothing on its own.
#ifndef PENPUPPET_AVR_SHOW_IMAGE_H
#define PENPUPPET_AVR_SHOW_IMAGE_H

#include <stdint.h> // uint8_t, uint16_t

uint8_t show_image_read(uint16_t at); // byte `at` of the image, from flash
uint16_t show_image_size(void);       // its bytes (0: none)

#endif
