"""MAVROS's message and service classes (``mavros_msgs``, ROS 1), generated with genpy.

mavros_msgs is not packaged by Debian. This repository ships the part of it the ROS plug uses as a
catkin package, ``uavland/backends/ros/share/mavros_msgs`` (package.xml, ``msg/State.msg``,
``msg/PositionTarget.msg``, ``srv/SetMode.srv``, ``srv/CommandBool.srv``): MAVROS's own definition
text, copied verbatim from mavlink/mavros ``mavros_msgs/msg/*.msg`` and ``mavros_msgs/srv/*.srv``
(ROS 1, master branch). A ROS 1 connection is accepted only when both ends agree on the type's MD5
sum, which genmsg computes from the fields and constants of this text: so the text, not a re-typed
approximation of it, is the one source of truth, and ``tests/test_ros_msgs.py`` checks the sums
against those of a real MAVROS build.

Two uses of the same generated code (genpy's, exactly as ``catkin_make`` writes it):
- in this process, at import: ``from uavland.backends.ros.mavros_msgs import State, PositionTarget, SetMode,
  CommandBool``;
- for ROS's own tools (``rostopic echo``, ``rosservice call``, ``rosmsg show``), which run on the
  system Python and import ``mavros_msgs.msg`` / ``mavros_msgs.srv``: ``write_python_package(dir)``
  writes those modules, and ``uavland ros env`` prints the ROS_PACKAGE_PATH and PYTHONPATH that
  make them and the package found (docs/ros.md, "ROS's tools").
"""

from __future__ import annotations

import types
from pathlib import Path

from uavland.backends.ros import require_ros

PACKAGE = "mavros_msgs"
#: The catkin package's folder; its parent is what goes on ROS_PACKAGE_PATH.
PACKAGE_DIR = Path(__file__).resolve().parent / "share" / PACKAGE
MESSAGES = ("State", "PositionTarget")
SERVICES = ("SetMode", "CommandBool")


def definition(kind: str, name: str) -> str:
    """The definition text of ``mavros_msgs/<name>``, ``kind`` "msg" or "srv"."""
    return (PACKAGE_DIR / kind / f"{name}.{kind}").read_text()


def _dependencies():
    """The installed classes of the types MAVROS's definitions refer to (Debian ships them)."""
    from geometry_msgs.msg import Point, Vector3
    from std_msgs.msg import Header

    return [Header, Point, Vector3]


def generated_modules() -> dict[tuple[str, str], str]:
    """genpy's module text for each type, keyed ("msg" | "srv", name), as ``catkin_make`` makes it."""
    require_ros()
    import genmsg
    import genmsg.msg_loader
    from genpy.generator import msg_generator, srv_generator

    context = genmsg.MsgContext.create_default()
    for cls in _dependencies():
        spec = genmsg.msg_loader.load_msg_from_string(context, cls._full_text, cls._type)
        context.register(cls._type, spec)
    modules = {}
    for name in MESSAGES:
        spec = genmsg.msg_loader.load_msg_from_string(context, definition("msg", name), f"{PACKAGE}/{name}")
        context.register(spec.full_name, spec)
        modules["msg", name] = "\n".join(msg_generator(context, spec, {}))
    for name in SERVICES:
        spec = genmsg.msg_loader.load_srv_from_string(context, definition("srv", name), f"{PACKAGE}/{name}")
        modules["srv", name] = "\n".join(srv_generator(context, spec, {}))
    return modules


def write_python_package(root: Path) -> Path:
    """Write ``root/mavros_msgs/{msg,srv}/`` as catkin's devel space holds them; return ``root``,
    the folder to put on PYTHONPATH. Files are replaced, so a rerun after an upgrade is current."""
    root = Path(root)
    package = root / PACKAGE
    package.mkdir(parents=True, exist_ok=True)
    (package / "__init__.py").write_text("")
    modules = generated_modules()
    for kind in ("msg", "srv"):
        folder = package / kind
        folder.mkdir(exist_ok=True)
        names = [name for k, name in modules if k == kind]
        for name in names:
            (folder / f"_{name}.py").write_text(modules[kind, name] + "\n")
        (folder / "__init__.py").write_text("".join(f"from ._{name} import *\n" for name in names))
    return root


def _load() -> dict[str, type]:
    """The generated classes, executed in this process."""
    classes: dict[str, type] = {}
    for (kind, name), code in generated_modules().items():
        module = types.ModuleType(f"{__name__}._{name}")
        exec(compile(code, f"<genpy {PACKAGE}/{kind}/{name}>", "exec"), module.__dict__)  # noqa: S102
        for attr in (name, f"{name}Request", f"{name}Response"):
            if attr in module.__dict__:
                cls = module.__dict__[attr]
                cls.__module__ = __name__
                classes[attr] = cls
    return classes


globals().update(_load())

__all__ = [  # noqa: F822 (generated above)
    "State", "PositionTarget", "SetMode", "SetModeRequest", "SetModeResponse",
    "CommandBool", "CommandBoolRequest", "CommandBoolResponse",
]  # fmt: skip
