"""Pen tablets over HID: descriptors, the pen in them, quirks, recordings, live devices."""
