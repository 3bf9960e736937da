"""Shared by the benchmarks: the source trees measured side by side, the machine, the graph runs, JSON.

``--against REF`` adds a git worktree of REF (under .bench/worktrees, reused) whose code runs
with this checkout's virtual environment: its processes get ``PYTHONPATH=<worktree>`` (found
before the editable install) and their entry points from the worktree's own setup.py. Every
measurement is then made for both trees in the same invocation, and the JSON holds both, their
ratio, the machine (cores, CPU, a Python reference loop) and the date: numbers from another day
or machine are context, not evidence (docs/reference.md section 9).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import json
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
import timeit
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# SIGTERM (a timeout, a CI runner) ends a benchmark through its clean-up: every process it started is stopped.
signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
WORKTREES = ROOT / ".bench" / "worktrees"
STREAMS = ("task_torque", "nullspace_torque", "operator_wrench")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def _git(*args: str, cwd: Path = ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


@dataclass(frozen=True)
class SourceTree:
    """A version of the package to measure: this checkout or a worktree of a baseline commit."""

    label: str
    root: Path
    commit: str
    entry_points: dict[str, str]  # executable -> "module:function", from the tree's setup.py

    @classmethod
    def at(cls, root: Path, label: str) -> SourceTree:
        text = (root / "setup.py").read_text()
        points = dict(re.findall(r'"([\w-]+) = ([\w.]+:\w+)"', text))
        return cls(label, root, _git("rev-parse", "--short=12", "HEAD", cwd=root), points)

    def env(self, base: dict[str, str] | None = None) -> dict[str, str]:
        env = dict(os.environ if base is None else base)
        env["PYTHONPATH"] = os.pathsep.join([str(self.root), *filter(None, [env.get("PYTHONPATH")])])
        env["RCM_CONFIG_DIR"] = str(self.root / "config")
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env.setdefault("MUJOCO_GL", "egl")
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def command(self, executable: str, *args: str) -> list[str]:
        """The tree's executable, run by this venv's Python, with ``args``."""
        module, function = self.entry_points[executable].split(":")
        # `python -c` puts the working directory first on sys.path: the tree's root goes before it.
        code = f"import sys; sys.path.insert(0, {str(self.root)!r}); "
        code += f"from {module} import {function}; sys.exit({function}())"
        return [sys.executable, "-c", code, *args]

    def config(self, name: str) -> str:
        return str(self.root / "config" / f"{name}.yaml")


def worktree(ref: str) -> Path:
    """A detached worktree of ``ref`` under .bench/worktrees (created once, then reused)."""
    commit = _git("rev-parse", "--short=12", f"{ref}^{{commit}}")
    path = WORKTREES / commit
    if not (path / "setup.py").is_file():
        WORKTREES.mkdir(parents=True, exist_ok=True)
        _git("worktree", "add", "--detach", str(path), commit)
    return path


def add_against_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--against", metavar="REF", help="also measure this git ref (a worktree), side by side, and print the ratios"
    )


def source_trees(against: str | None) -> list[SourceTree]:
    """This checkout first, then the baseline if asked for."""
    trees = [SourceTree.at(ROOT, "this")]
    if against:
        trees.append(SourceTree.at(worktree(against), against))
    return trees


def machine() -> dict:
    """Where and when: cores, CPU, Python, the reference loop (us, best of 5), date."""
    timer = timeit.Timer("sum(range(1000))")
    loops, _ = timer.autorange()
    best = min(timer.repeat(5, loops)) / loops
    cpu = platform.processor()
    with contextlib.suppress(OSError, StopIteration):
        cpu = next(
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        )
    return {
        "cores": os.cpu_count(),
        "cpu": cpu,
        "python": platform.python_version(),
        "reference_loop_us": round(best * 1e6, 2),
        "reference_loop": 'python -m timeit "sum(range(1000))"',
        "date": dt.datetime.now().astimezone().isoformat(timespec="seconds"),
    }


def ratio(numerator: float | None, denominator: float | None) -> float | None:
    if numerator is None or denominator in (None, 0.0):
        return None
    return numerator / denominator


def save(result: dict, output: Path) -> None:
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    print(f"saved {output}", file=sys.stderr)


# -- graph runs --------------------------------------------------------------------------------
@dataclass(frozen=True)
class GraphSpec:
    """One configuration of the graph to run."""

    experiment: str = "experiment2_operator_short"
    profile: str = "ideal"
    synchronization: str = "lockstep"
    rate_hz: float = 500.0
    composed: bool | tuple[str, ...] = False  # True: every control node in one process; or these nodes
    vision: bool = False  # camera + vision nodes (needs a calibration)
    recorder: bool = False
    extra: dict[str, tuple[str, ...]] = field(default_factory=dict)  # node -> more --ros-args


def graph_processes(
    tree: SourceTree, spec: GraphSpec, calibration: Path | None, workdir: Path
) -> list[tuple[str, list[str]]]:
    """(name, command) of every process of the graph; the operator's process (or the composed one) first."""
    from rcm_surgery.tools.control_graph import CONTROL_NODES  # this checkout's; older trees have the same

    per_node = {
        "robot_driver": [
            "-p",
            f"profile:={spec.profile}",
            "-p",
            f"synchronization:={spec.synchronization}",
            "-p",
            f"control_rate:={spec.rate_hz}",
            "-p",
            "diagnostics_period:=0.5",
        ],
        "operator": ["-p", f"experiment:={spec.experiment}"],
    }
    realtime_file = tree.root / "config" / "realtime.yaml"
    shared_files: list[str] = []  # after each node's own file
    if spec.synchronization == "realtime":  # every node on the newest state, nothing waits
        if realtime_file.exists():
            shared_files = ["--params-file", str(realtime_file)]
        else:  # an older tree: its controllers answered each state with their latest other inputs
            for node in ("impedance_controller", "nullspace_controller"):
                per_node[node] = ["-p", "input_synchronization:=latest"]
    for node, args in spec.extra.items():
        per_node.setdefault(node, []).extend(args)
    together = CONTROL_NODES if spec.composed is True else tuple(spec.composed or ())
    groups = [together] if together else []
    groups += [(node,) for node in CONTROL_NODES if node not in together]
    groups.sort(key=lambda group: "operator" not in group)  # the operator's process first: its exit ends the run
    processes = []
    for group in groups:
        if len(group) == 1:
            node = group[0]
            args = ["--params-file", tree.config(node), *shared_files, *per_node.get(node, [])]
            processes.append((node, tree.command(node, "--ros-args", *args)))
            continue
        files = [a for node in group for a in ("--params-file", tree.config(node))] + shared_files
        overrides = [a for node in group for a in _prefixed(node, per_node.get(node, []))]
        name = "control_graph" if len(group) == len(CONTROL_NODES) else "+".join(group)
        command = tree.command("control_graph", "--nodes", ",".join(group), "--ros-args", *files, *overrides)
        processes.append((name, command))
    if spec.vision:
        if calibration is None:
            raise ValueError("the vision configuration needs a calibration file")
        processes.append(("camera", tree.command("camera", "--ros-args", "--params-file", tree.config("camera"))))
        vision = [
            "--params-file",
            tree.config("vision"),
            "-p",
            f"calibration:={calibration}",
            *per_node.get("vision", []),
        ]
        processes.append(("vision", tree.command("vision", "--ros-args", *vision)))
    if spec.recorder:
        recorder = ["--params-file", tree.config("recorder"), "-p", f"output:={workdir / 'bag'}"]
        processes.append(("recorder", tree.command("recorder", "--ros-args", *recorder)))
    return processes


def _prefixed(node: str, args: Sequence[str]) -> list[str]:
    """-p name:=value -> -p node:name:=value (parameters of one node of a composed process)."""
    out, it = [], iter(args)
    for arg in it:
        out += [arg, f"{node}:{next(it)}"] if arg == "-p" else [arg]
    return out


@dataclass
class Sample:
    wall: float
    sim: float
    cpu: dict[str, float]


def run_graph(
    tree: SourceTree,
    spec: GraphSpec,
    domain: int,
    calibration: Path | None = None,
    timeout: float = 900.0,
    warmup_sim_s: float = 1.0,
) -> dict:
    """Run the graph until the operator ends the run; per process CPU per control cycle, speed, missed cycles."""
    import psutil
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from rcm_surgery.ros.messages import stamp_ns

    workdir = Path(tempfile.mkdtemp(prefix=f"bench_{tree.label}_"))
    env = tree.env()
    env["ROS_DOMAIN_ID"] = str(domain)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("bench_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sim_ns = [0]
    diagnostics: list = []

    def on_clock(data: bytes) -> None:
        import struct

        sec, nsec = struct.unpack_from("<iI", data, 4)
        sim_ns[0] = sec * 1_000_000_000 + nsec

    node.create_subscription(
        Clock, "/clock", on_clock, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True
    )
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 50)
    end_ns: list[int] = []  # the operator's "end" event: the driver goes on alone after it
    events_qos = QoSProfile(
        depth=200, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )

    def on_event(array) -> None:
        if array.status and array.status[0].message == "end":
            end_ns.append(stamp_ns(array.header.stamp))

    node.create_subscription(DiagnosticArray, "/experiment/events", on_event, events_qos)
    processes = graph_processes(tree, spec, calibration, workdir)
    started, samples = [], []
    try:
        for name, command in processes:
            log = open(workdir / f"{name}.log", "w")  # noqa: SIM115
            popen = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
            started.append((name, popen, psutil.Process(popen.pid)))
        operator = started[0][1]
        wall0 = time.monotonic()
        while operator.poll() is None and time.monotonic() - wall0 < timeout:
            deadline = time.monotonic() + 0.5
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            cpu = {}
            for name, _popen, handle in started:
                try:
                    times = handle.cpu_times()
                    cpu[name] = times.user + times.system
                except psutil.Error:
                    pass
            samples.append(Sample(time.monotonic(), sim_ns[0] * 1e-9, cpu))
        exit_code = operator.poll()
    finally:
        for _, popen, _ in started:
            if popen.poll() is None:
                popen.send_signal(signal.SIGINT)
        for _, popen, _ in started:
            try:
                popen.wait(timeout=10)
            except subprocess.TimeoutExpired:
                popen.kill()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    if end_ns:
        diagnostics = [a for a in diagnostics if stamp_ns(a.header.stamp) <= end_ns[0]]
        # After "end" the operator waits (up to a DDS heartbeat, 3 s) for its events to be
        # acknowledged; composed, that holds the driver too: not part of the run. /clock comes
        # every 10 ms, so a held clock reads up to 10 ms before "end": a margin of 0.1 s.
        samples = [s for s in samples if s.sim < end_ns[0] * 1e-9 - 0.1]
    return _summary(tree, spec, samples, diagnostics, exit_code, warmup_sim_s, workdir)


def _summary(tree, spec, samples, diagnostics, exit_code, warmup_sim_s, workdir) -> dict:
    period = 1.0 / spec.rate_hz
    window = [s for s in samples if s.sim >= warmup_sim_s and len(s.cpu) == len(samples[-1].cpu)]
    result = {"tree": tree.label, "commit": tree.commit, "operator_exit_code": exit_code, "logs": str(workdir)}
    if len(window) >= 2:
        first, last = window[0], window[-2] if len(window) > 2 else window[-1]  # the last sample may see exits
        cycles = (last.sim - first.sim) / period
        result["sim_s"] = last.sim - first.sim
        result["wall_s"] = last.wall - first.wall
        result["sim_per_wall"] = result["sim_s"] / result["wall_s"] if result["wall_s"] > 0 else None
        result["cpu_us_per_cycle"] = {
            name: (last.cpu[name] - first.cpu[name]) / cycles * 1e6
            for name in last.cpu
            if name in first.cpu and cycles > 0
        }
        result["cpu_us_per_cycle_total"] = sum(result["cpu_us_per_cycle"].values())
    status = {}
    for array in reversed(diagnostics):
        for s in array.status:
            if s.name.startswith("robot_driver: ") and s.name[len("robot_driver: ") :] not in status:
                status[s.name[len("robot_driver: ") :]] = {kv.key: kv.value for kv in s.values}
        if "robot" in status and all(n in status for n in ("task_torque", "nullspace_torque")):
            break
    for stream in STREAMS:
        s = status.get(stream)
        if s is not None:
            cycles = int(s["cycles"])
            result[stream] = {
                "cycles": cycles,
                "missed_fraction": int(s["missed_cycles"]) / max(cycles, 1),
                "latency_p50_us": float(s["run_latency_p50_us"]),
                "latency_p99_us": float(s["run_latency_p99_us"]),
            }
    if "robot" in status:
        result["mode_at_end"] = status["robot"]["mode"]
        result["watchdog_trips"] = int(status["robot"]["watchdog_trips"])
        if "overruns" in status["robot"]:  # realtime: periods the driver's loop itself was late for
            result["overruns"] = int(status["robot"]["overruns"])
    return result


def calibrate(tree: SourceTree, domain: int, timeout: float = 300.0) -> Path:
    """Run the calibration procedure (driver in manual lockstep, camera, calibrator) once; the file written."""
    workdir = Path(tempfile.mkdtemp(prefix="bench_calibration_"))
    output = workdir / "calibration.yaml"
    env = tree.env()
    env["ROS_DOMAIN_ID"] = str(domain)
    commands = [
        tree.command(
            "robot_driver",
            "--ros-args",
            "--params-file",
            tree.config("robot_driver"),
            "-p",
            "lockstep_inputs:=[operator_wrench]",
        ),
        tree.command("camera", "--ros-args", "--params-file", tree.config("camera")),
        tree.command("calibrator", "--ros-args", "--params-file", tree.config("calibrator"), "-p", f"output:={output}"),
    ]
    started = []
    try:
        for index, command in enumerate(commands):
            log = open(workdir / f"proc{index}.log", "w")  # noqa: SIM115
            started.append(
                subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
            )
        code = started[-1].wait(timeout=timeout)
    finally:
        for popen in started:
            if popen.poll() is None:
                popen.send_signal(signal.SIGINT)
            try:
                popen.wait(timeout=10)
            except subprocess.TimeoutExpired:
                popen.kill()
    if code != 0 or not output.is_file():
        raise RuntimeError(f"calibration failed (exit {code}); logs in {workdir}")
    return output
