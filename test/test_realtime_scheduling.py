"""Operating-system scheduling of a control process: SCHED_FIFO and affinity on every thread, or a clear log line."""

import os
import subprocess
import sys
import textwrap

from ros_helpers import ROOT

PROBE = textwrap.dedent(
    """
    import os, threading, time
    from rclpy.impl.rcutils_logger import RcutilsLogger
    from rcm_surgery.ros.realtime import configure_process, lower_priority

    stop = threading.Event()
    worker = threading.Thread(target=stop.wait)  # a thread that exists before, like DDS's
    worker.start()
    configure_process({priority}, [0], RcutilsLogger("probe"))
    later = threading.Thread(target=stop.wait)  # and one started after: it inherits the setting
    later.start()
    time.sleep(0.05)
    tasks = os.listdir("/proc/self/task")
    print("POLICIES", sorted({{os.sched_getscheduler(int(t)) for t in tasks}}))
    print("AFFINITIES", sorted({{tuple(sorted(os.sched_getaffinity(int(t)))) for t in tasks}}))
    lower_priority(7, RcutilsLogger("probe"))
    print("NICE", sorted({{os.getpriority(os.PRIO_PROCESS, int(t)) for t in tasks}}))
    stop.set()
    """
)


def _probe(priority: int) -> str:
    done = subprocess.run(
        [sys.executable, "-c", PROBE.format(priority=priority)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout + done.stderr


def test_fifo_and_affinity_reach_every_thread_or_say_why_not():
    out = _probe(20)
    if "not permitted" in out:  # no CAP_SYS_NICE / rtprio limit: one clear line, and the process runs on
        assert "SCHED_FIFO priority 20 not permitted" in out and "POLICIES [0]" in out, out
    else:
        assert f"POLICIES [{os.SCHED_FIFO}]" in out and "runs with SCHED_FIFO priority 20" in out, out
    assert "AFFINITIES [(0,)]" in out, out
    assert "NICE [7]" in out, out


def test_priority_zero_leaves_the_normal_scheduler():
    out = _probe(0)
    assert "POLICIES [0]" in out and "SCHED_FIFO" not in out, out
