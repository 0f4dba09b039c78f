// The ATmega328P board (16 MHz) around the portable core: the UART (uart.c) feeds the received
// bytes to the controller and sends its replies, the servo banks (servo.c) pulse the widths it
// gives each frame, and the watchdog (watchdog.c) resets a hung main loop. A show image in
// flash (show_image.c) or uploaded into the EEPROM (eeprom.c) plays on its own, its cues started at power-up or by trigger pins
// (pins.c). The main loop does the rest: it never waits, and the interrupts stay short.
#include <avr/interrupt.h> // sei

#include "../core/controller.h" // controller_t and its interface
#include "../core/show.h"       // show_player_t, show_load, show_frame
#include "eeprom.h"             // eeprom_store, eeprom_poll
#include "pins.h"               // pins_pull_up, pins_low
#include "servo.h"              // servo_init, servo_frame_tick, servo_update, servo_millis
#include "show_image.h"         // show_image_read, show_image_size
#include "uart.h"               // uart_init, uart_send, uart_rx_ready, uart_rx_take
#include "watchdog.h"           // watchdog_boot, watchdog_start, watchdog_kick

static controller_t c;
static show_player_t show;

int
main(void)
{
    uint16_t resets = watchdog_boot();
    uart_init();
    servo_init();
    controller_init(&c, 1, 0x61767231u /* "avr1" */, resets, uart_send, 0);
    show_boot(&show, &c, &eeprom_store, show_image_read, show_image_size());
    pins_pull_up(show.triggers);
    watchdog_start();
    sei();
    for (;;) {
        watchdog_kick();
        eeprom_poll();
        if (uart_rx_ready()) {
            controller_set_time(&c, servo_millis());
            do controller_receive_byte(&c, uart_rx_take());
            while (uart_rx_ready());
        }
        // once both banks have taken the last widths: each slew step reaches the pins, never
        // two in one frame (a late main loop repeats a frame's widths instead)
        if (servo_frame_tick && servo_widths_taken()) {
            servo_frame_tick = 0;
            uint32_t now = servo_millis();
            controller_set_time(&c, now);
            show_frame(&show, &c, pins_low(show.triggers));
            controller_frame(&c, now);
            servo_update(&c);
        }
    }
}
