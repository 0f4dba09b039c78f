# The firmware's portable core, built for this machine and tested against vectors.txt.
#   make test     build and run the host tests
#   make host     the whole firmware as a Linux process behind a pty (build/penpuppet-fw-host)
#   make host-asan  the same under AddressSanitizer and UBSan (build/penpuppet-fw-host-asan)
#   make fuzz     run the libFuzzer target (clang, ASan, UBSan) from fuzz/corpus for FUZZ_SECONDS
#   make avr      the firmware for the ATmega328P (build/penpuppet.elf, .hex), with avr-size
#   make simavr   the simavr harness (build/simavr-link) that runs that ELF behind a pty
#   make clean

CC ?= gcc
CFLAGS = -std=c11 -O2 -Wall -Wextra -Werror
CORE = src/core/link.c src/core/controller.c src/core/show.c
BUILD = build

test: $(BUILD)/test_core $(BUILD)/test_show $(BUILD)/parse_stream $(BUILD)/apply_stream \
	$(BUILD)/image_status
	$(BUILD)/test_core vectors.txt
	$(BUILD)/test_show showimage-vectors.txt

$(BUILD)/image_status: test/image_status.c $(CORE) src/core/*.h | $(BUILD)
	$(CC) $(CFLAGS) -o $@ test/image_status.c $(CORE)

$(BUILD)/test_show: test/test_show.c test/check.h $(CORE) src/core/*.h | $(BUILD)
	$(CC) $(CFLAGS) -o $@ test/test_show.c $(CORE)

$(BUILD)/test_core: test/test_core.c test/check.h $(CORE) src/core/*.h | $(BUILD)
	$(CC) $(CFLAGS) -o $@ test/test_core.c $(CORE)

$(BUILD)/parse_stream: test/parse_stream.c src/core/link.c src/core/*.h | $(BUILD)
	$(CC) $(CFLAGS) -o $@ test/parse_stream.c src/core/link.c

$(BUILD)/apply_stream: test/apply_stream.c $(CORE) src/core/*.h | $(BUILD)
	$(CC) $(CFLAGS) -o $@ test/apply_stream.c $(CORE)

FUZZ_SECONDS ?= 10
fuzz: $(BUILD)/fuzz_link
	mkdir -p $(BUILD)/fuzz-corpus
	$(BUILD)/fuzz_link -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 $(BUILD)/fuzz-corpus fuzz/corpus

$(BUILD)/fuzz_link: fuzz/fuzz_link.c $(CORE) src/core/*.h | $(BUILD)
	clang -std=c11 -g -O1 -Wall -Wextra -Werror -fsanitize=fuzzer,address,undefined \
		-fno-sanitize-recover=all -o $@ fuzz/fuzz_link.c $(CORE)

AVR_CFLAGS = -mmcu=atmega328p -DF_CPU=16000000UL -Os -std=gnu11 -Wall -Wextra -Werror \
	-ffunction-sections -fdata-sections -Wl,--gc-sections
avr: $(BUILD)/penpuppet.hex

AVR = src/avr/main.c src/avr/uart.c src/avr/servo.c src/avr/watchdog.c src/avr/pins.c \
	src/avr/show_image.c src/avr/eeprom.c
$(BUILD)/penpuppet.elf: $(AVR) $(CORE) src/avr/*.h src/core/*.h $(BUILD)/show_image.inc | $(BUILD)
	avr-gcc $(AVR_CFLAGS) -I$(BUILD) -o $@ $(AVR) $(CORE)
	avr-size -C --mcu=atmega328p $@

# SHOW=FILE: the show image linked into flash (penpuppet flash --show makes FILE); none without.
# Remade each time, replaced only when it changed, so that the ELF follows SHOW.
SHOW ?=
$(BUILD)/show_image.inc: FORCE | $(BUILD)
	@if [ -n "$(SHOW)" ]; then od -An -v -tx1 "$(SHOW)" | sed -e 's/\([0-9a-f][0-9a-f]\)/0x\1,/g'; \
	fi > $@.new && { cmp -s $@.new $@ && rm $@.new || mv $@.new $@; }

$(BUILD)/penpuppet.hex: $(BUILD)/penpuppet.elf
	avr-objcopy -O ihex -R .eeprom $< $@

simavr: $(BUILD)/simavr-link $(BUILD)/penpuppet.elf

$(BUILD)/simavr-link: sim/simavr_link.c | $(BUILD)
	$(CC) -O2 -Wall -Wextra -Werror -o $@ sim/simavr_link.c \
		$$(pkg-config --cflags simavr) -lsimavr -lelf -lutil

host: $(BUILD)/penpuppet-fw-host

$(BUILD)/penpuppet-fw-host: src/linux/main.c $(CORE) src/core/*.h | $(BUILD)
	$(CC) $(CFLAGS) -o $@ src/linux/main.c $(CORE)

host-asan: $(BUILD)/penpuppet-fw-host-asan

$(BUILD)/penpuppet-fw-host-asan: src/linux/main.c $(CORE) src/core/*.h | $(BUILD)
	$(CC) -std=c11 -g -O1 -Wall -Wextra -Werror -fsanitize=address,undefined \
		-fno-sanitize-recover=all -fno-omit-frame-pointer -o $@ src/linux/main.c $(CORE)

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)

FORCE:

.PHONY: test host host-asan fuzz avr simavr clean FORCE
