"""Cycle inputs of the nodes: stamp pairing (lockstep and realtime) and the cycles computed ahead."""

from __future__ import annotations

from rcm_surgery.ros.pairing import CyclesAhead, StampPairing

MS = 1_000_000


def test_cycles_ahead_computes_the_next_cycle_and_catches_up():
    ahead = CyclesAhead()
    assert ahead.due(0) == [0]  # the first state: its own cycle (the period is not known yet)
    assert ahead.due(0) == []  # state 0 republished at start-up: nothing again
    assert ahead.due(2 * MS) == [2 * MS, 4 * MS]  # the period is known: catch up, then one ahead
    assert ahead.due(4 * MS) == [6 * MS]
    assert ahead.due(10 * MS) == [10 * MS, 12 * MS]  # the realtime driver skipped states
    assert ahead.period == 2 * MS
    assert ahead.due(12 * MS) == [14 * MS]
    assert ahead.due(0) == [0]  # time went back: a new run starts over
    assert ahead.period is None


def test_exact_pairing_waits_for_every_input_of_a_stamp():
    done = []
    pairing = StampPairing(("state", "desired"), lambda *items: done.append(items))
    pairing.add("desired", 4 * MS, "d4")  # computed ahead: it comes first
    pairing.add("state", 2 * MS, "s2")
    assert done == []
    pairing.add("desired", 2 * MS, "d2")
    assert done == [("s2", "d2")]
    pairing.add("state", 4 * MS, "s4")
    assert done == [("s2", "d2"), ("s4", "d4")]
    pairing.add("desired", 2 * MS, "late")  # an old cycle's straggler is dropped
    assert len(done) == 2


def test_latest_pairing_runs_on_each_state_with_the_newest_other_inputs():
    done = []
    pairing = StampPairing(("state", "desired"), lambda *items: done.append(items), mode="latest")
    pairing.add("state", 0, "s0")  # nothing to pair with yet
    pairing.add("desired", 2 * MS, "d2")
    pairing.add("state", 2 * MS, "s2")
    pairing.add("state", 4 * MS, "s4")
    assert done == [("s2", "d2"), ("s4", "d2")]
