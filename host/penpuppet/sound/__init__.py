"""Sound in a show: audio files, the playback clock the show follows, and takes made from a voice.

The folder sits beside ``puppet/`` in the flow: it may import ``perform``, ``rig``, ``pen`` and
``fileio``; ``show`` and everything after it may import it. Its third-party libraries are the
``sound`` extra (``pip install 'penpuppet[sound]'``).
"""
