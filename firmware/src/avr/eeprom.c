// The EEPROM store (eeprom.h): one run of bytes queued (an IMAGE_WRITE's), written one at a time
// as the EEPROM is ready.
#include <avr/eeprom.h> // eeprom_read_byte, eeprom_write_byte, eeprom_is_ready
#include <avr/io.h>     // E2END

#include "eeprom.h" // the interface this file implements

#define QUEUE 56 // an IMAGE_WRITE's bytes at most: the queue is empty before each one

static uint16_t base; // where the next queued byte goes
static uint8_t queued[QUEUE];
static uint8_t head, count;

static uint8_t
read(uint16_t at)
{
    return at <= E2END ? eeprom_read_byte((const uint8_t *)at) : 0xFF;
}

static uint8_t
write(uint16_t at, uint8_t b)
{
    if (count == 0) {
        base = at;
        head = 0;
    } else if (count == QUEUE || at != base + count || head) {
        return 0; // one run at a time, in order
    }
    queued[count++] = b;
    return 1;
}

static uint8_t
busy(void)
{
    return count > 0 || !eeprom_is_ready();
}

void
eeprom_poll(void)
{
    if (!count || !eeprom_is_ready()) return;
    eeprom_write_byte((uint8_t *)(base + head), queued[head]); // starts it, does not wait
    if (++head == count) head = count = 0;
}

const show_store_t eeprom_store = {read, write, busy, E2END + 1};
