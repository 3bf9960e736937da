"""Operating-system scheduling of the graph's processes: real-time priority for the control loop,
lower priority for the best-effort nodes (docs/reference.md section 9, as ros2_control does).

Every request is optional and best effort: where the OS does not permit it (no CAP_SYS_NICE, an
RLIMIT_RTPRIO of 0, a container), the node says so in one log line and runs on normally.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from rclpy.impl.rcutils_logger import RcutilsLogger

from rcm_surgery.ros.parameters import ParameterSpec

REALTIME_PARAMETERS = (
    ParameterSpec(
        "realtime_priority",
        0,
        "SCHED_FIFO priority of the node's process, all its threads (1-98); 0 = the normal scheduler",
        low=0,
        high=98,
        read_only=True,
    ),
    ParameterSpec("cpu_affinity", [-1], "CPUs the node's process may run on; [-1] = any", read_only=True),
)
NICENESS = ParameterSpec(
    "niceness",
    0,
    "nice value of the process (0-19): the best-effort nodes' files set it so that they yield the CPU to control",
    low=0,
    high=19,
    read_only=True,
)


def _threads() -> list[int]:
    """Every thread of this process (DDS's receive threads included); Linux schedules threads, not processes."""
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def configure_process(priority: int, cpus: Sequence[int], logger: RcutilsLogger, what: str = "control process") -> None:
    """SCHED_FIFO at ``priority`` (if > 0) and affinity to ``cpus`` (unless [-1]) for every thread of this process.

    All threads: a state is delivered by a DDS thread before the executor's thread handles it, and
    both must run on time. Threads started later inherit the setting from the one that starts them.
    """
    cpus = [int(c) for c in cpus if int(c) >= 0]
    if cpus:
        try:
            for thread in _threads():
                os.sched_setaffinity(thread, cpus)
            logger.info(f"{what} pinned to CPUs {cpus}")
        except (OSError, ValueError) as exc:
            logger.warning(f"{what}: CPU affinity {cpus} not applied ({exc}); running on any CPU")
    if priority > 0:
        try:
            for thread in _threads():
                os.sched_setscheduler(thread, os.SCHED_FIFO, os.sched_param(priority))
            logger.info(f"{what} runs with SCHED_FIFO priority {priority}")
        except (OSError, ValueError) as exc:
            logger.warning(
                f"{what}: SCHED_FIFO priority {priority} not permitted ({exc}); running with the normal scheduler "
                "(needs CAP_SYS_NICE or an rtprio limit, e.g. in /etc/security/limits.conf)"
            )


def lower_priority(niceness: int, logger: RcutilsLogger) -> None:
    """Raise the nice value of every thread of this process (DDS's included) to ``niceness``; never lowers it.

    Linux keeps a nice value per thread, so each of /proc/self/task is set; threads started later
    inherit it from their creator.
    """
    failed = None
    for thread in _threads():
        try:
            if os.getpriority(os.PRIO_PROCESS, thread) < niceness:
                os.setpriority(os.PRIO_PROCESS, thread, niceness)
        except OSError as exc:
            failed = exc
    if failed is None:
        logger.info(f"nice {niceness}: this best-effort node yields the CPU to the control loop")
    else:
        logger.warning(f"nice {niceness} not applied to every thread ({failed})")
