// Reads bytes on stdin, prints each frame the firmware's parser finds ("seq payload-hex"), then
// "good bad resyncs": the C half of the differential tests against the Python parser.
#include <stdio.h> // getchar, printf

#include "../src/core/link.h" // link_parser_t, link_feed

static void
on_frame(void *ctx, uint8_t seq, const uint8_t *payload, uint8_t len)
{
    (void)ctx;
    printf("%u ", seq);
    for (uint8_t i = 0; i < len; i++) printf("%02x", payload[i]);
    printf("\n");
}

int
main(void)
{
    link_parser_t p;
    link_init(&p);
    int c;
    while ((c = getchar()) != EOF) {
        uint8_t b = (uint8_t)c;
        link_feed(&p, &b, 1, on_frame, NULL);
    }
    printf("%u %u %u\n", (unsigned)p.good, (unsigned)p.bad, (unsigned)p.resyncs);
    return 0;
}
