"""The renderer: its C shapes against their exact cover of each pixel, its binding's checks, and
a picture kept from frame to frame against one drawn afresh."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

from penpuppet.render import Painter, _raster, render_pose
from penpuppet.show.files import load_show
from penpuppet.show.model import Skin

WHITE = (255.0, 255.0, 255.0)


def _exact(inside, h: int, w: int, n: int = 16) -> np.ndarray:
    """Each pixel's share of a shape, from n x n points spread over it."""
    sub = (np.arange(n) + 0.5) / n
    ys = (np.arange(h)[:, None] + sub).reshape(-1)
    xs = (np.arange(w)[:, None] + sub).reshape(-1)
    x, y = np.meshgrid(xs, ys)
    return inside(x, y).reshape(h, n, w, n).mean(axis=(1, 3))


def _capsule(px, py, qx, qy, r):
    def inside(x, y):
        ux, uy = qx - px, qy - py
        t = np.clip(((x - px) * ux + (y - py) * uy) / (ux * ux + uy * uy), 0, 1)
        return np.hypot(x - px - t * ux, y - py - t * uy) <= r

    return inside


def _square_ring(cx, cy, side, ring):
    def inside(x, y):
        d = np.maximum(abs(x - cx), abs(y - cy))
        return (d <= side) & (d > side - ring)

    return inside


@pytest.mark.parametrize("seed", range(12))
def test_the_shapes_cover_each_pixel_by_its_share(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = 40, 50
    ax, ay, bx, by = rng.uniform(5, 45, 4)
    r = rng.uniform(1, 6)
    x, y, radius = *rng.uniform(10, 30, 2), rng.uniform(2, 9)
    side, ring = rng.uniform(3, 9), rng.uniform(1, 2)
    cases = [
        (lambda p: _raster.capsule(p, ax, ay, bx, by, r, WHITE), _capsule(ax, ay, bx, by, r), 0.1),
        (  # the fill left out (its disc is the ring's width less than nothing)
            lambda p: _raster.disc(p, x, y, radius, radius + 1, WHITE, WHITE),
            lambda u, v: np.hypot(u - x, v - y) <= radius,
            0.1,
        ),
        (
            lambda p: _raster.square(p, x, y, side, ring, WHITE),
            _square_ring(x, y, side, ring),
            0.3,  # the corners: a square's distance is exact along its sides only
        ),
    ]
    for draw, inside, worst in cases:
        planes = np.zeros((3, h, w), np.float32)
        box = draw(planes)
        got, want = planes[0] / 255, _exact(inside, h, w)
        assert np.abs(got - want).max() <= worst
        assert abs(got.sum() - want.sum()) <= 0.06 * want.sum()  # the area, to a few per cent
        assert (planes[0] == planes[1]).all() and (planes[1] == planes[2]).all()
        assert box is not None
        left, top, right, bottom = box
        outside = np.ones((h, w), bool)
        outside[top:bottom, left:right] = False
        assert not planes[0][outside].any() and want[outside].max() == 0.0


def test_a_shape_is_laid_over_what_is_under_it_by_its_share() -> None:
    planes = np.full((3, 20, 20), 100.0, np.float32)
    _raster.disc(planes, 10.5, 10.5, 6.0, 2.0, (0.0, 0.0, 0.0), (200.0, 50.0, 250.0))
    assert tuple(planes[:, 10, 10]) == (200.0, 50.0, 250.0)  # the fill, in the middle
    assert tuple(planes[:, 10, 5]) == (0.0, 0.0, 0.0)  # the ring, 5 from the centre
    assert tuple(planes[:, 0, 0]) == (100.0, 100.0, 100.0)  # untouched
    assert planes[0, 10, 16] == pytest.approx(50.0)  # the edge 6 from the centre: half in


def test_the_raster_binding_checks_its_buffers_and_numbers() -> None:
    planes = np.full((3, 8, 8), 255.0, np.float32)
    for bad in (
        np.zeros((3, 8, 8)),  # float64
        np.zeros((4, 8, 8), np.float32),
        np.zeros((8, 8), np.float32),
        np.zeros((3, 8, 16), np.float32)[:, :, ::2],  # not contiguous
    ):
        with pytest.raises((ValueError, BufferError)):
            _raster.capsule(bad, 1.0, 1.0, 5.0, 5.0, 1.0, WHITE)
    frozen = planes.copy()
    frozen.flags.writeable = False
    with pytest.raises((ValueError, BufferError)):
        _raster.disc(frozen, 4.0, 4.0, 2.0, 1.0, WHITE, WHITE)
    with pytest.raises(TypeError):
        _raster.square(planes, 4.0, 4.0, 2.0, 1.0, (1.0, 2.0))
    # nothing drawn, and nothing touched, for a shape off the picture or a number not finite
    for call in (
        lambda: _raster.capsule(planes, float("nan"), 1.0, 5.0, 5.0, 1.0, (0.0, 0.0, 0.0)),
        lambda: _raster.capsule(planes, 1.0, 1.0, float("inf"), 5.0, 1.0, (0.0, 0.0, 0.0)),
        lambda: _raster.capsule(planes, 1.0, 1.0, 1e300, -1e300, 1.0, (0.0, 0.0, 0.0)),
        lambda: _raster.disc(planes, 40.0, 4.0, 2.0, 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        lambda: _raster.disc(planes, 4.0, 4.0, float("nan"), 1.0, (0.0,) * 3, (0.0,) * 3),
        lambda: _raster.square(planes, -9.0, -9.0, 2.0, 1.0, (0.0, 0.0, 0.0)),
    ):
        assert call() is None
    assert (planes == 255.0).all()
    # a huge shape covers the picture, clipped to it
    assert _raster.disc(planes, 4.0, 4.0, 1e12, 1.0, (0.0,) * 3, (0.0,) * 3) == (0, 0, 8, 8)
    assert (planes == 0.0).all()


def test_a_kept_picture_draws_each_frame_as_a_fresh_one_does(tmp_path) -> None:
    """A painter clears only what its last picture drew on: every picture, whatever came
    before it, is the one a new painter draws; and outside ``changed`` it is the last one."""
    Image.new("RGBA", (40, 12), (200, 30, 30, 255)).save(tmp_path / "arm.png")
    show = load_show("walk")
    rig = show.rig
    length = rig.lengths[rig.index["hand_l"]]
    skin = Skin(("elbow_l", "hand_l"), "arm.png", (length / 2, 0.0), 0.0, length / 40, 0)
    show = dataclasses.replace(show, skins=(skin,), folder=str(tmp_path))
    view = (-150.0, -120.0, 400.0, 200.0)
    kept = Painter(rig, (200, 120), show.skins, show.folder)
    before = None
    for t in (0.0, 0.3, 2.0, 2.04, 3.9, 0.0):
        pose = show.composer.pose_at(t)
        kept.draw(pose, view)
        fresh = Painter(rig, (200, 120), show.skins, show.folder)
        fresh.draw(pose, view)
        assert np.array_equal(kept.rgb(), fresh.rgb()) and np.array_equal(kept.planes, fresh.planes)
        now = kept.rgb().copy()
        if before is not None:
            assert kept.changed is not None
            left, top, right, bottom = kept.changed
            same = np.ones(now.shape[:2], bool)
            same[top:bottom, left:right] = False
            assert (now[same] == before[same]).all()
        before = now
    # and render_pose draws what a painter draws
    pose = show.composer.pose_at(1.0)
    kept.draw(pose)
    shown = render_pose(rig, pose, (200, 120), skins=show.skins, folder=show.folder)
    assert np.array_equal(np.asarray(shown), kept.rgb())
