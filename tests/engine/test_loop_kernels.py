"""The step loop's kernels, compiled without numba's reference counting (``jit.loop_njit``).

Such a kernel gives no reference for an array it returns, so a caller compiled with the runtime
would release one it never got (a use after free). The rule (``aerialftc.jit.loop_njit``): a
loop kernel returns no array, except the two borrowing helpers of the step loop, which only
loop kernels call. Checked on the source (every ``loop_njit`` kernel of the package), and at run
time: flights leave numba's allocation count balanced (a count missed or doubled would leak
every flight's buffers or free them under the loop).
"""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

import aerialftc

BORROWING = {"_row_into", "_recovery_reference"}  # return an argument; loop kernels call them
SCALAR_ARGUMENTS = {"attitude_filter_step"}  # returns scalar arguments (the typed check below)


def _loop_kernels():
    """(module path, FunctionDef) of every ``@loop_njit`` kernel in the package."""
    root = Path(aerialftc.__file__).parent
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and any(
                isinstance(d, ast.Name) and d.id == "loop_njit" for d in node.decorator_list
            ):
                yield path, node, tree


def test_the_step_loop_and_its_hot_callees_are_loop_kernels():
    names = {node.name for _, node, _ in _loop_kernels()}
    for name in ("_fly", "_accelerations", "exact_arm_accelerations_into", "smc_step",
                 "clik_step_into", "dense_forward_into", "crazyflie_controller_step"):  # fmt: skip
        assert name in names, name
    from aerialftc.engine import step

    assert step._fly.targetoptions["_nrt"] is False
    assert step.fly_one.targetoptions.get("_nrt", True) is True  # it allocates the buffers


def test_no_loop_kernel_returns_one_of_its_arrays_except_the_borrowing_helpers():
    offenders = []
    for path, fn, _ in _loop_kernels():
        params = {a.arg for a in fn.args.args}
        for node in ast.walk(fn):
            if not isinstance(node, ast.Return) or node.value is None:
                continue
            v = node.value
            elements = v.elts if isinstance(v, ast.Tuple) else [v]
            if fn.name not in BORROWING | SCALAR_ARGUMENTS and any(
                isinstance(e, ast.Name) and e.id in params for e in elements
            ):
                offenders.append(f"{path.name}:{fn.name}:{node.lineno}")
    assert offenders == []


_TYPED = """
import sys
import numba
from aerialftc import engine
from aerialftc.scenario import load_scenario
for name, kw in [("farm-coverage", {}), ("sample-mission", {"fdd": "nn"}), ("am-tuning", {}),
                 ("cf-hover-fault", {"fdd": "nn"}), ("cfam-hover-fault", {}), ("pitch-chatter", {}),
                 ("quad-tuning", {})]:
    engine.fly(load_scenario(name).replace(duration=0.2, **kw))
names = set(sys.argv[1:])
seen, out = 0, []
for mod in list(sys.modules.values()):
    if not getattr(mod, "__name__", "").startswith("aerialftc"):
        continue
    for v in vars(mod).values():
        if isinstance(v, numba.core.registry.CPUDispatcher) and v.py_func.__name__ in names:
            for cres in v.overloads.values():
                seen += 1
                ret = cres.signature.return_type
                if isinstance(ret, numba.types.Array) or (
                        isinstance(ret, numba.types.BaseTuple) and
                        any(isinstance(t, numba.types.Array) for t in ret)):
                    out.append(v.py_func.__name__)
print(seen, *sorted(set(out)))
"""


@pytest.mark.slow
def test_compiled_loop_kernels_return_no_array_except_the_borrowing_helpers(tmp_path):
    """In a fresh numba cache (every callee compiled, so its signature is known): flights of
    every structure; the return type of every loop kernel's compiled signature."""
    names = sorted({node.name for _, node, _ in _loop_kernels()})
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    run = subprocess.run([sys.executable, "-c", _TYPED, *names], capture_output=True, text=True,
                         timeout=1200, env=env)  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    seen, *returning = run.stdout.split()
    assert int(seen) >= len(names) - 5  # nearly every loop kernel was compiled and looked at
    assert set(returning) == BORROWING


def test_the_borrowing_helpers_are_called_only_from_loop_kernels():
    loop = {node.name for _, node, _ in _loop_kernels()}
    callers = set()
    for path in sorted(Path(aerialftc.__file__).parent.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                        node.func.id in BORROWING:  # fmt: skip
                    callers.add(fn.name)
    assert callers and callers <= loop, callers - loop


_BALANCE = """
import gc
from numba.core.runtime import rtsys
from aerialftc import engine
from aerialftc.scenario import load_scenario
specs = [("sample-mission", {}), ("cfam-hover-fault", {"fdd": "nn"}), ("am-tuning", {})]
scs = [load_scenario(n).replace(duration=0.6, **kw) for n, kw in specs]
for sc in scs:
    engine.fly(sc)  # compile or load
gc.collect()
s0 = rtsys.get_allocation_stats()
for _ in range(5):
    for sc in scs:
        engine.fly(sc)
gc.collect()
s1 = rtsys.get_allocation_stats()
print(s1.alloc - s0.alloc, s1.alloc - s1.free - (s0.alloc - s0.free),
      s1.mi_alloc - s1.mi_free - (s0.mi_alloc - s0.mi_free))
"""


def test_flights_leave_numbas_allocations_balanced():
    """15 flights (arm, CLIK, neural FDD, firmware structure): every buffer numba allocated is
    freed once (NUMBA_NRT_STATS counts allocations and frees)."""
    env = {**os.environ, "NUMBA_NRT_STATS": "1"}
    run = subprocess.run([sys.executable, "-c", _BALANCE], capture_output=True, text=True,
                         timeout=600, env=env)  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    allocated, live, live_meminfo = (int(v) for v in run.stdout.split())
    assert allocated > 15 * 50  # the step loop's buffers were counted
    assert live == 0 and live_meminfo == 0
