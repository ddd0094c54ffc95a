"""`sngnn bag` (issue 46): recorded bags in, the node's costmaps out, without ROS.

The bags are written with rosbags (`sngnn_ros.offline.bag.synth`) from the test
fixture's SocNav1 scenes: their people walking the way they face, their room on
``/room``, the robot on ``/tf`` (``map -> odom`` static, ``odom -> base_link`` at
20 Hz), in both storage formats. The command runs in this process (`cli.main`),
on a small grid so that each run takes a second or two; the one run without any
ROS package importable is a subprocess. The comparison with the installed node
over DDS is test_bag_dds.py.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import subprocess
import sys
import textwrap
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from sngnn_ros.msg_adapters.occupancy_grid import costmap_to_occupancy_grid  # noqa: E402

from sngnn_ros.cli import main  # noqa: E402
from sngnn_ros.core.costmap import Costmap, GridGeometry  # noqa: E402
from sngnn_ros.core.scene import read_socnav1  # noqa: E402
from sngnn_ros.offline.bag import replay as replay_module  # noqa: E402
from sngnn_ros.offline.bag.options import OptionError, bag_config, remap  # noqa: E402
from sngnn_ros.offline.bag.synth import Recording, write_bag  # noqa: E402
from sngnn_ros.offline.bag.types import RosbagsClasses, bag_typestore  # noqa: E402

FIXTURE = Path(__file__).resolve().parent / "data" / "socnav1_fixture.json"
LAYOUT = Path(__file__).resolve().parents[1] / "config" / "foxglove_bag_layout.json"
#: a small, fast map (the defaults are measured by tools/bag_bench.py)
FAST = ["-p", "global_frame:=map", "-p", "robot_pose_source:=tf", "-p", "grid_width_m:=4.0",
        "-p", "grid_mode:=robot", "-p", "grid_height_m:=4.0", "-p", "resolution:=0.2", "--quiet"]
MAP_TOPICS = ("/social_costmap", "/compliance", "/social_markers")


def _scene_with_people(n: int):
    return next(s.scene for s in read_socnav1(FIXTURE) if len(s.scene.humans) >= n)


@pytest.fixture(scope="module")
def recording() -> Recording:
    """A fixture scene with at least three people, walking at 0.6 m/s for 3 s."""
    return Recording.of_scene(_scene_with_people(3), duration_s=3.0)


@pytest.fixture(scope="module")
def bags(tmp_path_factory, recording) -> dict[str, Path]:
    """The recording in both storage formats (each the storage file itself)."""
    root = tmp_path_factory.mktemp("bags")
    return {fmt: write_bag(root / fmt, recording, fmt) for fmt in ("mcap", "sqlite3")}


def run_bag(bag: Path, out: Path, *extra: str) -> int:
    return main(["bag", str(bag), "-o", str(out), *FAST, *extra])


def topics_of(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """topic -> [(log time, raw bytes)] of an MCAP."""
    out: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    with Reader(path) as r:
        for conn, t, raw in r.messages():
            out[conn.topic].append((t, bytes(raw)))
    return out


def costmaps(path: Path) -> list[tuple[int, np.ndarray]]:
    """(header stamp [ns], cost grid) of every /social_costmap in an MCAP."""
    store = bag_typestore()
    out = []
    for _t, raw in topics_of(path)["/social_costmap"]:
        m = store.deserialize_cdr(raw, "nav_msgs/msg/OccupancyGrid")
        stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        out.append((stamp, np.asarray(m.data).reshape(m.info.height, m.info.width)))
    return out


def digest(path: Path, topics=MAP_TOPICS) -> dict[str, str]:
    got = topics_of(path)
    return {t: hashlib.sha256(b"".join(raw for _, raw in got[t])).hexdigest() for t in topics}


# ------------------------------------------------------------------ what comes out
def test_a_bag_gives_the_node_topics_and_the_inputs_copied(bags, tmp_path, recording):
    out = tmp_path / "out.mcap"
    assert run_bag(bags["mcap"], out) == 0
    got = topics_of(out)
    for topic in (*MAP_TOPICS, "/diagnostics", "/people", "/tf", "/tf_static", "/room"):
        assert got[topic], topic
    maps = len(got["/compliance"])  # 5 Hz over 3 s of bag, the first map at the start
    assert 14 <= maps <= 17
    assert len(got["/social_costmap"]) == maps + 1  # the placeholder of activation first
    assert len(got["/diagnostics"]) in (3, 4)  # 1 Hz
    stamps = [s for s, _ in costmaps(out)]
    assert stamps == sorted(stamps) and stamps[0] == recording.t0_ns
    made = [grid for _, grid in costmaps(out)[1:]]
    assert all(g.max() > 30 for g in made)  # people near the robot cost
    assert not list(tmp_path.glob(".*partial*"))


def test_the_output_mcap_is_a_rosbag2_file_with_definitions(bags, tmp_path):
    """rosbags reads it back as a rosbag2 MCAP (what `ros2 bag info` reads), with a
    ros2msg definition for every topic (what Foxglove decodes with)."""
    out = tmp_path / "out.mcap"
    assert run_bag(bags["sqlite3"], out) == 0
    with Reader(out) as r:
        assert all(c.msgdef.data for c in r.connections)
        qos = {c.topic: c.ext.offered_qos_profiles[0].durability.name for c in r.connections
               if c.topic in ("/social_costmap", "/compliance")}
    assert qos == {"/social_costmap": "TRANSIENT_LOCAL", "/compliance": "VOLATILE"}
    assert out.read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_both_storage_formats_give_the_same_maps(bags, tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    assert run_bag(bags["mcap"], a) == 0 and run_bag(bags["sqlite3"], b) == 0
    assert digest(a) == digest(b)


def test_same_bag_same_file_and_jobs_change_nothing(bags, tmp_path):
    """Two runs, and --jobs 1 against --jobs 2 (worker processes), give byte-identical
    costmap, compliance and marker messages (/diagnostics keeps its timings)."""
    runs = [tmp_path / f"{k}.mcap" for k in range(3)]
    for out, jobs in zip(runs, ("1", "1", "2"), strict=True):
        assert run_bag(bags["mcap"], out, "--jobs", jobs) == 0
    first = digest(runs[0])
    assert digest(runs[1]) == first and digest(runs[2]) == first


@pytest.mark.parametrize("people_type", ["pose_array", "people_msgs", "detection3d", "hri"])
def test_every_people_type_is_read(people_type, tmp_path, recording, capsys):
    bag = write_bag(tmp_path / "bag", replace(recording, people_type=people_type), "mcap")
    out = tmp_path / "out.mcap"
    assert run_bag(bag, out, "-p", f"people_type:={people_type}", "--json") == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["most_people"] == len(recording.walkers)
    assert result["maps"] >= 14 and not result["rejected"]


def test_a_db3_without_definitions_takes_the_shipped_ones(tmp_path, recording, capsys):
    """people_msgs from tools/people_msgs/msg when the bag carries no definitions; the
    output MCAP carries them, so Foxglove can show the tracks."""
    bag = write_bag(tmp_path / "bag", replace(recording, people_type="people_msgs"),
                    "sqlite3")
    with sqlite3.connect(bag) as db:
        db.execute("DELETE FROM message_definitions")
    with Reader(bag) as r:
        assert not any(c.msgdef.data for c in r.connections)
    out = tmp_path / "out.mcap"
    assert run_bag(bag, out, "-p", "people_type:=people_msgs", "--json") == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["most_people"] == len(recording.walkers)
    with Reader(out) as r:
        people = next(c for c in r.connections if c.topic == "/people")
    assert "Person[] people" in people.msgdef.data


def test_remapped_topics_are_read(tmp_path, recording):
    bag = write_bag(tmp_path / "bag", recording, "mcap")
    moved = tmp_path / "moved"
    store = bag_typestore()
    with Reader(bag) as r, Writer(moved, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for c, t, raw in r.messages():
            topic = "/tracker/people" if c.topic == "/people" else c.topic
            if topic not in conns:
                conns[topic] = w.add_connection(topic, c.msgtype, typestore=store)
            w.write(conns[topic], t, raw)
    out = tmp_path / "out.mcap"
    assert run_bag(moved / "moved.mcap", out, "-r", "people:=/tracker/people",
                   "-r", "social_costmap:=/social/map") == 0
    got = topics_of(out)
    assert got["/social/map"] and "/social_costmap" not in got


def test_room_from_the_bags_map(tmp_path, recording):
    """room_source map: the room the robot is in, derived from the bag's /map (at once,
    on the replay's thread); cells beyond its walls are unknown."""
    store = bag_typestore()
    grid = GridGeometry(-6.0, -6.0, 0.05, 240, 240)
    cells = np.full((240, 240), 100, np.int8)
    cells[40:200, 40:200] = 0  # a free 8 m x 8 m room inside 1 m thick walls
    walls = Costmap(grid, np.zeros(cells.shape, np.float32), cells, np.ones(cells.shape, bool))
    msg = costmap_to_occupancy_grid(walls, "map", recording.t0_ns, RosbagsClasses(store))
    bag = write_bag(tmp_path / "bag", recording, "mcap",
                    extra=[(recording.t0_ns, "/map", "nav_msgs/msg/OccupancyGrid", msg)])
    out = tmp_path / "out.mcap"
    assert run_bag(bag, out, "-p", "room_source:=map", "-p", "grid_width_m:=10.0",
                   "-p", "grid_height_m:=10.0") == 0
    last = costmaps(out)[-1][1]
    assert (last == -1).any() and (last >= 0).mean() > 0.5


def test_the_summary_picture(bags, tmp_path):
    png = tmp_path / "summary.png"
    assert run_bag(bags["mcap"], tmp_path / "out.mcap", "--summary", str(png)) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_the_foxglove_layout_names_the_topics_written():
    text = LAYOUT.read_text()
    json.loads(text)
    for topic in ("/social_costmap", "/social_markers", "/compliance"):
        assert topic in text


# ----------------------------------------------------------------------- bad input
def _fails(capsys, bag: Path, out: Path, *extra: str) -> str:
    assert run_bag(bag, out, *extra) == 1
    assert not out.exists() and not list(out.parent.glob(f".{out.name}.partial*"))
    return capsys.readouterr().err


def test_a_missing_topic_names_the_bags_topics(bags, tmp_path, capsys):
    err = _fails(capsys, bags["mcap"], tmp_path / "out.mcap", "-r", "people:=/nobody")
    assert "no topic /nobody" in err and "/people (geometry_msgs/msg/PoseArray)" in err


def test_a_topic_of_another_type_is_an_error(bags, tmp_path, capsys):
    err = _fails(capsys, bags["mcap"], tmp_path / "out.mcap", "-p", "people_type:=people_msgs")
    assert "/people" in err and "is geometry_msgs/msg/PoseArray" in err


def test_an_unknown_message_type_is_an_error(tmp_path, recording, capsys):
    """A bag whose people topic has a type that neither the bag nor this package defines."""
    bag = write_bag(tmp_path / "bag", recording, "sqlite3")
    with sqlite3.connect(bag) as db:
        db.execute("UPDATE topics SET type = 'my_msgs/msg/Crowd' WHERE name = '/people'")
        db.execute("DELETE FROM message_definitions")
    err = _fails(capsys, bag, tmp_path / "out.mcap", "-r", "people:=/people", "-p",
                 "people_type:=pose_array")
    assert "my_msgs/msg/Crowd" in err


@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_a_truncated_or_corrupt_bag_is_an_error(bags, tmp_path, capsys, damage):
    data = bags["mcap"].read_bytes()
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data[: len(data) // 2] if damage == "truncated"
                    else data[:64] + os.urandom(len(data) - 64))
    err = _fails(capsys, bad, tmp_path / "out.mcap")
    assert "sngnn bag: error:" in err and ("truncated" in err or "corrupt" in err)


def test_a_corrupt_db3_is_an_error(tmp_path, capsys):
    bad = tmp_path / "bad.db3"
    bad.write_bytes(b"SQLite format 3\x00" + os.urandom(4000))
    assert "sngnn bag: error:" in _fails(capsys, bad, tmp_path / "out.mcap")


def test_stamps_that_jump_back_are_refused_with_a_warning(tmp_path, recording, capsys):
    """People stamped 30 s back in the middle of the bag: refused as stale (the node's
    rule); the run goes on and says how many."""
    bag = write_bag(tmp_path / "bag", recording, "sqlite3")
    with sqlite3.connect(bag) as db:  # the header stamp is in the CDR: rewrite its seconds
        rows = db.execute("SELECT m.id, m.data, m.timestamp FROM messages m JOIN topics t ON "
                          "m.topic_id = t.id WHERE t.name = '/people'").fetchall()
        for mid, data, t in rows:
            if t >= recording.t0_ns + 10**9:
                sec = int.from_bytes(data[4:8], "little") - 30
                db.execute("UPDATE messages SET data = ? WHERE id = ?",
                           (data[:4] + sec.to_bytes(4, "little") + data[8:], mid))
    out = tmp_path / "out.mcap"
    assert run_bag(bag, out) == 0 and out.exists()
    err = capsys.readouterr().err
    assert "people/stale refused" in err and "stale by 30" in err


def test_a_bag_without_people_is_an_error(tmp_path, recording, capsys):
    bag = write_bag(tmp_path / "bag", replace(recording, gaps=((-1.0, 99.0),)), "mcap")
    err = _fails(capsys, bag, tmp_path / "out.mcap")
    assert "no topic /people" in err


def test_people_messages_without_anybody_give_a_warning(tmp_path, recording, capsys):
    bag = write_bag(tmp_path / "bag", replace(recording, walkers=()), "mcap")
    assert run_bag(bag, tmp_path / "out.mcap") == 0
    assert "no person in any message of /people" in capsys.readouterr().err


def test_bad_parameters_are_refused():
    with pytest.raises(OptionError, match="rate_hz"):
        bag_config(["rate_hz:=0"])
    with pytest.raises(OptionError, match="unknown parameter"):
        bag_config(["no_such:=1"])
    with pytest.raises(OptionError, match="NAME:=VALUE"):
        bag_config(["rate_hz=5"])
    assert bag_config(["rate_hz:=5"]).rate_hz == 5.0  # an integer for a double: taken
    assert bag_config().markers  # on by default here
    assert remap(["people:=/tracker/people"]) == {"/people": "/tracker/people"}


def test_a_params_file_is_read(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("sngnn_estimator:\n  ros__parameters:\n    rate_hz: 2.0\n    markers: false\n")
    cfg = bag_config(["resolution:=0.1"], [f])
    assert (cfg.rate_hz, cfg.markers, cfg.resolution) == (2.0, False, 0.1)
    repo_defaults = Path(__file__).resolve().parents[1] / "config" / "estimator.yaml"
    assert bag_config([], [repo_defaults]).rate_hz == 5.0
    f.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n    typo_hz: 3.0\n")
    notes: list[str] = []
    assert bag_config(["use_sim_time:=true"], [f], notes).rate_hz == 5.0
    assert len(notes) == 1 and "typo_hz is not a parameter of the node" in notes[0]


def test_ctrl_c_leaves_nothing_behind(bags, tmp_path, monkeypatch, capsys):
    def interrupted(self, item, result):
        raise KeyboardInterrupt

    monkeypatch.setattr(replay_module.Replay, "map_messages", interrupted)
    out = tmp_path / "out.mcap"
    assert run_bag(bags["mcap"], out) == 130
    assert not out.exists() and not list(tmp_path.glob(".*"))
    assert "not written" in capsys.readouterr().err


def test_the_node_never_imports_the_bag_tool(tmp_path):
    probe = "import sys, sngnn_ros.ros.node; print(sorted(m for m in sys.modules " \
            "if m.split('.')[0] in ('rosbags', 'tqdm') or m.startswith('sngnn_ros.offline')))"
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         cwd=tmp_path, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip().splitlines()[-1] == "[]"


# -------------------------------------------------------------------------- no ROS
def test_it_runs_with_no_ros_package_importable(bags, tmp_path):
    """rclpy and every message package made unimportable (as on a laptop without ROS):
    the bag is read and the MCAP written all the same."""
    block = tmp_path / "block"
    block.mkdir()
    (block / "sitecustomize.py").write_text(textwrap.dedent("""
        import importlib.abc, sys
        ROS = ("rclpy", "rosidl_runtime_py", "rcl_interfaces", "builtin_interfaces",
               "sngnn_interfaces", "tf2_ros", "ament_index_python")
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path, target=None):
                top = name.split(".")[0]
                if top in ROS or top.endswith("_msgs"):
                    raise ImportError(f"no ROS here: {name}")
        sys.meta_path.insert(0, Block())
    """))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    env["PYTHONPATH"] = str(block)
    out = tmp_path / "out.mcap"
    probe = ("import sys; from sngnn_ros.cli import main; rc = main(sys.argv[1:]); "
             "assert not [m for m in sys.modules if m.split('.')[0] == 'rclpy'], 'rclpy'; "
             "raise SystemExit(rc)")
    res = subprocess.run([sys.executable, "-c", probe, "bag", str(bags["mcap"]), "-o",
                          str(out), *FAST, "--jobs", "1"], capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert topics_of(out)["/social_costmap"]
