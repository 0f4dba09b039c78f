"""DMX512 over the network, what the ``sacn`` and ``artnet`` outputs share: a puppet's channels
as slots of one universe (``slots.py``: 8-bit, or 16-bit coarse and fine), the UDP socket that
sends the frames and says in one line why one did not go (``udp.py``), and the loopback receiver
their simulated twins are built on (``receiver.py``: frames decoded, the last values kept, their
sequence followed, drops and reordering injected).

A DMX channel's device units are its DMX value: 0..255 for 8 bits, 0..65535 for 16 (the coarse
byte at the channel's address, the fine byte at the next). On stop every channel holds its last
value (the last frame is the receiver's to keep; sACN then marks the stream terminated).
"""
