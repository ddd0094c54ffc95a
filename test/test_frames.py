"""sngnn_ros.estimator.frames: planar transforms, the in-memory source, the safe lookup (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sngnn_ros.estimator.frames import (
    FrameError,
    FrameTransformer,
    InMemoryTransformSource,
    NoTransformSource,
    Transform2D,
    normalize_frame,
    safe_lookup,
    yaw_of_quaternion,
)

S = 1_000_000_000  # ns per second


def _q(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


# ------------------------------------------------------------------ Transform2D


def test_from_translation_quaternion_drops_z_roll_pitch() -> None:
    # yaw 90 deg, then a 20 deg roll about the new x: the yaw survives, z is dropped
    r = math.radians(20) / 2
    qz, qr = _q(math.pi / 2), (math.sin(r), 0.0, 0.0, math.cos(r))
    x1, y1, z1, w1 = qz
    x2, y2, z2, w2 = qr
    q = (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
         w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)
    t = Transform2D.from_translation_quaternion((1.0, 2.0, 5.0), q, stamp_ns=7)
    assert (t.x, t.y, t.stamp_ns) == (1.0, 2.0, 7)
    assert t.yaw == pytest.approx(math.pi / 2, abs=1e-9)


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0)])
def test_bad_quaternions_raise(q: tuple[float, ...]) -> None:
    with pytest.raises(ValueError):
        Transform2D.from_translation_quaternion((0.0, 0.0, 0.0), q)


def test_yaw_of_an_unnormalised_quaternion() -> None:
    assert yaw_of_quaternion(0.0, 0.0, 2.0, 2.0) == pytest.approx(math.pi / 2)


def test_points_poses_and_headings() -> None:
    t = Transform2D(1.0, 2.0, math.pi / 2)
    assert t.apply_point(1.0, 0.0) == pytest.approx((1.0, 3.0))
    assert t.apply_pose(0.0, 1.0, 0.5) == pytest.approx((0.0, 2.0, math.pi / 2 + 0.5))
    assert t.apply_yaw(math.pi) == pytest.approx(-math.pi / 2)  # wrapped
    pts = t.apply_points(np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]))
    np.testing.assert_allclose(pts, [[1.0, 3.0], [0.0, 2.0], [1.0, 2.0]], atol=1e-12)


def test_velocities_are_rotated_never_translated() -> None:
    t = Transform2D(100.0, -50.0, math.pi / 2)
    assert t.apply_vector(1.0, 0.0) == pytest.approx((0.0, 1.0), abs=1e-12)
    assert t.apply_vector(0.0, 0.0) == (0.0, 0.0)
    np.testing.assert_allclose(t.apply_vectors(np.array([[2.0, 0.0], [0.0, -1.0]])),
                               [[0.0, 2.0], [1.0, 0.0]], atol=1e-12)


def test_inverse_and_compose() -> None:
    a = Transform2D(1.0, -2.0, 0.7)
    b = Transform2D(-0.5, 3.0, -2.0)
    ident = a @ a.inverse()
    assert (ident.x, ident.y, ident.yaw) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    p = (0.3, 0.9)
    assert (a @ b).apply_point(*p) == pytest.approx(a.apply_point(*b.apply_point(*p)))


@pytest.mark.parametrize("raw, norm", [("/map", "map"), ("map", "map"), (" /odom ", "odom"),
                                       ("//base_link", "base_link"), ("", "")])
def test_normalize_frame(raw: str, norm: str) -> None:
    assert normalize_frame(raw) == norm


# ------------------------------------------------------------------ in-memory source


def _tree(latest_common_time: bool = False) -> InMemoryTransformSource:
    """map -> odom (moving, stamped 1 s and 2 s) -> base_link (static), map -> person_1."""
    src = InMemoryTransformSource(latest_common_time=latest_common_time)
    src.set_transform("map", "odom", Transform2D(1.0, 0.0, 0.0), stamp_ns=1 * S)
    src.set_transform("map", "odom", Transform2D(3.0, 0.0, math.pi / 2), stamp_ns=2 * S)
    src.set_transform("odom", "base_link", Transform2D(0.5, 0.0, 0.0), static=True)
    src.set_transform("/map", "person_1", Transform2D(0.0, 4.0, math.pi), stamp_ns=2 * S)
    return src


def test_stamped_lookup_interpolates_and_chains() -> None:
    src = _tree()
    t = src.lookup("map", "base_link", 1 * S + S // 2)  # halfway: odom at (2, 0), yaw 45 deg
    c = math.cos(math.pi / 4)
    assert (t.x, t.y, t.yaw) == pytest.approx((2.0 + 0.5 * c, 0.5 * c, math.pi / 4))
    assert t.stamp_ns == 1 * S + S // 2
    exact = src.lookup("map", "odom", 1 * S)
    assert (exact.x, exact.yaw, exact.stamp_ns) == (1.0, 0.0, 1 * S)


def test_inverse_direction_and_sibling_frames() -> None:
    src = _tree()
    fwd = src.lookup("map", "base_link", 2 * S)
    back = src.lookup("base_link", "map", 2 * S)
    ident = fwd @ back
    assert (ident.x, ident.y, ident.yaw) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # person_1 in base_link: through the common parent map
    t = src.lookup("base_link", "person_1", 2 * S)
    px, py = fwd.apply_point(*t.apply_point(0.0, 0.0))
    assert (px, py) == pytest.approx((0.0, 4.0))


def test_latest_lookup_uses_the_newest_samples_and_reports_the_common_time() -> None:
    src = _tree()
    src.set_transform("map", "person_1", Transform2D(0.0, 5.0, 0.0), stamp_ns=3 * S)
    t = src.lookup("map", "odom", 0)
    assert (t.x, t.stamp_ns) == (3.0, 2 * S)
    t2 = src.lookup("odom", "person_1", 0)
    assert t2.stamp_ns == 2 * S  # the older of the two edges' newest samples


def test_latest_common_time_interpolates_every_edge_there_as_tf2_does() -> None:
    """`latest_common_time` (sngnn bag): tf2's Time(0) lookup, each edge at the oldest of
    the newest samples: person_1 halfway between its 2 s and 3 s samples is at 4.0 at 2 s."""
    src = _tree(latest_common_time=True)
    src.set_transform("map", "person_1", Transform2D(0.0, 5.0, 0.0), stamp_ns=3 * S)
    t = src.lookup("odom", "person_1", 0)
    assert t.stamp_ns == 2 * S
    odom = src.lookup("map", "odom", 2 * S)
    px, py = odom.apply_point(*t.apply_point(0.0, 0.0))
    assert (px, py) == pytest.approx((0.0, 4.0))  # the plain source gives (0, 5)
    assert src.lookup("map", "odom", 0).x == 3.0  # one moving edge: its newest sample


def test_static_only_chain_has_stamp_zero_and_holds_at_any_time() -> None:
    src = _tree()
    for stamp in (0, 5, 10**12):
        t = src.lookup("odom", "base_link", stamp)
        assert (t.x, t.stamp_ns) == (0.5, 0)


def test_errors_name_both_frames_and_the_reason() -> None:
    src = _tree()
    src.set_transform("world", "other", Transform2D())
    with pytest.raises(FrameError, match="extrapolation") as exc:
        src.lookup("map", "odom", 5 * S)
    assert (exc.value.target, exc.value.source, exc.value.reason) == ("map", "odom",
                                                                     "extrapolation")
    with pytest.raises(FrameError) as exc:
        src.lookup("map", "nowhere", 0)
    assert exc.value.reason == "lookup" and "'nowhere'" in str(exc.value)
    assert "'map'" in str(exc.value)
    with pytest.raises(FrameError) as exc:
        src.lookup("map", "other", 0)
    assert exc.value.reason == "connectivity"


def test_history_is_bounded_by_the_cache() -> None:
    src = InMemoryTransformSource(cache_s=1.0)
    for k in range(5):
        src.set_transform("map", "odom", Transform2D(float(k), 0.0, 0.0), stamp_ns=k * S)
    with pytest.raises(FrameError, match="extrapolation"):
        src.lookup("map", "odom", 2 * S)  # dropped: older than 1 s behind the newest (4 s)
    assert src.lookup("map", "odom", 3 * S).x == 3.0


def test_a_frame_gets_one_parent() -> None:
    src = _tree()
    with pytest.raises(ValueError, match="already has parent"):
        src.set_transform("world", "odom", Transform2D())
    with pytest.raises(ValueError):
        src.set_transform("map", "/map", Transform2D())


# ------------------------------------------------------------------ safe lookup


def test_equal_frames_need_no_source_and_ignore_the_leading_slash() -> None:
    res = safe_lookup(None, "map", "/map", 5 * S, 0.3)
    assert res.transform == Transform2D.identity(5 * S) and not res.fell_back


def test_different_frames_without_a_source_is_a_clear_error() -> None:
    with pytest.raises(FrameError, match="tf2_ros not available") as exc:
        safe_lookup(None, "map", "odom", 0, 0.3)
    assert exc.value.reason == "unavailable"
    with pytest.raises(FrameError, match="not transformed"):
        safe_lookup(NoTransformSource(), "map", "odom", 0, 0.3)


def test_empty_frame_is_invalid() -> None:
    with pytest.raises(FrameError) as exc:
        safe_lookup(_tree(), "map", " ", 0, 0.3)
    assert exc.value.reason == "invalid"


def test_stamped_transform_is_used_when_there() -> None:
    res = safe_lookup(_tree(), "map", "odom", 1 * S, 0.3)
    assert not res.fell_back and res.transform.x == 1.0


def test_falls_back_to_the_latest_within_the_tolerance() -> None:
    # stamp 0.2 s after the newest map->odom sample: tf2 would extrapolate; latest is used
    res = safe_lookup(_tree(), "map", "odom", 2 * S + S // 5, 0.3)
    assert res.fell_back
    assert res.transform.x == 3.0 and res.transform.stamp_ns == 2 * S
    assert "'map' -> 'odom'" in res.detail


def test_beyond_the_tolerance_is_a_stale_error_naming_both_frames() -> None:
    with pytest.raises(FrameError) as exc:
        safe_lookup(_tree(), "map", "odom", 2 * S + S // 2, 0.3)
    err = exc.value
    assert err.reason == "stale" and (err.target, err.source) == ("map", "odom")
    assert "0.500 s from the stamp" in str(err) and "transform_tolerance 0.3 s" in str(err)
    # a stamp far before the history is as stale as one after it
    with pytest.raises(FrameError, match="stale"):
        safe_lookup(_tree(), "map", "odom", S // 10, 0.3)


def test_unstamped_data_takes_the_latest_without_a_fallback() -> None:
    res = safe_lookup(_tree(), "map", "odom", 0, 0.0)
    assert not res.fell_back and res.transform.x == 3.0


def test_static_transforms_never_go_stale() -> None:
    res = safe_lookup(_tree(), "odom", "base_link", 10**15, 0.0)
    assert not res.fell_back and res.transform.x == 0.5


def test_unknown_frame_reports_both_reasons() -> None:
    with pytest.raises(FrameError) as exc:
        safe_lookup(_tree(), "map", "camera", 1 * S, 0.3)
    assert exc.value.reason == "lookup"
    assert "at the stamp" in str(exc.value) and "latest" in str(exc.value)


# ------------------------------------------------------------------ FrameTransformer


def test_transformer_counts_errors_and_fallbacks() -> None:
    tr = FrameTransformer(_tree(), "/map", 0.3)
    assert tr.target == "map"
    assert tr.lookup("odom", 1 * S).transform.x == 1.0
    assert tr.lookup("odom", 2 * S + S // 10).fell_back
    for _ in range(2):
        with pytest.raises(FrameError):
            tr.lookup("camera", 1 * S)
    assert tr.counts() == {"errors": 2, "fallbacks": 1}
    assert tr.errors[("camera", "lookup")] == 2 and tr.fallbacks["odom"] == 1


def test_transformer_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError):
        FrameTransformer(None, "", 0.3)
    with pytest.raises(ValueError):
        FrameTransformer(None, "map", -1.0)


def test_transformer_moves_poses_and_points() -> None:
    tr = FrameTransformer(_tree(), "map", 0.3)
    pose, res = tr.pose("odom", 2 * S, 1.0, 0.0, 0.0)  # odom at (3, 0), yaw 90 deg
    assert pose == pytest.approx((3.0, 1.0, math.pi / 2)) and not res.fell_back
    pts, _ = tr.points("/map", 2 * S, np.array([[1.0, 2.0]]))
    np.testing.assert_allclose(pts, [[1.0, 2.0]])
    with pytest.raises(FrameError):
        tr.points("nowhere", 0, np.zeros((3, 2)))
