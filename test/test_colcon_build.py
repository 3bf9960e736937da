"""colcon builds the ament_python package so that `ros2 run rcm_surgery <exe>` finds every executable."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
IGNORE = shutil.ignore_patterns(
    ".venv", ".git", "build", "install", "log", "runs", "*.egg-info", "__pycache__", ".*cache"
)


def _executables() -> list[str]:
    """Names of setup.py's console scripts."""
    text = (ROOT / "setup.py").read_text()
    start = text.index("ENTRY_POINTS = [")
    block = text[start : text.index("]", start)]
    return [line.split("=")[0].strip().strip('"') for line in block.splitlines()[1:] if "=" in line]


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("colcon")
    source = work / "src" / "rcm_surgery"
    shutil.copytree(ROOT, source, ignore=IGNORE)
    colcon = shutil.which("colcon")
    assert colcon, "colcon is not installed (requirements-dev.txt)"
    result = subprocess.run(
        [
            colcon,
            "--log-base",
            str(work / "log"),
            "build",
            "--base-paths",
            str(work / "src"),
            "--build-base",
            str(work / "build"),
            "--install-base",
            str(work / "install"),
        ],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return work / "install"


def test_executables_and_ament_marker_exist(colcon_install):
    prefix = colcon_install / "rcm_surgery"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "rcm_surgery").is_file()
    assert (prefix / "share" / "rcm_surgery" / "package.xml").is_file()
    assert (prefix / "share" / "rcm_surgery" / "urdf" / "lwr4plus_tool.urdf").is_file()
    names = _executables()
    assert "rcm-swivel-range" in names
    for name in names:
        exe = prefix / "lib" / "rcm_surgery" / name
        assert exe.is_file() and os.access(exe, os.X_OK), f"missing executable {exe}"


def test_installed_executable_runs_like_ros2_run(colcon_install):
    """Resolve the executable as `ros2 run` does (ament index on AMENT_PREFIX_PATH) and run it."""
    prefix = colcon_install / "rcm_surgery"
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix))
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
    lookup = subprocess.run(
        [sys.executable, "-c", "import ament_index_python.packages as p; print(p.get_package_prefix('rcm_surgery'))"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert lookup.returncode == 0, lookup.stderr
    exe = Path(lookup.stdout.strip()) / "lib" / "rcm_surgery" / "rcm-swivel-range"
    run = subprocess.run(
        [str(exe), "0.3", "0.5", "0.1", "-1.2", "0.2", "0.6", "0.1"],
        env=env,
        cwd="/",
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    assert "feasible" in json.loads(run.stdout)
