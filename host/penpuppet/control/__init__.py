"""Show control: what cues and clocks a show from outside, and ``serve``, the headless controller.

OSC, sACN input, MIDI notes and MIDI timecode arrive here and become cues, transport commands
and live channel values. The folder sits after ``stage`` in the flow; ``gui``, ``cli`` and
``bench`` may import it. Its third-party libraries are the ``control`` extra
(``pip install 'penpuppet[control]'``).
"""
