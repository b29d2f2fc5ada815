"""fode.scenes.plot: plot_scene draws a 1-D and a 2-D scene result into a PNG."""

from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from fode.scenes import paper  # noqa: E402
from fode.scenes.plot import format_time, plot_scene  # noqa: E402
from fode.scenes.simulate import simulate  # noqa: E402


@pytest.mark.parametrize("scene", [paper.switching_scene(), paper.planar_scene(0.3)], ids=["1d", "2d"])
def test_plot_scene_writes_a_png(tmp_path, scene):
    res = simulate(scene, 0.002)
    path = tmp_path / "scene.png"
    plot_scene(res, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_format_time_picks_the_unit_from_the_scale():
    assert format_time(0.0123, 0.25) == "12.30 ms"
    assert format_time(2.5) == "2.500 s"
    assert format_time(3e-6) == "3.00 us"
