"""The process pools replace their workers (pydrake 1.51 never frees a Python LeafSystem, so a
worker that builds a diagram per task would grow without bound; aerialftc.jit.process_pool)."""

import os

from aerialftc.jit import process_pool


def test_a_pool_worker_is_replaced_after_its_tasks():
    with process_pool(1, max_tasks_per_child=2) as pool:
        pids = [pool.submit(os.getpid).result() for _ in range(6)]
    assert len(set(pids)) == 3  # one worker at a time, 2 tasks each
