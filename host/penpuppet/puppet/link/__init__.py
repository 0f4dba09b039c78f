"""Our own AVR puppet controller over a serial link (``firmware/PROTOCOL.md``)."""
