"""sngnn_ros.ros.tf_source over a stand-in tf2_ros (tf2_ros is not on PyPI) and real messages."""

from __future__ import annotations

import math

import pytest
import standins
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
from sngnn_ros.msg_adapters import AdapterError
from sngnn_ros.msg_adapters.transforms import (
    transform2d_to_transform_stamped,
    transform_stamped_to_2d,
)
from std_msgs.msg import Header

from sngnn_ros.estimator.frames import FrameError, FrameTransformer, Transform2D
from sngnn_ros.ros import tf_source
from sngnn_ros.ros.tf_source import (
    Tf2TransformSource,
    Tf2Unavailable,
    open_transform_source,
    tf2_available,
)

S = 1_000_000_000


def _ts(parent: str, child: str, x: float, y: float, yaw: float, sec: int) -> TransformStamped:
    return TransformStamped(
        header=Header(frame_id=parent, stamp=Time(sec=sec, nanosec=0)),
        child_frame_id=child,
        transform=Transform(translation=Vector3(x=x, y=y, z=1.5),
                            rotation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                w=math.cos(yaw / 2))))


def test_transform_stamped_round_trip() -> None:
    msg = _ts("map", "odom", 1.0, -2.0, 0.75, 3)
    t = transform_stamped_to_2d(msg)
    assert (t.x, t.y, t.stamp_ns) == (1.0, -2.0, 3 * S)
    assert t.yaw == pytest.approx(0.75)
    back = transform2d_to_transform_stamped(t, "/map", "odom")
    assert back.header.frame_id == "map" and back.child_frame_id == "odom"
    again = transform_stamped_to_2d(back)
    assert (again.x, again.y, again.yaw, again.stamp_ns) == pytest.approx(
        (t.x, t.y, t.yaw, t.stamp_ns))


def test_bad_transform_stamped_is_an_adapter_error() -> None:
    msg = _ts("map", "odom", 1.0, 0.0, 0.0, 0)
    msg.transform.rotation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    with pytest.raises(AdapterError, match="'map' -> 'odom'"):
        transform_stamped_to_2d(msg)


def test_without_tf2_ros(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(__import__("sys").modules, "tf2_ros", None)
    assert not tf2_available()
    assert open_transform_source(object(), required=False) is None
    with pytest.raises(Tf2Unavailable, match="tf2_ros"):
        open_transform_source(object(), required=True)


def test_open_builds_a_buffer_and_a_listener_on_the_node(monkeypatch: pytest.MonkeyPatch) -> None:
    standins.install_tf2_ros(monkeypatch)
    assert tf2_available()
    node = object()
    src = open_transform_source(node, required=True, cache_s=5.0)
    assert isinstance(src, Tf2TransformSource)
    assert isinstance(src.buffer, standins.Buffer) and src.buffer.node is node
    assert src.buffer.cache_time.nanoseconds == 5 * S
    assert src.listener.buffer is src.buffer and src.listener.node is node


def _source(monkeypatch: pytest.MonkeyPatch) -> Tf2TransformSource:
    standins.install_tf2_ros(monkeypatch)
    buf = standins.Buffer()
    buf.set_transform(_ts("map", "odom", 1.0, 0.0, 0.0, 1), "test")
    buf.set_transform(_ts("map", "odom", 2.0, 0.0, math.pi / 2, 2), "test")
    buf.set_transform(_ts("world", "robot2", 0.0, 0.0, 0.0, 2), "test")
    return Tf2TransformSource(None, buffer=buf)


def test_lookup_passes_normalised_frames_time_and_zero_timeout(
        monkeypatch: pytest.MonkeyPatch) -> None:
    src = _source(monkeypatch)
    t = src.lookup("/map", "/odom", 1 * S)
    assert (t.x, t.stamp_ns) == (1.0, 1 * S)
    assert src.buffer.calls[-1] == ("map", "odom", 1 * S, 0)
    latest = src.lookup("map", "odom", 0)
    assert latest.x == 2.0 and latest.yaw == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("target, source, stamp, reason", [
    ("map", "camera", 0, "lookup"),
    ("map", "robot2", 0, "connectivity"),
    ("map", "odom", 7 * S, "extrapolation"),
])
def test_every_tf2_exception_becomes_a_frame_error(monkeypatch: pytest.MonkeyPatch, target: str,
                                                   source: str, stamp: int, reason: str) -> None:
    src = _source(monkeypatch)
    with pytest.raises(FrameError) as exc:
        src.lookup(target, source, stamp)
    assert exc.value.reason == reason
    assert (exc.value.target, exc.value.source) == (target, source)
    assert f"'{source}'" in str(exc.value) and f"'{target}'" in str(exc.value)


def test_other_transform_exceptions_are_caught_too(monkeypatch: pytest.MonkeyPatch) -> None:
    src = _source(monkeypatch)

    def boom(*args: object) -> None:
        raise standins.InvalidArgumentException("bad")

    monkeypatch.setattr(src.buffer, "lookup_transform", boom)
    with pytest.raises(FrameError, match="InvalidArgumentException"):
        src.lookup("map", "odom", 0)


def test_safe_lookup_falls_back_over_tf2(monkeypatch: pytest.MonkeyPatch) -> None:
    src = _source(monkeypatch)
    tr = FrameTransformer(src, "map", 0.3)
    res = tr.lookup("odom", 2 * S + S // 10)  # not in the buffer: latest, 0.1 s away
    assert res.fell_back and res.transform.x == 2.0
    assert res.transform == Transform2D(2.0, 0.0, res.transform.yaw, 2 * S)
    with pytest.raises(FrameError, match="stale"):
        tr.lookup("odom", 3 * S)
    assert tr.counts() == {"errors": 1, "fallbacks": 1}


def test_tf_source_module_imports_no_tf2_at_import_time() -> None:
    assert "tf2_ros" not in vars(tf_source)
