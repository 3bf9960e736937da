"""The robot driver's ROS-free pieces: FRI server (modes, streams, Eq. 8, physics), mode supervisor,
lockstep schedule, stream statistics and the initial pose, on the real MuJoCo plant without DDS."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.swivel_ik import ArmConfiguration, inverse_kinematics
from rcm_surgery.sim.fri import StreamStats
from rcm_surgery.sim.fri_server import FriServer
from rcm_surgery.sim.initial_pose import initial_configuration
from rcm_surgery.sim.lwr import SimulatedLWR
from rcm_surgery.sim.modes import ModeSupervisor
from rcm_surgery.sim.scheduling import REPUBLISH_S, LockstepSchedule, RealtimeSchedule
from rcm_surgery.sim.world import build_world

PERIOD_NS = 2_000_000
START_TIP = [-0.4502, 0.3633, 0.2081]
START_RPY = [3.0529, -0.1727, 2.5618]


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel()


def _server(model: RobotModel, profile: str = "ideal", watchdog: int = 5) -> tuple[FriServer, list]:
    robot = SimulatedLWR(build_world(profile), model)
    robot.reset(initial_configuration(model, [0.0], START_TIP, START_RPY, 0.0, [1, -1, 1]))
    modes: list[tuple[str, str]] = []
    return FriServer(robot, PERIOD_NS, watchdog, on_mode=lambda m, why: modes.append((m, why))), modes


def _answer(server: FriServer, streams=("task_torque", "nullspace_torque"), effort=None) -> None:
    for name in streams:
        server.command(name, server.stamp_ns, server.joint_names, effort if effort is not None else [0.0] * 7)


def test_operative_is_refused_until_trocar_and_both_streams(model):
    server, modes = _server(model)
    assert "no trocar" in server.request_mode("operative")
    server.set_trocar([-0.455, 0.372, 0.159])
    assert "not alive" in server.request_mode("operative")
    _answer(server, streams=("task_torque",))
    assert "nullspace_torque" in server.request_mode("operative")
    _answer(server)
    assert server.request_mode("operative") is None
    assert server.mode == "operative" and modes == [("operative", "requested")]
    server.set_trocar([math.nan, 0.0, 0.0])
    assert not server.trocar_registered


def test_invalid_commands_are_rejected_counted_and_hold_an_operative_robot(model):
    server, _ = _server(model)
    server.set_trocar([-0.455, 0.372, 0.159])
    _answer(server)
    assert server.request_mode("operative") is None
    for names, effort, why in (
        (server.joint_names[::-1], [0.0] * 7, "joint names"),
        (server.joint_names, [0.0] * 6, "6 efforts"),
        (server.joint_names, [0.0] * 6 + [math.inf], "NaN or inf"),
    ):
        server.commands["task_torque"] = np.ones(7)
        assert why in server.command("task_torque", server.stamp_ns, names, effort)
        assert np.all(server.commands["task_torque"] == 0.0)
    assert server.streams["task_torque"].invalid == 3
    assert server.mode == "hold" and "invalid task_torque command" in server.supervisor.hold_reason
    assert server.supervisor.holds == 1  # a robot that holds is not held again
    assert "unknown body" in server.apply_wrench(server.stamp_ns, "no_such_link", (1.0, 0, 0), (0, 0, 0))
    assert "NaN" in server.apply_wrench(server.stamp_ns, "lwr_link_4", (math.nan, 0, 0), (0, 0, 0))
    assert server.streams["operator_wrench"].invalid == 2 and server.wrench is None


def test_watchdog_holds_when_a_stream_falls_silent_and_the_hold_resists_a_push(model):
    server, _ = _server(model, watchdog=5)
    server.set_trocar([-0.455, 0.372, 0.159])
    _answer(server)
    assert server.request_mode("operative") is None
    required = ("task_torque", "nullspace_torque")
    for _ in range(20):  # both answer: no hold
        _answer(server)
        server.advance(required)
    assert server.mode == "operative"
    silent_from = server.cycle
    while server.mode == "operative" and server.cycle < silent_from + 50:
        _answer(server, streams=("task_torque",))  # the null-space controller died
        server.advance(required)
    assert server.mode == "hold"
    assert server.cycle - silent_from == 5, "hold in the cycle that counts the fifth miss"
    assert server.supervisor.hold_reason == "nullspace_torque silent for 5 cycles"
    held = server.robot.hold_configuration.copy()
    # A 20 N push on the elbow for 1 s: the hold's brakes keep the arm where it was held.
    push = (20.0, 0.0, 0.0)
    for _ in range(500):
        server.apply_wrench(server.stamp_ns, "lwr_link_4", push, (0.0, 0.0, 0.0))
        server.advance(required)
    held_motion = np.abs(server.robot.q - held).max()
    # The same push on the robot in manual mode (gravity compensation only) moves it far more.
    free, _ = _server(model)
    start = free.robot.q
    for _ in range(500):
        free.apply_wrench(free.stamp_ns, "lwr_link_4", push, (0.0, 0.0, 0.0))
        free.advance(())
    free_motion = np.abs(free.robot.q - start).max()
    # Measured: 0 held (ideal brakes), 90 mrad free.
    assert held_motion == 0.0 and free_motion > 0.03, (held_motion, free_motion)


def test_measurement_is_taken_once_per_cycle(model):
    server, _ = _server(model, profile="realistic")
    first = server.measurement()
    assert server.measurement() is first  # a republished state: same noise, same message
    server.advance(())
    second = server.measurement()
    assert second is not first and not np.array_equal(second.measured_torque, first.measured_torque)


def test_reports_carry_stream_statistics_and_the_robot_status(model):
    server, _ = _server(model)
    for _ in range(10):
        _answer(server, streams=("task_torque",))
        server.advance(("task_torque", "nullspace_torque"))
    reports = {r.name: r for r in server.reports("lockstep")}
    assert set(reports) == {"task_torque", "nullspace_torque", "robot"}
    task, null = dict(reports["task_torque"].values), dict(reports["nullspace_torque"].values)
    assert task["missed_cycles"] == "0" and task["cycles"] == "10" and reports["task_torque"].level == "ok"
    assert null["missed_cycles"] == "10" and reports["nullspace_torque"].level == "error"
    robot = dict(reports["robot"].values)
    assert robot["cycle"] == "10" and robot["sim_time"] == "0.020" and robot["synchronization"] == "lockstep"


def test_mode_supervisor_refuses_unknown_modes_and_counts_faults():
    supervisor = ModeSupervisor()
    streams = {n: StreamStats(n) for n in ("task_torque", "nullspace_torque")}
    assert "unknown mode" in supervisor.refusal("fly", True, streams, 10, lambda: None)
    assert supervisor.refusal("hold", False, streams, 10, lambda: None) is None
    with pytest.raises(ValueError, match="unknown mode"):
        supervisor.switch("fly")
    assert supervisor.switch("manual") is False and supervisor.switch("hold") is True
    assert supervisor.switch("hold") is True  # requesting hold again re-latches where it holds
    assert supervisor.fault("x") is False and supervisor.holds == 0
    supervisor.switch("operative")
    assert supervisor.watchdog(streams, 10, lambda: "A3 at 119 deg") == "joint limit protection: A3 at 119 deg"
    assert supervisor.fault("y") is True and supervisor.holds == 1


def test_lockstep_schedule_waits_for_required_inputs_then_not_for_dead_ones():
    answered = {"task_torque": False, "nullspace_torque": False}
    alive = {"task_torque": True, "nullspace_torque": True}
    schedule = LockstepSchedule(("task_torque", "nullspace_torque"), timeout_s=2.0)

    def ready() -> bool:
        return schedule.ready(answered.__getitem__, alive.__getitem__)

    assert not ready()
    assert schedule.on_watch(REPUBLISH_S / 2) is None and schedule.on_watch(REPUBLISH_S * 1.5) == "republish"
    answered["task_torque"] = True
    assert not ready()
    alive["nullspace_torque"] = False
    assert not ready(), "before the start every required input is awaited, alive or not"
    answered["nullspace_torque"] = True
    assert ready()
    schedule.stepped()
    assert schedule.on_watch(1.0) is None and schedule.on_watch(2.5) == "timeout"
    answered["nullspace_torque"] = False
    assert ready()  # after the start, a dead stream is not awaited
    alive["nullspace_torque"] = True
    assert not ready()  # ... a live one is
    assert LockstepSchedule((), 2.0).started  # nothing to wait for: free running from the start


def test_a_stream_that_missed_a_cycle_is_not_awaited_until_it_sends_again(model):
    server, _ = _server(model, watchdog=10)
    _answer(server)
    server.advance(("task_torque", "nullspace_torque"))
    assert server.awaited("task_torque") and server.awaited("nullspace_torque")
    _answer(server, streams=("task_torque",))  # the null-space controller died: the cycle timed out
    server.advance(("task_torque", "nullspace_torque"))
    assert server.awaited("task_torque") and not server.awaited("nullspace_torque")
    assert server.alive("nullspace_torque"), "one missed cycle: alive, only not awaited"
    server.command("nullspace_torque", server.stamp_ns - PERIOD_NS, server.joint_names, [0.0] * 7)  # late
    assert server.awaited("nullspace_torque"), "heard from again: awaited again"
    server.command("nullspace_torque", server.stamp_ns, server.joint_names, [0.0, 1.0])  # invalid, still heard
    assert server.streams["nullspace_torque"].invalid == 1 and server.awaited("nullspace_torque")


def test_a_silent_operator_stops_pushing(model):
    server, _ = _server(model, watchdog=5)
    for _ in range(3):
        server.apply_wrench(server.stamp_ns, "lwr_link_4", (20.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        server.advance(("operator_wrench",))
    assert server.wrench is not None and server.wrench.force[0] == 20.0
    for cycle in range(5):  # FRI re-uses the last input of a stream that missed a cycle ...
        assert server.wrench is not None, f"dropped after {cycle} missed cycles"
        server.advance(("operator_wrench",))
    assert server.wrench is None  # ... but a push from a hand silent for the watchdog's cycles ends


@pytest.mark.parametrize("profile", ["ideal", "realistic"])
def test_hold_brakes_keep_a_pushed_arm_still_the_joint_impedance_hold_does_not(model, profile):
    """20 N on the elbow (link 4) for 1 s in hold: the brakes keep the tool tip still; the joint impedance moves."""
    moved = {}
    for brakes in (True, False):
        server, _ = _server(model, profile)
        server.robot.settings.hold_brakes = brakes
        assert server.request_mode("hold") is None
        start = server.measurement().tip_position
        for _ in range(500):
            _answer(server)
            server.apply_wrench(server.stamp_ns, "lwr_link_4", (0.0, 20.0, 0.0), (0.0, 0.0, 0.0))
            server.advance(("task_torque", "nullspace_torque", "operator_wrench"))
        moved[brakes] = float(np.linalg.norm(server.measurement().tip_position - start))
        reports = {r.name: dict(r.values) for r in server.reports("lockstep")}
        assert reports["robot"]["hold_since"] == "0.000" and reports["robot"]["mode"] == "hold"
    print(
        f"\n{profile}: 20 N elbow push for 1 s in hold moved the tool tip {moved[True] * 1e3:.4f} mm "
        f"with brakes, {moved[False] * 1e3:.2f} mm with the joint impedance hold"
    )
    assert moved[True] < 1e-6
    assert moved[False] > 1e-3, "the push must move an arm held by joint impedance (else the test shows nothing)"


def test_server_keeps_inputs_for_their_cycle_and_applies_late_ones_as_the_latest(model):
    server, _ = _server(model)
    k = server.stamp_ns
    server.apply_wrench(k + PERIOD_NS, "lwr_link_4", (2.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # one cycle ahead
    assert not server.answered("operator_wrench")
    server.apply_wrench(k, "lwr_link_4", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert server.answered("operator_wrench")
    server.advance(("operator_wrench",))
    assert server.wrench.force[0] == 1.0 and server.answered("operator_wrench")  # k + 1's is waiting
    server.advance(("operator_wrench",))
    assert server.wrench.force[0] == 2.0 and server.streams["operator_wrench"].total_missed == 0
    server.advance(("operator_wrench",))  # nothing for this cycle: the last wrench stays, counted missed
    assert server.wrench.force[0] == 2.0 and server.streams["operator_wrench"].total_missed == 1
    late = server.stamp_ns - PERIOD_NS
    server.apply_wrench(late, "lwr_link_4", (3.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # late, but the newest
    assert server.wrench.force[0] == 3.0
    server.apply_wrench(late - PERIOD_NS, "lwr_link_4", (4.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # older: ignored
    assert server.wrench.force[0] == 3.0 and server.streams["operator_wrench"].late == 1
    for offset in range(1, 20):  # a flood of future stamps is bounded
        server.apply_wrench(server.stamp_ns + offset * PERIOD_NS, "lwr_link_4", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert len(server._inbox["operator_wrench"]) <= 8


def test_stream_statistics_quality_and_report():
    stats = StreamStats("task_torque")
    for k in range(100):
        stats.record_cycle(k % 10 != 0)  # 90 % on time
        stats.record_latency(1e-4 * (1 + k % 3))
    values = dict(stats.report())
    assert stats.quality == "BAD" and values["quality"] == "BAD"
    assert values["answer_rate"] == "0.9000" and values["missed_cycles"] == "10"
    assert values["latency_p50_us"] == "200.0" and values["run_latency_p99_us"] == "310"


def test_initial_configuration_from_joints_or_the_tool_pose(model):
    q = initial_configuration(model, [0.0], START_TIP, START_RPY, 0.2, [1, -1, 1])
    tip, rotation = model.tip_pose(q)
    assert np.allclose(tip, START_TIP, atol=1e-9)
    assert np.allclose(rotation, pin.rpy.rpyToMatrix(*START_RPY), atol=1e-9)
    expected = inverse_kinematics(
        model, np.array(START_TIP), pin.rpy.rpyToMatrix(*START_RPY), 0.2, ArmConfiguration(1, -1, 1)
    )
    assert np.array_equal(q, expected)
    joints = [0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.7]
    assert np.array_equal(initial_configuration(model, joints, START_TIP, START_RPY, 0.0, [1, -1, 1]), joints)
    with pytest.raises(ValueError, match="7 values"):
        initial_configuration(model, [0.1, 0.2], START_TIP, START_RPY, 0.0, [1, -1, 1])
    with pytest.raises(ValueError, match="three signs"):
        initial_configuration(model, [0.0], START_TIP, START_RPY, 0.0, [1, 0, 1])
    with pytest.raises(ValueError, match="unreachable"):
        initial_configuration(model, [0.0], [3.0, 0.0, 0.0], START_RPY, 0.0, [1, -1, 1])


def test_realtime_schedule_keeps_the_wall_clock_and_counts_overruns():
    schedule = RealtimeSchedule(0.002)
    schedule.start(100.0)
    assert schedule.next_deadline() == pytest.approx(100.002)
    assert schedule.due(100.0015) == 0
    assert schedule.due(100.0021) == 1
    schedule.stepped(1)
    assert schedule.due(100.0095) == 3  # the loop was late: three periods are due at once
    schedule.stepped(3)
    assert schedule.overruns == 2 and schedule.steps == 4
    assert schedule.sim_lag(100.0095) == pytest.approx(0.0015)  # < one period: sim time keeps the wall clock
    with pytest.raises(ValueError, match="positive"):
        RealtimeSchedule(0.0)
