"""ROS 2 message definitions as rosbag2 stores them in MCAP schemas, and message classes by type name.

rosbag2 (``LocalMessageDefinitionSource``) writes the root ``.msg`` text followed, for every
dependency not written yet (depth first, each level in sorted order), by
``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + text``. The same layout is produced here so that
``ros2 bag``, Foxglove, mcap-ros2-support and rosbags can decode the recorded bytes.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import sys
from functools import cache
from pathlib import Path

from rcm_surgery.recording.errors import BagError

DELIMITER = "=" * 80 + "\n"
PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)
_FIELD_TYPE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*){0,2})")


def split_type(type_name: str) -> tuple[str, str, str]:
    """("pkg", "msg", "Type") of "pkg/msg/Type" or "pkg/Type"."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise BagError(f"not a ROS interface type name: {type_name!r} (expected pkg/msg/Type)")


def share_directories(package: str) -> list[Path]:
    """Candidate share/<package> directories: the ament index, this interpreter's prefix, the Python package's prefix.

    The PyPI ROS wheels install interface files under ``sys.prefix/share/<pkg>`` without an
    ament index; a ROS installation has both.
    """
    candidates: list[Path] = []
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import get_package_share_directory

            candidates.append(Path(get_package_share_directory(package)))
        except Exception:
            pass
    candidates.append(Path(sys.prefix) / "share" / package)
    try:
        module = importlib.import_module(package)
        for location in getattr(module, "__path__", []):
            # <prefix>/lib/pythonX.Y/site-packages/<pkg> -> <prefix>/share/<pkg>
            candidates.append(Path(location).resolve().parents[3] / "share" / package)
    except (ImportError, IndexError):
        pass
    return list(dict.fromkeys(candidates))


def interface_file(type_name: str, suffix: str = ".msg") -> Path:
    """The installed interface file (``.msg``, ``.json``, ...) of a type."""
    package, kind, name = split_type(type_name)
    for share in share_directories(package):
        path = share / kind / f"{name}{suffix}"
        if path.is_file():
            return path
    raise BagError(f"no {suffix} file for {type_name} (is the package {package!r} installed?)")


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text as "pkg/Type", sorted (rosbag2's std::set order)."""
    found: set[str] = set()
    for raw_line in text.splitlines():
        line = raw_line.split("#", 1)[0].strip()
        if not line:
            continue
        match = _FIELD_TYPE.match(line)
        if match is None:
            continue
        base = match.group(1)
        if base in PRIMITIVES:
            continue
        parts = base.split("/")
        if len(parts) == 1:
            found.add(f"{package}/{base}")
        elif len(parts) == 3:  # pkg/msg/Type: rosbag2 names dependencies pkg/Type
            found.add(f"{parts[0]}/{parts[2]}")
        else:
            found.add(base)
    return sorted(found)


@cache
def _msg_text(type_name: str) -> str:
    return interface_file(type_name, ".msg").read_text(encoding="utf-8")


@cache
def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a message type, dependencies included (rosbag2's layout)."""
    seen: set[str] = set()

    def expand(name: str, depth: int) -> str:
        if depth > 50:
            raise BagError(f"message definition of {type_name} nests too deep")
        text = _msg_text(name)
        for dependency in msg_dependencies(text, split_type(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                text += "\n" + DELIMITER + f"MSG: {dependency}\n" + expand(dependency, depth + 1)
        return text

    return expand(type_name, 0)


@cache
def type_description_hash(type_name: str) -> str:
    """The RIHS01 type hash from the type's installed ``.json`` description, "" if there is none."""
    try:
        data = json.loads(interface_file(type_name, ".json").read_text(encoding="utf-8"))
    except (BagError, ValueError):
        return ""
    full_name = "/".join(split_type(type_name))
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full_name:
            return str(entry.get("hash_string", ""))
    return ""


def message_class(type_name: str) -> type:
    """The generated Python class of "pkg/msg/Type" (imports ``pkg.msg``; needs no running ROS)."""
    package, kind, name = split_type(type_name)
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f"message type {type_name} is not installed: {exc}") from exc
