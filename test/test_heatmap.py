"""Heat maps: the compliance grid's geometry, the PNG, errors and the `sngnn heatmap` command."""

from __future__ import annotations

import math
import struct
import sys

import numpy as np
import pytest

from sngnn_ros.cli import main as sngnn
from sngnn_ros.core.engine import ComplianceEstimator
from sngnn_ros.core.proxemics import ProxemicsModel
from sngnn_ros.offline.heatmap import (
    SceneIndexError,
    compliance_grid,
    draw_heatmap,
    read_scene_line,
)

LONE_HUMAN = 22  # fixture line: dev scene 00851 A, one human 1.4 m in front of the robot


def png_size(path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", head[16:24])


@pytest.fixture(scope="module")
def shipped(shipped_model_path):
    return ComplianceEstimator.load(shipped_model_path)


def test_read_scene_line(fixture_path, fixture_scenes):
    ls = read_scene_line(fixture_path, LONE_HUMAN)
    ref = fixture_scenes[LONE_HUMAN]
    assert (ls.identifier, ls.score, ls.scene.humans) == (ref.identifier, ref.score,
                                                          ref.scene.humans)
    np.testing.assert_array_equal(ls.scene.room, ref.scene.room)
    (h,) = ls.scene.humans
    assert 1.0 < h.x < 2.0 and abs(h.y) < 0.3  # in front (REP 103: +x forward)
    with pytest.raises(SceneIndexError, match=r"index 60 out of range.*60 scenes"):
        read_scene_line(fixture_path, 60)
    with pytest.raises(ValueError, match=">= 0"):
        read_scene_line(fixture_path, -1)


@pytest.mark.parametrize("scorer", ["gat", "proxemics"])
def test_low_compliance_blob_is_around_the_human_in_front(fixture_scenes, shipped, scorer):
    """The frame check: a human ahead of the robot makes the cells around *them* worst."""
    ls = fixture_scenes[LONE_HUMAN]
    (h,) = ls.scene.humans
    model = shipped if scorer == "gat" else ProxemicsModel()
    grid, comp, at_robot, _ = compliance_grid(ls, model, resolution=0.2)
    assert comp.shape == (grid.height, grid.width)
    assert np.isnan(comp).any() and np.isfinite(comp).mean() > 0.5  # outside the room: NaN
    centres = grid.cell_centres().reshape(grid.height, grid.width, 2)
    dist = np.hypot(centres[..., 0] - h.x, centres[..., 1] - h.y)
    worst = np.unravel_index(np.nanargmin(comp), comp.shape)
    assert dist[worst] < 0.6
    near = np.nanmean(np.where(dist < 0.6, comp, np.nan))
    mirror = np.hypot(centres[..., 0] + h.x, centres[..., 1] - h.y) < 0.6  # same spot behind
    assert near < np.nanmean(np.where(mirror, comp, np.nan)) - 0.2
    assert near < np.nanmean(np.where(dist > 3.0, comp, np.nan)) - 0.3
    assert at_robot == pytest.approx(float(model.score(ls.scene, np.zeros((1, 3)))[0]))


def test_worst_case_headings_is_a_lower_bound(fixture_scenes, shipped):
    ls = fixture_scenes[5]
    _, fixed, _, _ = compliance_grid(ls, shipped, resolution=0.3, yaw=0.0)
    _, worst, _, _ = compliance_grid(ls, shipped, resolution=0.3, headings=4)  # 0 is one of them
    ok = np.isfinite(fixed)
    np.testing.assert_array_equal(ok, np.isfinite(worst))
    assert np.all(worst[ok] <= fixed[ok] + 1e-6)
    assert np.any(worst[ok] < fixed[ok] - 1e-3)
    with pytest.raises(ValueError, match="headings"):
        compliance_grid(ls, shipped, resolution=0.3, headings=-1)


def test_draw_heatmap_writes_a_png_of_the_requested_size(tmp_path, fixture_path,
                                                         shipped_model_path):
    pytest.importorskip("matplotlib")
    out = draw_heatmap(fixture_path, tmp_path / "a" / "h.png", index=12,
                       model=shipped_model_path, resolution=0.25, figsize=(6.0, 5.0), dpi=50)
    assert out == tmp_path / "a" / "h.png"
    assert png_size(out) == (300, 250)
    from matplotlib.image import imread

    img = imread(out)[..., :3]
    assert img.shape == (250, 300, 3)
    colours = np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 50  # a heat map, not a blank canvas
    # the default size follows the room's shape; "proxemics" works as a model too
    tall = draw_heatmap(fixture_path, tmp_path / "p.png", index=LONE_HUMAN,
                        model=ProxemicsModel(), resolution=0.3, dpi=40)
    w, h = png_size(tall)
    assert h > w  # scene 00851 A is deeper (x) than wide (y)


def test_missing_matplotlib_says_how_to_install(tmp_path, fixture_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(ImportError, match="pip install matplotlib / the viz extra"):
        draw_heatmap(fixture_path, tmp_path / "x.png")


def test_sngnn_heatmap_command(tmp_path, fixture_path, shipped_model_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "cli.png"
    rc = sngnn(["heatmap", str(fixture_path), "-o", str(out), "--index", "3", "--model",
                str(shipped_model_path), "--resolution", "0.4", "--yaw", str(math.pi / 2)])
    assert rc == 0 and png_size(out)[0] > 100
    assert "wrote" in capsys.readouterr().out
    rc = sngnn(["heatmap", str(fixture_path), "-o", str(out), "--index", "99"])
    assert rc == 2
    assert "out of range" in capsys.readouterr().err


def test_published_grid_colours_costs_as_a_map_viewer_does():
    from sngnn_ros.offline.grid_image import UNKNOWN_RGB, grid_rgb

    rgb = grid_rgb(np.array([[0, 50, 100, -1]], dtype=np.int8))
    assert rgb[0, 0].tolist() == [1.0, 1.0, 1.0]  # free: white
    assert rgb[0, 1].tolist() == pytest.approx([0.5] * 3)
    assert rgb[0, 2].tolist() == [0.0, 0.0, 0.0]  # 100: black
    assert rgb[0, 3].tolist() == pytest.approx(list(UNKNOWN_RGB))
    with pytest.raises(ValueError, match="-1..100"):
        grid_rgb(np.array([[101]], dtype=np.int16))


def test_published_grid_is_the_nodes_map_of_the_scene(fixture_path, shipped_model_path):
    """The picture's costs are the node's: its grid (centred on the robot, snapped; the
    whole room by default), its heading, the adaptive evaluation and the cap, with cells
    outside the room unknown."""
    import dataclasses

    from sngnn_ros.core.scene import read_socnav1
    from sngnn_ros.estimator.node_config import EstimatorConfig
    from sngnn_ros.offline.grid_image import published_costmap

    cfg = EstimatorConfig(grid_mode="robot", grid_width_m=6.0, grid_height_m=4.0,
                          resolution=0.2, max_cost=90)
    cm = published_costmap(fixture_path, LONE_HUMAN, str(shipped_model_path), cfg)
    assert (cm.grid.width, cm.grid.height, cm.grid.resolution) == (30, 20, pytest.approx(0.2))
    assert (cm.grid.origin_x, cm.grid.origin_y) == (pytest.approx(-3.0), pytest.approx(-2.0))
    room = published_costmap(fixture_path, LONE_HUMAN, str(shipped_model_path),
                             dataclasses.replace(cfg, grid_mode="auto")).grid  # the default
    xy = read_socnav1(fixture_path)[LONE_HUMAN].scene.room
    assert room.width * room.height > 30 * 20
    assert room.origin_x <= xy[:, 0].min() < room.origin_x + 0.2
    assert room.origin_y <= xy[:, 1].min() < room.origin_y + 0.2
    assert xy[:, 0].max() <= room.origin_x + room.width * 0.2 + 1e-6
    assert set(np.unique(cm.cost[~cm.inside])) <= {-1}
    inside = cm.cost[cm.inside]
    assert inside.size and inside.min() >= 0 and inside.max() == 90  # capped at max_cost


def test_published_grid_gives_the_network_the_room_as_the_node_does(fixture_path, tmp_path,
                                                                    shipped_model_path):
    """A scene file whose room has its sides cut into pieces (a polygon from a map) draws
    the map the node publishes for it: the one of its corners (docs/rooms.md)."""
    import dataclasses

    from sngnn_ros.core.scene import read_socnav1, write_socnav1
    from sngnn_ros.estimator.node_config import EstimatorConfig
    from sngnn_ros.offline.grid_image import published_costmap

    ls = read_socnav1(fixture_path)[LONE_HUMAN]
    corners = ls.scene.room[:-1]
    t = np.arange(12)[:, None] / 12.0
    cut = np.vstack([corners[i] + t * (corners[(i + 1) % len(corners)] - corners[i])
                     for i in range(len(corners))])
    path = tmp_path / "cut.json"
    write_socnav1(path, [ls, dataclasses.replace(ls, scene=dataclasses.replace(ls.scene,
                                                                               room=cut))])
    cfg = EstimatorConfig(grid_width_m=6.0, grid_height_m=4.0, resolution=0.2)
    plain = published_costmap(path, 0, str(shipped_model_path), cfg)
    assert len(cut) > 20
    assert np.array_equal(published_costmap(path, 1, str(shipped_model_path), cfg).cost,
                          plain.cost)
