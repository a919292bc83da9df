"""The rope in videos: drawn whole at any tile size.

Its 8 cm are 0.7 px wide in a 320 px tile seen from the follow camera; with
multisampling off such a line dropped out wherever it fell between pixel
centres and the container floated (missing at 0.1 s of the realistic
hoisting run, broken at 4.5 s and 8 s). The renderer now widens the scene's
rope to MIN_ROPE_PX on screen. The check reads MuJoCo's segmentation image of
the very scene the video frame was rendered from: which pixels are the rope,
the trolley, the bridge and the payload.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy import ndimage

from crane_mj.media import video
from crane_mj.scenario import load_scenario
from crane_mj.sim import run_scenario

TIMES = (0.1, 4.5, 8.0)  # the hoisting video's frames where the rope was missing or broken


@pytest.fixture(scope="module")
def hoisting():
    """The realistic crane (hoisting 10 -> 5 m while travelling 20 m x 8 m) for the first 8.5 s."""
    return run_scenario(load_scenario("scripts/scenarios/realistic.toml", ["sim.duration=8.5"]))


@pytest.fixture(scope="module")
def fixed_rope():
    """The thesis's crane (the rope a capsule geom, no hoist) swinging."""
    return run_scenario(load_scenario(None, ["controller.name=none", "sim.duration=8.5", "initial.sway_x_deg=3",
                                             "initial.sway_y_deg=2", "reference.x=0"]))


def _ids(model, names):
    return {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names}


def _body_geoms(model, body):
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    return {g for g in range(model.ngeom) if model.geom_bodyid[g] == b}


def _masks(scene, k):
    """The rendered tile of sample ``k`` and, from the same scene, masks of the
    rope, what holds its top (trolley, bridge girders) and the payload."""
    tile = scene.new_tile()
    scene.render(k, tile)
    r = scene.renderer
    r.enable_segmentation_rendering()
    try:
        seg = r.render()  # the scene as render() left it: the rope widened as in the frame
    finally:
        r.disable_segmentation_rendering()
    objid, objtype = seg[..., 0], seg[..., 1]
    m = scene.model
    rope = np.zeros(objid.shape, bool)
    for kind, i in video.rope_objects(m):
        rope |= (objtype == kind) & (objid == i)
    geom = objtype == int(mujoco.mjtObj.mjOBJ_GEOM)
    top = geom & np.isin(objid, list(_body_geoms(m, "trolley") | _ids(m, ("girder_front", "girder_back"))))
    load = geom & np.isin(objid, list(_ids(m, ("container", "spreader"))))
    return tile[:scene.view_height], rope, top, load


def _check_whole(frame, rope, top, load, label):
    assert rope.sum() > 20, f"{label}: no rope drawn"
    # One piece from the trolley to the payload. The rope passes between the
    # bridge's girders, so from some views the front girder hides a stretch of
    # it: pieces joined through the trolley and girders count as one.
    eight = np.ones((3, 3))
    parts, _ = ndimage.label(rope | top, structure=eight)
    pieces = set(np.unique(parts[rope]))
    assert len(pieces) == 1, f"{label}: the rope is in {len(pieces)} pieces"
    piece = parts == pieces.pop()
    assert (piece & top).any(), f"{label}: the rope does not reach the trolley"
    assert (ndimage.binary_dilation(piece & rope, structure=eight) & load).any(), f"{label}: the rope does not reach the payload"
    # Drawn: the frame's rope pixels are the rope's dark grey (rgba 0.1), not the sky behind.
    assert np.median(frame[rope].max(axis=1)) < 80, label


@pytest.mark.parametrize("camera", video.CAMERAS)
def test_the_hoisting_rope_is_whole_in_a_320_px_tile(hoisting, camera):
    # A 320 x 240 tile with its strip chart: a 168 px high 3D view, a tiled video's size.
    (scene,) = video._scenes([("LQR", hoisting)], 320, 240, camera, charts=True)
    try:
        for t in TIMES:
            k = int(round(t / (hoisting.t[1] - hoisting.t[0])))
            _check_whole(*_masks(scene, k), f"{camera} t = {t}")
    finally:
        scene.close()


@pytest.mark.parametrize("size", [(320, 240), (160, 128)])
def test_the_fixed_rope_is_whole_at_small_sizes(fixed_rope, size):
    (scene,) = video._scenes([("none", fixed_rope)], *size, "follow", charts=False)
    try:
        for t in TIMES:
            _check_whole(*_masks(scene, int(round(t / 1e-3))), f"{size} t = {t}")
    finally:
        scene.close()


def test_the_rope_is_at_least_its_minimum_width_on_screen(hoisting):
    (scene,) = video._scenes([("LQR", hoisting)], 320, 240, "follow", charts=True)
    try:
        _, rope, _, _ = _masks(scene, 4500)
    finally:
        scene.close()
    # A near-vertical capsule MIN_ROPE_PX (2) wide covers two pixel centres a row
    # (one or three where it straddles them); the rope alone, 0.7 px, covered 0 or 1.
    widths = rope.sum(axis=1)
    assert np.median(widths[widths > 0]) >= video.MIN_ROPE_PX


def test_the_check_sees_a_rope_that_drops_out(hoisting, monkeypatch):
    # Without the widening (the bug) the same check fails on these frames.
    monkeypatch.setattr(video, "MIN_ROPE_PX", 0.0)
    (scene,) = video._scenes([("LQR", hoisting)], 320, 240, "follow", charts=True)
    failures = 0
    try:
        for t in TIMES:
            try:
                _check_whole(*_masks(scene, int(round(t / 1e-3))), f"t = {t}")
            except AssertionError:
                failures += 1
    finally:
        scene.close()
    assert failures >= 2


def test_widening_changes_the_scene_not_the_model(hoisting):
    (scene,) = video._scenes([("LQR", hoisting)], 320, 240, "follow", charts=False)
    try:
        m = scene.model
        before = m.tendon_width.copy(), m.geom_size.copy()
        scene.render(100, scene.new_tile())
        assert np.array_equal(m.tendon_width, before[0]) and np.array_equal(m.geom_size, before[1])
        # Its scene geom is wider than the model's 4 cm: 2 px at ~30 m through a 45 deg, 168 px view is ~0.2 m.
        (kind, i), = video.rope_objects(m)
        sizes = [g.size[0] for g in scene.renderer.scene.geoms[:scene.renderer.scene.ngeom]
                 if (int(g.objtype), int(g.objid)) == (kind, i)]
        assert sizes and min(sizes) > 0.1
    finally:
        scene.close()
