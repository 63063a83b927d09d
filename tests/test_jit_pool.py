"""The process pools replace their workers (pydrake 1.51 never frees a Python LeafSystem, so a
worker that builds a diagram per task would grow without bound; aerialftc.jit.process_pool)."""

import os
import subprocess
import sys

from aerialftc.jit import process_pool


def test_a_pool_worker_is_replaced_after_its_tasks():
    with process_pool(1, max_tasks_per_child=2) as pool:
        pids = [pool.submit(os.getpid).result() for _ in range(6)]
    assert len(set(pids)) == 3  # one worker at a time, 2 tasks each


def test_a_backlog_longer_than_the_workers_tasks_is_flown():
    """CPython 3.11's own replacement (gh-115634) leaves a pool with no worker once a queued
    backlog outlasts ``workers × max_tasks_per_child``: ten tasks queued at once on one worker
    of two tasks hung there. Run in a child process so that a hang fails the test (timeout)
    instead of hanging the suite."""
    code = (
        "import os\n"
        "from aerialftc.jit import process_pool\n"
        "if __name__ == '__main__':\n"
        "    with process_pool(1, max_tasks_per_child=2) as pool:\n"
        "        pids = [f.result() for f in [pool.submit(os.getpid) for _ in range(10)]]\n"
        "    print(len(pids), len(set(pids)))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["10", "5"]  # every task run, a fresh worker every 2
