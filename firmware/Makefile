# The firmware's portable core, built for this machine and tested against vectors.txt.
#   make test     build and run the host tests
#   make clean
# (The AVR build, the host build of the whole firmware and the simavr harness come next.)

CC ?= gcc
CFLAGS = -std=c11 -O2 -Wall -Wextra -Werror
CORE = src/core/crc16.c src/core/link.c src/core/controller.c
BUILD = build

test: $(BUILD)/test_core $(BUILD)/parse_stream
	$(BUILD)/test_core vectors.txt

$(BUILD)/test_core: test/test_core.c $(CORE) src/core/*.h | $(BUILD)
	$(CC) $(CFLAGS) -o $@ test/test_core.c $(CORE)

$(BUILD)/parse_stream: test/parse_stream.c src/core/link.c src/core/crc16.c src/core/*.h | $(BUILD)
	$(CC) $(CFLAGS) -o $@ test/parse_stream.c src/core/link.c src/core/crc16.c

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)

.PHONY: test clean
