"""Which experiment and scene a run used: explicit files, the run folder's copies, or config/."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from rcm_surgery.analysis.errors import AnalysisError
from rcm_surgery.analysis.load import Event
from rcm_surgery.config import config_path, load_yaml
from rcm_surgery.scenario.experiment import load_experiment
from rcm_surgery.scenario.scene import incision_point

EXPERIMENT_FILE = "experiment.yaml"
SCENE_FILE = "scene.yaml"


@dataclass(frozen=True)
class ExperimentInfo:
    name: str
    source: str  # the file (or config name) it was read from
    intervals: tuple[tuple[str, float, float], ...]  # (label, from, to) s after the operative switch


@dataclass(frozen=True)
class SceneInfo:
    source: str
    incision: np.ndarray | None  # the true incision point (m), None if the scene has none


def _load_experiment(name: str) -> ExperimentInfo:
    try:
        experiment = load_experiment(name)
    except (OSError, ValueError, KeyError, TypeError, yaml.YAMLError) as exc:
        raise AnalysisError(f"cannot load experiment {name}: {exc}") from exc
    return ExperimentInfo(experiment.name, name, experiment.intervals)


def recorded_experiment_name(events: tuple[Event, ...]) -> str | None:
    """The experiment the operator named in its events (hardware_id)."""
    return next((e.experiment for e in events if e.experiment), None)


def resolve_experiment(
    bag_dir: str | os.PathLike, explicit: str | None, events: tuple[Event, ...]
) -> ExperimentInfo | None:
    """``explicit`` (file or name), else <run folder>/experiment.yaml, else config/experiments/<events' name>.yaml.

    None when nothing names an experiment or the named one is not in config/ (no intervals then).
    """
    if explicit is not None:
        return _load_experiment(str(explicit))
    copy = Path(bag_dir).resolve().parent / EXPERIMENT_FILE
    if copy.is_file():
        return _load_experiment(str(copy))
    name = recorded_experiment_name(events)
    path = None if name is None else config_path(f"experiments/{name}.yaml")
    return _load_experiment(str(path)) if path is not None and path.is_file() else None


def resolve_scene(bag_dir: str | os.PathLike, explicit: str | None) -> SceneInfo:
    """``explicit``, else <run folder>/scene.yaml, else config/scene.yaml; only patient.incision is used."""
    if explicit is not None:
        path = Path(explicit)
    else:
        copy = Path(bag_dir).resolve().parent / SCENE_FILE
        path = copy if copy.is_file() else config_path(SCENE_FILE)
    try:
        return SceneInfo(str(path), incision_point(load_yaml(path)))
    except (OSError, ValueError, yaml.YAMLError) as exc:
        raise AnalysisError(f"cannot load scene {path}: {exc}") from exc
