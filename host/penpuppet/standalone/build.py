"""A show made into a show image: its link puppet's channels sampled a tick apart as the host's
safety layer commands them, each reduced to linear keys within a tolerance, and the error
measured as the player will play it.

The tolerance is in the drive's units (degrees for a joint, rig units for the root's travel),
turned into each channel's half-microseconds by its calibration. The keys are reduced with one
half-microsecond to spare (a key's value is rounded to whole half-microseconds, and so is each
tick's pulse between keys), so that every tick the image plays is within the tolerance of the
show's own pulse at that tick: ``Report`` says by how much, in microseconds and in the drive's
units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from penpuppet.perform.reduce import reduce_linear
from penpuppet.puppet.link.driver import channel_config
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.safety import Safety
from penpuppet.show.model import Show
from penpuppet.standalone.image import (
    MAX_CHANNELS,
    MAX_DT,
    MAX_DURATION,
    TICK_MS,
    ChannelConfig,
    Cue,
    ImageError,
    Keys,
    ShowImage,
    encode,
)

DEFAULT_TOLERANCE = 0.5  # degrees (rig units for the root)


@dataclass(frozen=True)
class ChannelReport:
    ch: int
    drive: str
    keys: int
    error_us: float  # the largest, over every tick, between the image's pulse and the show's
    error_drive: float  # the same in the drive's units


@dataclass(frozen=True)
class Report:
    image: ShowImage
    data: bytes
    channels: tuple[ChannelReport, ...]
    samples: int  # ticks a channel

    def lines(self) -> list[str]:
        seconds = self.image.duration * self.image.tick_ms / 1000
        out = [
            f"{len(self.data)} bytes for {seconds:.2f} s "
            f"({len(self.data) / seconds:.0f} bytes a second), "
            f"{sum(c.keys for c in self.channels)} keys from "
            f"{self.samples * len(self.channels)} ticks of {len(self.channels)} channels"
        ]
        for c in self.channels:
            unit = "deg" if c.drive not in ("root_x", "root_y") else "rig units"
            out.append(
                f"  channel {c.ch:2d} {c.drive:<12} {c.keys:5d} keys  error "
                f"{c.error_us:5.2f} us ({c.error_drive:.3f} {unit})"
            )
        return out


def channel_pulses(show: Show, puppet: Puppet, loop: bool = False) -> np.ndarray:
    """The show's pulses in microseconds, a row a tick from 0 to its end, a column a channel,
    as the host's own playback commands them: through the safety layer at the tick's period
    (each channel within its range, speed and acceleration), from the show's first pose (the
    firmware's own slew brings the servos there from rest at power-up). Looping, as from its
    second lap on: a lap that begins where the last one ended, the way back to the start
    within the limits, so that lap follows lap as the host's looped playback does."""
    ticks = round(show.duration * 1000 / TICK_MS)
    index = puppet.drive_index(show.rig)
    composer = show.composer
    lap = [
        puppet.units_for(show.rig, composer.pose_at(k * TICK_MS / 1000), index)
        for k in range(ticks + 1)
    ]
    wanted = lap if not loop else [lap[g % ticks] for g in range(2 * ticks + 1)]
    safety = Safety.for_puppet(puppet, TICK_MS / 1000, soft_start=1.0)
    rows = [safety.start(wanted[0])]
    rows += [safety.step(w) for w in wanted[1:]]
    return np.array(rows[-(ticks + 1) :])


def build_image(
    show: Show,
    puppet: Puppet,
    tolerance: float = DEFAULT_TOLERANCE,
    *,
    loop: bool = False,
) -> Report:
    """The image of ``show`` on ``puppet`` (a link puppet: channel n on pin n + 2), one cue,
    ``show``, from power-up (looping if ``loop``)."""
    if not tolerance > 0:
        raise ImageError(f"--tolerance {tolerance}: above 0")
    top = max(c.address for c in puppet.channels)
    if top >= MAX_CHANNELS:
        raise ImageError(
            f"the puppet drives channel {top}: the firmware has channels 0 to {MAX_CHANNELS - 1}"
            " (a puppet file can map fewer joints)"
        )
    ticks = round(show.duration * 1000 / TICK_MS)
    if ticks < 1:
        raise ImageError(f"the show lasts {show.duration:.3f} s: at least one tick ({TICK_MS} ms)")
    if ticks > MAX_DURATION:
        raise ImageError(
            f"the show lasts {show.duration:.0f} s: an image holds at most "
            f"{MAX_DURATION * TICK_MS / 1000:.0f} s"
        )
    us = channel_pulses(show, puppet, loop)
    t = np.arange(ticks + 1, dtype=np.float64)
    configs, keys, reports = [], [], []
    order = sorted(range(len(puppet.channels)), key=lambda k: puppet.channels[k].address)
    for k in order:
        c = puppet.channels[k]
        half = 2.0 * us[:, k]
        step = abs(c.units_per_drive) * 2.0  # half-us per drive unit
        room = max(0.0, tolerance * step - 1.0)
        kept = reduce_linear(t, half, room, max_span=MAX_DT)
        values = np.clip(np.rint(half[kept]), 2 * c.minimum, 2 * c.maximum).astype(int)
        configs.append(ChannelConfig(*channel_config(c)))
        keys.append(Keys(tuple(int(i) for i in kept), tuple(int(v) for v in values)))
    image = ShowImage(
        tuple(configs), tuple(keys), (Cue("show", 0, ticks, loop=loop, power_up=True),), ticks
    )
    data = encode(image)
    for n, k in enumerate(order):
        c = puppet.channels[k]
        played = np.array([image.pulse(n, i) for i in range(ticks + 1)], dtype=np.float64)
        err_half = float(np.max(np.abs(played - 2.0 * us[:, k])))
        reports.append(
            ChannelReport(
                c.address,
                c.drive,
                len(keys[n].ticks),
                err_half / 2.0,
                err_half / (2.0 * abs(c.units_per_drive)),
            )
        )
    return Report(image, data, tuple(reports), ticks + 1)
