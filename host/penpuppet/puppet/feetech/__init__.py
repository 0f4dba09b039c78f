"""Feetech serial-bus servos (STS and SCS): protocol, control tables, the bus, the emulator."""
