"""Every character of a show on its own output, as one: each frame, every character's pose
for the same show time goes to its output (``play`` and ``live`` send through this)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from penpuppet.perform.layers import Composer
from penpuppet.puppet.backend import Output
from penpuppet.show.model import Ensemble, Show
from penpuppet.stage.status import GAP, final_lines, live_line, timing


@dataclass(frozen=True)
class Part:
    """One character: its name, its show composed, the output its puppet is on."""

    name: str
    composer: Composer
    output: Output


@dataclass(frozen=True)
class Troupe:
    name: str  # the show's
    parts: tuple[Part, ...]

    @staticmethod
    def solo(show: Show, output: Output) -> Troupe:
        return Troupe(show.name, (Part(show.name, show.composer, output),))

    @staticmethod
    def of(ensemble: Ensemble, outputs: Mapping[str, Output]) -> Troupe:
        """Each character given an output in ``outputs`` on it, in the show's order."""
        parts = (
            Part(c.name, c.show.composer, outputs[c.name])
            for c in ensemble.characters
            if c.name in outputs
        )
        return Troupe(ensemble.name, tuple(parts))

    def send(self, t: float, now: float | None = None) -> None:
        """Every character's pose at show time ``t``, each to its output (``now``: when)."""
        for part in self.parts:
            part.output.send(part.composer.pose_at(t), now)

    def stop(self) -> None:
        """Every output to its safe state, each even if another one's stop fails."""
        failed: BaseException | None = None
        for part in self.parts:
            try:
                part.output.stop()
            except BaseException as e:  # the others still stop; the first failure is raised
                failed = failed or e
        if failed is not None:
            raise failed

    @property
    def lost(self) -> str | None:
        """An output lost and not back (naming its character when there are several)."""
        if len(self.parts) == 1:
            return self.parts[0].output.lost
        lost = [f"{p.name}: {p.output.lost}" for p in self.parts if p.output.lost]
        return "; ".join(lost) or None

    def line(self, head: str, width: int) -> str:
        """The status line: one output's as ``live_line`` makes it, several's timing each."""
        if len(self.parts) == 1:
            return live_line(head, self.parts[0].output.figures(), width)
        each = (f"{p.name}: {timing(p.output.figures(), 1)}" for p in self.parts)
        return f"{head}{GAP}{GAP.join(each)}"[: width - 1]

    def final(self, head: str, width: int | None) -> list[str]:
        """What each output reports at the end (``final_lines``), a character's name first
        when there are several."""
        if len(self.parts) == 1:
            return final_lines(head, self.parts[0].output.figures(), width)
        lines = [f"{head}:"]
        for p in self.parts:
            lines += final_lines(f"  {p.name}", p.output.figures(), width)
        return lines
