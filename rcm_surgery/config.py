"""Where the project's configuration files are (config/ in the source tree or the ROS share directory)."""

from __future__ import annotations

import os
from pathlib import Path

import yaml

_SOURCE_CONFIG = Path(__file__).resolve().parents[1] / "config"


def config_dir() -> Path:
    """RCM_CONFIG_DIR if set, else config/ of the source tree, else share/rcm_surgery/config."""
    override = os.environ.get("RCM_CONFIG_DIR")
    if override:
        return Path(override)
    if _SOURCE_CONFIG.is_dir():
        return _SOURCE_CONFIG
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("rcm_surgery")) / "config"
    except Exception as exc:
        raise FileNotFoundError("rcm_surgery config directory not found; set RCM_CONFIG_DIR") from exc


def config_path(name: str | os.PathLike) -> Path:
    """An absolute path as is; a relative one inside the config directory."""
    path = Path(name)
    return path if path.is_absolute() or path.exists() else config_dir() / path


def load_yaml(name: str | os.PathLike) -> dict:
    """A YAML configuration file as a dict."""
    path = config_path(name)
    with open(path, encoding="utf-8") as handle:
        data = yaml.safe_load(handle)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    return data
