"""Pen input: where samples come from (recorded traces now; tablets through hidapi later)."""
