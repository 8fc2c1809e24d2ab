"""Work split across forked processes: the same results, in order, and a failing part is an error."""

import os
import signal

import numpy as np
import pytest

from engine.common.forked import WorkerError, forked_map


def squares(part):
    values = np.asarray(part, dtype=np.float64)
    return {"values": values ** 2, "pid": np.array([os.getpid()])}


def test_parts_come_back_in_order_from_other_processes():
    parts = [[1, 2], [3], [4, 5, 6]]
    results = forked_map(squares, parts)
    assert [r["values"].tolist() for r in results] == [[1, 4], [9], [16, 25, 36]]
    pids = [int(r["pid"][0]) for r in results]
    assert pids[0] == os.getpid() and len(set(pids)) == 3           # the first part here, the others forked


def test_one_part_runs_here():
    (result,) = forked_map(squares, [[7]])
    assert result["values"].tolist() == [49] and int(result["pid"][0]) == os.getpid()


def fails_on_bad(part):
    if part == "bad":
        raise ValueError(f"part {part!r} failed")
    return {"ok": np.ones(1)}


def test_a_failing_child_is_an_error():
    with pytest.raises(WorkerError, match="part 1 failed"):
        forked_map(fails_on_bad, ["good", "bad"])


def test_a_child_killed_by_a_signal_is_named():
    def work(part):
        if part == "killed":
            os.kill(os.getpid(), signal.SIGKILL)
        return {"ok": np.ones(1)}

    with pytest.raises(WorkerError, match="part 1 was killed by signal 9"):
        forked_map(work, ["good", "killed"])


def test_results_must_be_numeric():
    with pytest.raises(WorkerError, match="part 1 failed"):        # an object array would need pickle
        forked_map(lambda part: {"names": np.array([part, None], dtype=object)}, ["a", "b"])


def test_a_failing_first_part_raises_its_own_error():
    with pytest.raises(ValueError, match="part 'bad' failed"):
        forked_map(fails_on_bad, ["bad", "good"])
