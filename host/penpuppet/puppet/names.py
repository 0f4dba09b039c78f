"""The table of outputs: each one's name, its package, the spec a user writes and what it can do.

Light on purpose (no numpy, no output package): the CLI's help lists the outputs from it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Entry:
    package: str  # whose DESCRIPTOR it is
    usage: str  # the spec a user writes, as help shows it
    calibrates: bool = False  # ``penpuppet calibrate`` can guide its calibration
    reads_back: bool = False  # it reports where its servos are (``capture``)


OUTPUTS = {
    "sim": Entry("penpuppet.puppet.sim", "sim"),
    "pca9685": Entry(
        "penpuppet.puppet.pca9685", "pca9685:BUS[:ADDR,...] (pca9685:sim simulated)", True
    ),
    "feetech": Entry("penpuppet.puppet.feetech", "feetech:PORT[@BAUD]", True, True),
    "link": Entry("penpuppet.puppet.link", "link:PORT[@BAUD]"),
    "sacn": Entry("penpuppet.puppet.sacn", "sacn:UNIVERSE[@HOST[:PORT]]"),
    "artnet": Entry("penpuppet.puppet.artnet", "artnet:HOST[:UNIVERSE[:PORT]]"),
}
