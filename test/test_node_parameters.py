"""Node parameters from outside: `scripts/<node>.sh --help` lists what the node declares, and
every key of a node's parameter file is a parameter that node declares (the file only overrides)."""

from __future__ import annotations

import importlib
import subprocess
from pathlib import Path

import pytest
import yaml

from rcm_surgery.ros.process import ProcessNode, node_help

ROOT = Path(__file__).resolve().parents[1]
NODES = {  # executable -> class (the executable's module is rcm_surgery.nodes.<executable>)
    "robot_driver": "RobotDriver",
    "trajectory_generator": "TrajectoryGeneratorNode",
    "impedance_controller": "ImpedanceControllerNode",
    "nullspace_controller": "NullspaceControllerNode",
    "operator": "OperatorNode",
    "camera": "CameraNode",
    "vision": "VisionNode",
    "calibrator": "CalibratorNode",
    "recorder": "RecorderNode",
    "replay": "ReplayNode",
    "minimal_controller": "MinimalController",
}
ROS_DECLARED = {"use_sim_time"}  # declared by rclpy itself


def node_class(executable: str) -> type[ProcessNode]:
    return getattr(importlib.import_module(f"rcm_surgery.nodes.{executable}"), NODES[executable])


def file_parameters(path: Path) -> dict[str, dict]:
    """Section (node name or /**) -> its ros__parameters."""
    content = yaml.safe_load(path.read_text(encoding="utf-8"))
    return {section: body.get("ros__parameters") or {} for section, body in content.items()}


def test_every_node_script_is_listed():
    scripts = {p.stem for p in (ROOT / "scripts").glob("*.sh")} - {"env", "run_node", "run_experiment", "setup", "test"}
    assert scripts <= set(NODES), scripts - set(NODES)


@pytest.mark.parametrize("executable", sorted(n for n in NODES if (ROOT / "config" / f"{n}.yaml").exists()))
def test_parameter_file_sets_only_declared_parameters_of_its_node(executable):
    declared = {spec.name for spec in node_class(executable).parameter_specs()} | ROS_DECLARED
    sections = file_parameters(ROOT / "config" / f"{executable}.yaml")
    assert set(sections) == {executable}, f"config/{executable}.yaml configures {set(sections)}"
    unknown = set(sections[executable]) - declared
    assert not unknown, f"config/{executable}.yaml sets parameters {executable} does not declare: {sorted(unknown)}"


def test_realtime_file_sets_only_parameters_some_control_node_declares():
    declared = set().union(*({s.name for s in node_class(n).parameter_specs()} for n in NODES))
    sections = file_parameters(ROOT / "config" / "realtime.yaml")
    assert set(sections) == {"/**"}
    assert set(sections["/**"]) - declared == set()


@pytest.mark.parametrize("executable", sorted(NODES))
def test_help_lists_every_declared_parameter_with_its_description(executable):
    cls = node_class(executable)
    text = node_help([cls], [])
    specs = cls.parameter_specs()
    assert specs, f"{executable} declares no parameters"
    for spec in specs:
        line = next((row for row in text.splitlines() if row.split()[:1] == [spec.name]), None)
        assert line is not None, f"{spec.name} missing from {executable} --help"
        assert repr(spec.default) in line and spec.description in line


def test_node_script_help_shows_the_parameter_files_values_and_starts_nothing():
    """`scripts/nullspace_controller.sh --help`: its file sets d_psi_free (50) over the declared default (0)."""
    declared = {s.name: s.default for s in node_class("nullspace_controller").parameter_specs()}
    in_file = file_parameters(ROOT / "config" / "nullspace_controller.yaml")["nullspace_controller"]
    assert in_file["d_psi_free"] != declared["d_psi_free"]  # the premise of this test
    done = subprocess.run(
        [str(ROOT / "scripts" / "nullspace_controller.sh"), "--help", "--ros-args", "-p", "k_psi:=10.0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    line = next(row for row in done.stdout.splitlines() if row.split()[:1] == ["d_psi_free"])
    assert line.endswith(f"parameter file: {in_file['d_psi_free']!r}")
    assert "nullspace_controller: swivel-angle null-space compliance" in done.stdout
    assert "/rosout" not in done.stdout + done.stderr and "[INFO]" not in done.stderr  # no node started


def test_help_reports_an_unreadable_parameter_file(tmp_path):
    with pytest.raises(SystemExit, match="cannot read parameter file"):
        node_help([node_class("robot_driver")], ["--ros-args", "--params-file", str(tmp_path / "missing.yaml")])
