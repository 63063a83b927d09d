"""The disturbance windows (eq 2.18) as a C++ time table: the function's numbers, to the bit."""

import math

import numpy as np

from aerialftc.systems.disturbances import DisturbanceSource, DisturbanceWindow, disturbance_at


def test_disturbance_source_is_disturbance_at_to_the_bit():
    windows = [DisturbanceWindow(0.0, 6.0, (0.1, 0.2, 0.3), (1e-3, 0.0, 2e-5)),
               DisturbanceWindow(6.0, 12.0, torque=(0.0, 4e-5, 0.0)),
               DisturbanceWindow(3.3, 7.7, (0.01, 0.0, 0.0), (0.0, 0.0, 0.3))]  # fmt: skip
    src = DisturbanceSource(windows)
    ctx = src.CreateDefaultContext()
    port = src.GetOutputPort("disturbance")
    times = [k * 1e-3 for k in range(0, 14000, 3)]
    for e in (0.0, 3.3, 6.0, 7.7, 12.0):
        times += [e, math.nextafter(e, -math.inf), math.nextafter(e, math.inf)]
    for t in times:
        ctx.SetTime(t)
        np.testing.assert_array_equal(port.Eval(ctx), disturbance_at(float(t), windows))
    ctx.SetTime(6.5)  # two windows overlap: the sum
    np.testing.assert_allclose(port.Eval(ctx), [0.01, 0, 0, 0, 4e-5, 0.3], rtol=1e-15)
    ctx.SetTime(12.0)  # t_end is outside its window
    np.testing.assert_array_equal(port.Eval(ctx), np.zeros(6))


def test_a_window_that_never_ends_is_held():
    """t_end = ∞ (allowed by DisturbanceWindow) or 1e30 builds the table and holds the window."""
    for t_end in (math.inf, 1e30):
        windows = [DisturbanceWindow(1.0, t_end, (0.1, 0.0, 0.0))]
        src = DisturbanceSource(windows)
        ctx = src.CreateDefaultContext()
        for t in (0.5, 1.0, 10.0, 1e6):
            ctx.SetTime(t)
            np.testing.assert_array_equal(src.GetOutputPort("disturbance").Eval(ctx),
                                          disturbance_at(t, windows))  # fmt: skip
