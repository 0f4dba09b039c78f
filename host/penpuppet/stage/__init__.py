"""The real-time loops: ``play`` a show to an output (``play.py``), perform ``live`` from a pen
source (``live.py``), and ``capture`` a puppet moved by hand (``capture.py``).

``play`` and ``live`` send the composed pose to the output at a steady rate and keep a one-line
status on stderr (``status.py``: rewritten in place on a terminal, once a second otherwise).
Ctrl-C stops cleanly: the output goes to its safe state and a take being recorded is saved.
"""
