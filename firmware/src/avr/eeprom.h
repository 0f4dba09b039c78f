// The EEPROM (1 KB) as the store a show image is uploaded into: reads at once, writes queued
// and made one byte at a time from the main loop (3.4 ms each), so that nothing waits on them.
#ifndef PENPUPPET_AVR_EEPROM_H
#define PENPUPPET_AVR_EEPROM_H

#include "../core/show.h" // show_store_t

extern const show_store_t eeprom_store;

// From the main loop: the next queued byte into the EEPROM, once the last one has gone in.
void eeprom_poll(void);

#endif
