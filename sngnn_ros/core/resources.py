"""Finding the files installed with the package (the shipped model, the demo scene)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE = "sngnn_ros"
DEFAULT_MODEL = "sngnn_gat.pt"
DEFAULT_SCENE = "default_scene.json"


class ResourceError(FileNotFoundError):
    """An installed resource could not be found; the message lists where it looked."""


def _share_dirs() -> list[Path]:
    dirs: list[Path] = []
    try:  # a ROS install: the ament index knows the package's prefix
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            dirs.append(Path(get_package_share_directory(PACKAGE)))
        except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset
            pass
    except ImportError:
        pass
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share" / PACKAGE)
    dirs.append(Path(sys.prefix) / "share" / PACKAGE)  # pip install into a venv
    dirs.append(Path(__file__).resolve().parents[2])  # a source checkout: sngnn_ros/core/..
    seen, out = set(), []
    for d in dirs:
        if d not in seen:
            seen.add(d)
            out.append(d)
    return out


def find_resource(kind: str, name: str) -> Path:
    """Path of share/sngnn_ros/<kind>/<name>, or a `ResourceError` naming the places tried."""
    tried = []
    for d in _share_dirs():
        p = d / kind / name
        if p.is_file():
            return p
        tried.append(str(p))
    raise ResourceError(f"{kind}/{name} not found; looked in: " + ", ".join(tried))


def default_model_path() -> Path:
    """The shipped model, or the file named by the SNGNN_MODEL environment variable."""
    env = os.environ.get("SNGNN_MODEL")
    if env:
        return Path(env)
    return find_resource("models", DEFAULT_MODEL)


def default_scene_path() -> Path:
    return find_resource("scenes", DEFAULT_SCENE)


def find_message_definition(package: str, type_name: str) -> Path:
    """The .msg file of ``package/msg/type_name`` shipped for bags that carry no definitions
    (installed as share/sngnn_ros/msg/<package>/<type>.msg; in a source checkout,
    tools/<package>/msg/); a `ResourceError` naming the places tried."""
    name = f"{type_name}.msg"
    try:
        return find_resource("msg", f"{package}/{name}")
    except ResourceError as exc:
        source = Path(__file__).resolve().parents[2] / "tools" / package / "msg" / name
        if source.is_file():
            return source
        raise ResourceError(f"{exc}, {source}") from None
