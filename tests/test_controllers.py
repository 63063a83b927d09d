"""Tests of the controller registry (aerialftc.controllers)."""

import numpy as np
import pytest

from aerialftc import controllers as C


def test_names_and_unknown_name():
    assert C.CONTROLLER_NAMES == (
        "CSMC",
        "ISMC",
        "ISMC_h",
        "ISMC_b",
        "AISMC_p",
        "AISMC_ph",
        "AISMC_r",
        "AISMC_rh",
        "CSTSMC",
        "ACSTSMC_t",
    )
    with pytest.raises(ValueError, match="choose one of CSMC, ISMC"):
        C.controller_spec("ismc_h")  # names are case-sensitive


def test_gain_outside_admissible_range_names_controller_field_and_dof():
    g = C.default_gains("ISMC_h")
    lam = g.lam.copy()
    lam[4] = 0.0
    with pytest.raises(ValueError, match=r"ISMC_h: gain lam\[pitch\]"):
        g.replace(lam=lam)
    with pytest.raises(ValueError, match=r"ISMC: gain k2\[Y\]"):
        C.ISMCGains(k1=[0.1] * 6, k2=[1, -1, 1, 1, 1, 1], c1=[1] * 6, c2=[0] * 6)
    with pytest.raises(ValueError, match=r"CSMC: gain c1 must have 6 entries"):
        C.CSMCGains(k1=[0.1] * 6, k2=[1] * 6, c1=[1] * 5)
    with pytest.raises(ValueError, match=r"CSTSMC: gain k1\[Z\]"):
        C.CSTSMCGains(k1=[1, 1, np.nan, 1, 1, 1], k2=[1] * 6, c1=[1] * 6)
    with pytest.raises(ValueError, match="alpha_max"):
        C.default_gains("AISMC_p").replace(alpha_max=[1e-4] * 6)


def test_gains_are_frozen_and_read_only():
    g = C.default_gains("ISMC")
    with pytest.raises(AttributeError):
        g.k1 = np.zeros(6)
    with pytest.raises(ValueError):
        g.k1[0] = 5.0


def test_table_6_2_and_6_3_bounds_on_large_am():
    lo, hi = C.field_bounds("AISMC_ph", "LARGE_AM")["alpha_i"]
    np.testing.assert_array_equal(hi, [5, 5, 20, 20, 20, 20])
    assert C.field_bounds("ISMC", "LARGE_AM")["k1"][1].tolist() == [1, 1, 4, 4, 4, 4]
    assert C.field_bounds("ISMC_b", "LARGE_AM")["k1"][1].tolist() == [5, 5, 20, 20, 20, 20]
    assert C.field_bounds("CSTSMC", "LARGE_AM")["k2"][1].tolist() == [15, 15, 30, 60, 60, 60]
    assert C.field_bounds("ACSTSMC_t", "LARGE_AM")["c1"][1].tolist() == [15, 15, 50, 30, 30, 30]
    # Table 5.3 on the Crazyflie: min 0.1, c2 max 5 (X, Y) / 40 (others)
    lo, hi = C.field_bounds("ISMC_b", "CRAZYFLIE")["c2"]
    assert lo.tolist() == [0.1] * 6 and hi.tolist() == [5, 5, 40, 40, 40, 40]


@pytest.mark.parametrize("name", C.CONTROLLER_NAMES)
def test_vector_round_trip_and_defaults_inside_bounds(name):
    g = C.default_gains(name, "LARGE_AM")
    C.check_tuning_bounds(g, "LARGE_AM")
    v = C.gains_to_vector(g)
    lo, hi = C.tuning_bounds(name, "LARGE_AM")
    assert v.shape == lo.shape == hi.shape == (6 * len(C.controller_spec(name).tuned),)
    assert len(C.tuning_labels(name)) == v.size
    back = C.gains_from_vector(name, v, "LARGE_AM")
    for f in C.controller_spec(name).fields:
        np.testing.assert_array_equal(getattr(back, f), getattr(g, f))
    # a population of 7 particles
    pop = np.random.default_rng(0).uniform(lo, hi, size=(7, v.size))
    gb = C.gains_from_vector(name, pop, "LARGE_AM")
    np.testing.assert_array_equal(C.gains_to_vector(gb), pop)


def test_vector_outside_bounds_is_refused():
    lo, hi = C.tuning_bounds("ISMC", "LARGE_AM")
    v = (lo + hi) / 2
    v[C.tuning_labels("ISMC").index("c2_roll")] = 11.0
    with pytest.raises(ValueError, match=r"ISMC: gain c2_roll = 11 outside"):
        C.gains_from_vector("ISMC", v, "LARGE_AM")


def test_presets_table_6_4_values_and_bounds():
    g = C.preset("table6.4/AISMC_ph")
    assert g.k2.tolist() == [4.9, 6, 4.8, 42.9, 57.7, 53.3]
    assert g.alpha_i[3] == 1e-4 and g.mu[2] == 0.01
    C.check_tuning_bounds(g, "LARGE_AM")
    r = C.preset("table6.4/AISMC_rh")
    assert r.r1_i.tolist() == [1e-6, 4.6, 18.3, 16.9, 20, 1e-6]
    C.check_tuning_bounds(r, "LARGE_AM")
    with pytest.raises(ValueError, match="unknown preset"):
        C.preset("table9.9/ISMC")


def test_crazyflie_presets():
    g = C.preset("table7.2/AISMC_ph")
    # X, Y, Z, ψ from Table 7.2; roll, pitch from Table 3.2 (k2 = 30, c1 = 2)
    assert g.alpha_max.tolist() == [2, 2, 4, 4, 4, 4]
    assert g.k2.tolist() == [5, 5, 7, 30, 30, 16.8]
    assert C.PRESETS["table7.3/AISMC_r"].vehicle_name == "CRAZYFLIE_AM"
    p3 = C.preset("table4.1/CSMC_3")
    assert (p3.k1[4], p3.k2[4], p3.c1[4]) == (6, 2, 25)
    assert (p3.k2[2], p3.k2[3], p3.k2[5]) == (8, 30, 15)  # Table 3.2
    assert C.default_gains("ISMC", "CRAZYFLIE") is C.preset("table7.2/ISMC")


def test_gains_from_mapping():
    g = C.gains_from_mapping("ISMC_h", {"k1": [0.5] * 6}, "LARGE_AM")
    assert g.k1.tolist() == [0.5] * 6
    np.testing.assert_array_equal(g.c1, C.default_gains("ISMC_h").c1)
    with pytest.raises(ValueError, match=r"unknown gain\(s\) 'lambda'; fields are k1"):
        C.gains_from_mapping("ISMC_h", {"lambda": [0.3] * 6}, "LARGE_AM")
    with pytest.raises(ValueError, match="outside tuning bounds"):
        C.gains_from_mapping("ISMC_h", {"k1": [50] * 6}, "LARGE_AM", within_tuning_bounds=True)
    with pytest.raises(ValueError, match="unknown vehicle"):
        C.gains_from_mapping("ISMC_h", {}, "HELICOPTER")
