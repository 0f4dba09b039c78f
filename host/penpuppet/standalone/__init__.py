"""Standalone playback: a show reduced to a show image (``firmware/SHOWIMAGE.md``) that the
controller plays on its own, from its flash."""
