"""Tests of the pure sliding-mode functions (aerialftc.systems.smc) against closed forms."""

import numpy as np
import pytest

from aerialftc.controllers import CONTROLLER_NAMES, default_gains
from aerialftc.frames import euler_rates, rotation_body_to_world
from aerialftc.systems import smc
from aerialftc.systems.smc import SMCState, VehicleTerms, initial_state, smc_update
from aerialftc.vehicles import GRAVITY, LARGE_AM

VT = VehicleTerms.from_vehicle(LARGE_AM)
DT = 0.002
RNG = np.random.default_rng(7)


# -- reaching functions and surfaces -------------------------------------------------------------
def test_reaching_functions_closed_forms():
    s = np.array([-2.0, -0.1, 0.0, 0.05, 3.0])
    lam = 0.2
    np.testing.assert_array_equal(smc.reaching_function("sgn", s), [-1, -1, 0, 1, 1])  # 3.20
    np.testing.assert_allclose(smc.reaching_function("tanh", s, lam), np.tanh(s / lam))  # 3.22
    np.testing.assert_allclose(smc.reaching_function("sat", s, lam), [-1, -0.5, 0, 0.25, 1])
    with pytest.raises(ValueError, match="reaching"):
        smc.reaching_function("cubic", s)


def test_control_law_makes_surface_derivative_the_reaching_law():
    """ṡ of 3.30 under ẍ = f + bU (3.9, δ = 0) with U from 3.31 equals −k1σ − k2s (3.34)."""
    B = 50
    e, e_dot, acc_d, f, integ = (RNG.normal(size=(B, 6)) for _ in range(5))
    b_inv = RNG.uniform(0.5, 2.0, size=(B, 6))
    c1, c2, k1, k2 = (RNG.uniform(0.1, 5.0, size=(B, 6)) for _ in range(4))
    s = smc.integral_surface(e, e_dot, integ, c1, c2)
    sigma = smc.reaching_function("sgn", s)
    U = smc.equivalent_control(b_inv, e, e_dot, acc_d, f, c1, c2) + smc.corrective_control(
        b_inv, s, sigma, k1, k2
    )
    x_ddot = f + U / b_inv
    s_dot = c1 * e_dot + x_ddot - acc_d + c2 * e  # 3.30
    np.testing.assert_allclose(s_dot, -k1 * sigma - k2 * s, atol=1e-12)
    np.testing.assert_allclose(smc.classical_surface(e, e_dot, c1), c1 * e + e_dot)


# -- cascade -------------------------------------------------------------------------------------
def test_virtual_to_attitude_inverts_3_4_3_5():
    B = 200
    u_x, u_y = RNG.uniform(-3, 3, B), RNG.uniform(-3, 3, B)
    psi = RNG.uniform(-np.pi, np.pi, B)
    u1 = RNG.uniform(1.5, 3.0, B) * LARGE_AM.mass * GRAVITY
    att = smc.virtual_to_attitude(u_x, u_y, u1, psi, LARGE_AM.mass, max_tilt=1.5)
    back = smc.attitude_to_virtual(att[:, 0], att[:, 1], psi, u1, LARGE_AM.mass)
    np.testing.assert_allclose(back[0], u_x, atol=1e-12)
    np.testing.assert_allclose(back[1], u_y, atol=1e-12)


def test_3_4_3_5_is_the_thrust_direction_and_positive_pitch_points_to_minus_x():
    euler = RNG.uniform(-0.6, 0.6, size=(20, 3))
    u1 = 7.0
    ux, uy = smc.attitude_to_virtual(euler[:, 0], euler[:, 1], euler[:, 2], u1, 2.0)
    z_body = rotation_body_to_world(euler)[:, :, 2]
    np.testing.assert_allclose(ux, z_body[:, 0] * u1 / 2.0, atol=1e-14)
    np.testing.assert_allclose(uy, z_body[:, 1] * u1 / 2.0, atol=1e-14)
    ux, _ = smc.attitude_to_virtual(0.0, 0.2, 0.0, u1, 2.0)
    assert ux < 0  # thesis pitch is nose-up positive: thrust tilts towards −X
    att = smc.virtual_to_attitude(-1.0, 0.0, 2.0 * GRAVITY, 0.0, 2.0)
    assert att[1] > 0 and abs(att[0]) < 1e-15  # to accelerate towards −X, pitch up


def test_tilt_guard_limits_desired_angles():
    att = smc.virtual_to_attitude(100.0, -100.0, GRAVITY, 0.0, 1.0, max_tilt=0.3)
    np.testing.assert_allclose(np.abs(att), 0.3, atol=1e-12)


def test_coriolis_terms_match_rigid_body_in_thesis_angles():
    """a_2..a_4 (3.13) equal the torque-free Euler equations at zero attitude, θ = −θ_rh."""
    I = np.array([LARGE_AM.I_xx, LARGE_AM.I_yy, LARGE_AM.I_zz])
    w_rh = np.array([0.7, -0.4, 1.3])
    w_dot_rh = -np.cross(w_rh, I * w_rh) / I
    pose = np.zeros(6)
    rates = np.zeros(6)
    rates[3:] = euler_rates(np.zeros(3), w_rh)  # (φ̇, θ̇, ψ̇) in thesis angles
    f, b_inv = smc.model_terms(VT, pose, rates)
    np.testing.assert_allclose(f[3:], w_dot_rh * [1, -1, 1], rtol=1e-12)
    np.testing.assert_allclose(f[:3], [0, 0, -GRAVITY])
    np.testing.assert_allclose(b_inv, [1, 1, LARGE_AM.mass, *I])


# -- one update: closed forms --------------------------------------------------------------------
def _hover_state(z=1.0):
    x = np.zeros(21)
    x[2] = z
    return x


def _reference(z=1.0):
    r = np.zeros(12)
    r[2] = z
    return r


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_at_reference_hover_thrust_and_zero_surface(name):
    g = default_gains(name)
    U, s, att, _ = smc_update(name, VT, g, _hover_state(), _reference(), initial_state(name, g), DT)
    np.testing.assert_allclose(U, [LARGE_AM.mass * GRAVITY, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(s, 0, atol=1e-15)
    np.testing.assert_allclose(att, 0, atol=1e-15)


def test_csmc_height_error_closed_form():
    g = default_gains("CSMC")
    x = _hover_state(0.8)
    x[8] = 0.1  # Ż
    U, s, _, _ = smc_update("CSMC", VT, g, x, _reference(), initial_state("CSMC", g), DT)
    e, ed = -0.2, 0.1
    s_z = g.c1[2] * e + ed  # 3.15
    u1 = LARGE_AM.mass * (-g.k1[2] * np.sign(s_z) - g.k2[2] * s_z - g.c1[2] * ed + GRAVITY)
    assert s[2] == pytest.approx(s_z, abs=1e-14)
    assert U[0] == pytest.approx(u1, rel=1e-13)  # 3.26 with a1 = −g, b1 = 1/m at zero tilt


def test_batched_update_equals_individual_updates():
    name = "AISMC_rh"
    g = default_gains(name)
    B = 4
    x = np.tile(_hover_state(), (B, 1)) + RNG.normal(scale=0.05, size=(B, 21))
    r = np.tile(_reference(), (B, 1))
    gb = g.replace(k2=g.k2 * RNG.uniform(0.5, 1.0, size=(B, 1)))
    cs = initial_state(name, gb, (B,))
    for _ in range(3):
        Ub, sb, ab, cs_next = smc_update(name, VT, gb, x, r, cs, DT)
        for i in range(B):
            gi = g.replace(k2=gb.k2[i])
            ci = SMCState(*(np.asarray(a)[i] for a in cs))
            Ui, si, ai, ni = smc_update(name, VT, gi, x[i], r[i], ci, DT)
            np.testing.assert_allclose(Ub[i], Ui, rtol=1e-14, atol=1e-14)
            np.testing.assert_allclose(sb[i], si, rtol=1e-14, atol=1e-14)
            np.testing.assert_allclose(cs_next.r0[i], ni.r0, rtol=1e-14)
        cs = cs_next


def test_integral_state_is_forward_euler():
    g = default_gains("ISMC")
    cs = initial_state("ISMC", g)
    x = _hover_state(0.9)
    for k in range(5):
        _, s, _, cs = smc_update("ISMC", VT, g, x, _reference(), cs, DT)
        # s at step k uses ∫e of step k: −0.1·k·dt
        assert s[2] == pytest.approx(g.c1[2] * -0.1 + g.c2[2] * (-0.1 * k * DT), abs=1e-14)
    np.testing.assert_allclose(cs.integral[2], -0.1 * 5 * DT, rtol=1e-14)


def test_attitude_filter_tracks_a_ramp():
    """The derivative filter's rate converges to the slope of a ramp in φ_d (and acc → 0)."""
    slope, omega = 0.3, 50.0
    pos = rate = np.zeros(2)
    started = 0.0
    for k in range(2000):
        att = np.array([slope * k * DT, -slope * k * DT])
        r, a, pos, rate = smc.attitude_reference_filter(att, pos, rate, started, DT, omega)
        started = 1.0
    np.testing.assert_allclose(r, [slope, -slope], rtol=1e-6)
    np.testing.assert_allclose(a, 0.0, atol=1e-6)


# -- adaptation laws against their ODEs ----------------------------------------------------------
class _P:  # minimal gain object for the laws
    pass


def test_plestan_rises_above_mu_falls_below_and_keeps_floor():
    eta, mu, alpha_m, eta_D, alpha0 = 2.0, 0.2, 0.05, 1e-3, 0.3
    s_hi, s_lo, t_switch = 0.6, 0.15, 1.0
    alpha = np.array([alpha0])
    a_hist = []
    n = 4000
    for k in range(n):
        s = np.array([s_hi if k * DT < t_switch else -s_lo])  # |s| > μ for 1 s, then < μ
        rate = smc.plestan_gain_rate(alpha, s, eta, mu, alpha_m, eta_D)
        alpha = smc.projected_euler_step(alpha, rate, DT, alpha_m)
        a_hist.append(alpha[0])
    a = np.array(a_hist)
    t = (np.arange(n) + 1) * DT
    rising = t <= t_switch + 1e-12
    # 3.37 with constant |s| > μ: α = α0 + η_α·|s|·t (Euler is exact for a constant rate)
    np.testing.assert_allclose(a[rising], alpha0 + eta * s_hi * t[rising], rtol=1e-12)
    peak = alpha0 + eta * s_hi * t_switch
    t_floor = t_switch + (peak - alpha_m) / (eta * s_lo)
    falling = (t > t_switch) & (t < t_floor - 2 * DT)
    # then α̇ = −η_α·|s| until the floor α_m
    np.testing.assert_allclose(a[falling], peak - eta * s_lo * (t[falling] - t_switch), rtol=1e-9)
    assert np.all(np.diff(a[~rising]) <= eta_D * DT + 1e-15)
    assert a.min() >= alpha_m
    late = t > t_floor + 0.1
    assert late.sum() > 500
    # on the floor: α ≤ α_m gives α̇ = η_D, above it α̇ < 0 and the step is projected on α_m
    assert np.all(np.abs(a[late] - alpha_m) <= eta_D * DT + 1e-15)


def test_plestan_below_floor_rises_at_eta_D_and_ceiling_holds():
    alpha = np.array([0.01])
    rate = smc.plestan_gain_rate(alpha, np.array([5.0]), 1.0, 0.1, 0.02, 0.3)
    assert rate[0] == 0.3  # α ≤ α_m: α̇ = η_D (3.37)
    a = np.array([0.95])
    for _ in range(100):
        a = smc.projected_euler_step(
            a, smc.plestan_gain_rate(a, 4.0, 2.0, 0.1, 0.0, 0.0), DT, 0.0, 1.0
        )
    assert a[0] == 1.0


def test_roy_rates_follow_closed_form_for_constant_s_e():
    S, E, rho0, rho1, r00, r10 = 0.4, 0.25, 3.0, 2.0, 1.0, 0.0
    r0, r1 = np.array([r00]), np.array([r10])
    n = 1500
    for _ in range(n):
        d0, d1 = smc.roy_gain_rates(r0, r1, np.array([S]), np.array([-E]), rho0, rho1)
        r0 = smc.projected_euler_step(r0, d0, DT, 1e-3)
        r1 = smc.projected_euler_step(r1, d1, DT, 1e-7)
    t = n * DT
    # exact discrete solution of forward Euler and the ODE's closed form (3.45–3.46)
    r0_disc = S / rho0 + (r00 - S / rho0) * (1 - rho0 * DT) ** n
    r1_disc = S * E / rho1 + (r10 - S * E / rho1) * (1 - rho1 * DT) ** n
    np.testing.assert_allclose(r0, r0_disc, rtol=1e-12)
    np.testing.assert_allclose(r1, r1_disc, rtol=1e-12)
    np.testing.assert_allclose(r0, S / rho0 + (r00 - S / rho0) * np.exp(-rho0 * t), rtol=1e-3)
    np.testing.assert_allclose(r1, S * E / rho1 * (1 - np.exp(-rho1 * t)), rtol=1e-3)
    assert smc.roy_gain(r0, r1, -E) == pytest.approx(r0 + r1 * E)  # 3.44


def test_roy_floor():
    r0 = np.array([0.01])
    for _ in range(1000):
        d0, _ = smc.roy_gain_rates(r0, r0, np.zeros(1), np.zeros(1), 40.0, 40.0)
        r0 = smc.projected_euler_step(r0, d0, DT, 0.005)
    assert r0[0] == pytest.approx(0.005)


def test_shtessel_in_the_update_keeps_beta_eta_beta_alpha():
    """ACSTSMC_t: α follows 3.76 and U_B integrates −η_β·α·sgn(s) (3.74, 3.77)."""
    name = "ACSTSMC_t"
    g = default_gains(name)
    cs = initial_state(name, g)
    x = _hover_state(0.7)  # s_Z = c1·(−0.3) = −0.9, |s| > μ
    u_b_expected = np.zeros(6)
    alpha_expected = g.alpha_i.copy()
    for _ in range(50):
        _, s, _, cs_new = smc_update(name, VT, g, x, _reference(), cs, DT)
        beta = smc.shtessel_beta(cs.alpha, g.eta_beta)
        np.testing.assert_allclose(beta, g.eta_beta * cs.alpha)
        u_b_expected = u_b_expected - DT * beta * np.sign(s)
        alpha_expected = alpha_expected + DT * np.where(
            alpha_expected > g.alpha_m, g.eta_alpha * np.sign(np.abs(s) - g.mu), g.eta_D
        )
        cs = cs_new
    np.testing.assert_allclose(cs.u_b, u_b_expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(cs.alpha, alpha_expected, rtol=1e-12)
    assert cs.alpha[2] > g.alpha_i[2]  # |s_Z| > μ: the gain grows


# -- closed loop on a rigid quadrotor (test-only model: true U applied directly) -----------------
def _rigid_flight(name, gains, reference_at, T, x0, B):
    """Rigid-body quadrotor, thesis coordinates, semi-implicit Euler at the control rate."""
    m = LARGE_AM.mass
    inertia = np.array([LARGE_AM.I_xx, LARGE_AM.I_yy, LARGE_AM.I_zz])
    p = np.array(x0[:, :3], dtype=float)
    eul = np.array(x0[:, 3:6], dtype=float)
    v = np.zeros((B, 3))
    w = np.zeros((B, 3))  # right-handed body rates
    acc = np.zeros((B, 3))
    eul_acc = np.zeros((B, 3))
    cs = initial_state(name, gains, (B,))
    n = int(round(T / DT))
    log = np.empty((n, B, 6))
    for k in range(n):
        rates = euler_rates(eul, w)
        state = np.concatenate([p, eul, v, rates, acc, eul_acc, w * [1, -1, 1]], axis=-1)
        U, _, _, cs = smc_update(name, VT, gains, state, reference_at(k * DT), cs, DT)
        log[k] = state[:, :6]
        torque = np.stack([U[:, 1], -U[:, 2], U[:, 3]], axis=-1)  # U3 is about −y
        acc = rotation_body_to_world(eul)[:, :, 2] * (U[:, :1] / m) - [0, 0, GRAVITY]
        v = v + DT * acc
        p = p + DT * v
        w = w + DT * (torque - np.cross(w, inertia * w)) / inertia
        new_rates = euler_rates(eul, w)
        eul_acc = (new_rates - rates) / DT
        eul = eul + DT * new_rates
    return log


def test_ismc_holds_hover_and_tracks_x_step_on_large_am():
    g = default_gains("ISMC", "LARGE_AM")
    x0 = np.array([[0.1, -0.1, 0.8, 0.05, -0.05, 0.1], [0, 0, 1, 0, 0, 0]])

    def reference_at(t):
        r = np.zeros((2, 12))
        r[:, 2] = 1.0
        r[1, 0] = 1.0 if t >= 0.5 else 0.0  # row 1: 1 m step in X at 0.5 s
        return r

    log = _rigid_flight("ISMC", g, reference_at, 10.0, x0, 2)
    t = np.arange(log.shape[0]) * DT
    late = t >= 8.0
    hover = log[late, 0]
    np.testing.assert_allclose(hover[:, :3], [[0, 0, 1]] * late.sum(), atol=5e-3)
    # the sgn term of X, Y (k1 = 0.3 m/s²) chatters φ_d, θ_d by about ±k1/g = ±0.03 rad (Ch 3.4.5)
    np.testing.assert_allclose(hover[:, 3:5], 0, atol=1.5 * g.k1[0] / GRAVITY)
    np.testing.assert_allclose(hover[:, 5], 0, atol=5e-3)
    step = log[:, 1]
    assert np.all(np.abs(step[late, 0] - 1.0) < 0.02)
    assert step[:, 0].max() < 1.3  # bounded overshoot for a raw 1 m step
    assert np.abs(step[:, 2] - 1.0).max() < 0.02  # height held during the manoeuvre
    assert np.abs(step[:, 4]).max() < 0.7  # pitch stays near the 30° tilt guard


@pytest.mark.slow
@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_every_default_flies_the_x_step(name):
    g = default_gains(name, "LARGE_AM")
    x0 = np.array([[0, 0, 1, 0, 0, 0.0]])

    def reference_at(t):
        r = np.zeros((1, 12))
        r[:, 2] = 1.0
        r[:, 0] = 1.0
        return r

    log = _rigid_flight(name, g, reference_at, 12.0, x0, 1)
    assert np.all(np.abs(log[-500:, 0, 0] - 1.0) < 0.03)
    assert np.abs(log[:, 0, 2] - 1.0).max() < 0.05


# -- shape and field checks before the kernel runs -----------------------------------------------
def test_short_reference_inside_a_buffer_is_refused_not_read_past():
    """A 4-wide reference sliced from a larger buffer: the kernel would read the neighbours
    (U1 8.01 with zeros beside it, 57.85 with fives); the wrapper refuses it in one line."""
    g = default_gains("ISMC")
    buf = np.full(16, 5.0)
    buf[:4] = [0.0, 0.0, 1.0, 0.0]
    with pytest.raises(ValueError, match=r"^reference .* last axis of 12, got shape \(4,\)$"):
        smc_update("ISMC", VT, g, _hover_state(), buf[:4], initial_state("ISMC", g), DT)
    with pytest.raises(ValueError, match=r"^state must have a last axis of 21"):
        smc_update("ISMC", VT, g, _hover_state()[:18], _reference(), initial_state("ISMC", g), DT)
    with pytest.raises(ValueError, match="pose must have a last axis of 6"):
        smc.model_terms(VT, np.zeros(5), np.zeros(6))
    with pytest.raises(ValueError, match="packed gains must have shape"):
        smc_update("ISMC", VT, smc.pack_gains(g)[:12], _hover_state(), _reference(),
                   initial_state("ISMC", g), DT)  # fmt: skip
    with pytest.raises(ValueError, match="batch axes do not broadcast"):
        smc_update("ISMC", VT, g, np.zeros((3, 21)), np.zeros((2, 12)),
                   initial_state("ISMC", g), DT)  # fmt: skip


def test_gains_missing_a_field_the_structure_needs_is_an_error_not_nan():
    cst = default_gains("CSTSMC")  # k1, k2, c1: no adaptive fields
    with pytest.raises(ValueError, match=r"ACSTSMC_t needs gain\(s\) eta_alpha, .*eta_beta"):
        smc_update("ACSTSMC_t", VT, cst, _hover_state(), _reference(),
                   initial_state("CSTSMC", cst), DT)  # fmt: skip
    with pytest.raises(ValueError, match=r"ISMC needs gain\(s\) c2 \(missing or NaN\)"):
        smc_update("ISMC", VT, smc.pack_gains(default_gains("CSMC")), _hover_state(),
                   _reference(), initial_state("ISMC", cst), DT)  # fmt: skip
    with pytest.raises(ValueError, match=r"initial_state: ACSTSMC_t needs gain\(s\) alpha_i"):
        initial_state("ACSTSMC_t", cst)
    with pytest.raises(ValueError, match="needs a boundary-layer width lam > 0"):
        smc.reaching_function("tanh", 1.0)
    with pytest.raises(ValueError, match="needs a boundary-layer width lam > 0"):
        smc.reaching_function("sat", 1.0, 0.0)
    # every registry controller's own gains carry what its structure needs
    for name in CONTROLLER_NAMES:
        g = default_gains(name)
        assert not np.isnan(smc.pack_gains(g, name)[[smc.GAIN_FIELDS.index(f) for f in
                            smc.required_gain_fields(name)]]).any()  # fmt: skip


# -- closed forms of U for the super-twisting and adaptive laws ----------------------------------
def _z_yaw_case():
    """Level vehicle, X and Y on their reference (so φ_d = θ_d = 0): Z 5 cm low and rising,
    yaw 0.1 rad off and turning, with a desired Z acceleration."""
    x = _hover_state(0.95)
    x[5], x[8], x[11] = 0.1, 0.2, -0.3  # ψ, Ż, ψ̇
    r = _reference(1.0)
    r[10] = 0.4  # Z̈_d
    e = np.array([-0.05, 0.1])  # Z, ψ errors (3.17)
    e_dot = np.array([0.2, -0.3])
    acc_d = np.array([0.4, 0.0])
    f = np.array([-GRAVITY, 0.0])  # a_1; a_4 = 0 at zero roll and pitch rates (3.13)
    b_inv = np.array([LARGE_AM.mass, LARGE_AM.I_zz])  # 1/b_1 at φ = θ = 0, 1/b_4
    return x, r, e, e_dot, acc_d, f, b_inv


ZY = [2, 5]  # Z, yaw among the six DoFs; U1 and U4 among the four inputs
UZY = [0, 3]


@pytest.mark.parametrize("name", ["CSTSMC", "ACSTSMC_t"])
def test_super_twisting_U_closed_form_over_two_steps(name):
    """U = b⁻¹(−c1 ė + ẍ_d − f − k √|s| sgn s + U_B), U̇_B = −β sgn s (3.60–3.61, 3.74–3.77);
    CSTSMC: k = k1, β = k2; ACSTSMC_t: k = α, β = η_β α, α̇ = η_α sgn(|s| − μ) above α_m."""
    x, r, e, e_dot, acc_d, f, b_inv = _z_yaw_case()
    g = default_gains(name)
    cs = initial_state(name, g)
    c1 = np.asarray(g.c1)[ZY]
    s = c1 * e + e_dot  # 3.15
    u_b = np.zeros(2)
    alpha = np.asarray(g.alpha_i)[ZY].astype(float) if name == "ACSTSMC_t" else None
    for _ in range(2):
        U, s_got, _, cs = smc_update(name, VT, g, x, r, cs, DT)
        np.testing.assert_allclose(s_got[ZY], s, rtol=1e-14)
        k = np.asarray(g.k1)[ZY] if alpha is None else alpha
        beta = np.asarray(g.k2)[ZY] if alpha is None else np.asarray(g.eta_beta)[ZY] * alpha
        expected = b_inv * (-c1 * e_dot + acc_d - f - k * np.sqrt(np.abs(s)) * np.sign(s) + u_b)
        np.testing.assert_allclose(U[UZY], expected, rtol=1e-12)
        u_b = u_b - DT * beta * np.sign(s)
        np.testing.assert_allclose(cs.u_b[ZY], u_b, rtol=1e-12, atol=1e-15)
        if alpha is not None:
            rate = np.where(
                alpha > np.asarray(g.alpha_m)[ZY],
                np.asarray(g.eta_alpha)[ZY] * np.sign(np.abs(s) - np.asarray(g.mu)[ZY]),
                np.asarray(g.eta_D)[ZY],
            )  # 3.76
            alpha = np.clip(alpha + DT * rate, np.asarray(g.alpha_m)[ZY], None)
            np.testing.assert_allclose(cs.alpha[ZY], alpha, rtol=1e-12)


def test_plestan_and_roy_adaptive_U_closed_form_over_two_steps():
    """AISMC_p: U = b⁻¹(U_eq − α sgn s − k2 s), α̇ = η_α |s| sgn(|s| − μ) above α_m (3.36–3.37);
    AISMC_r: α = r0 + r1 |e|, ṙ0 = |s| − ρ0 r0, ṙ1 = |s||e| − ρ1 r1 (3.44–3.46); s of 3.30."""
    x, r, e, e_dot, acc_d, f, b_inv = _z_yaw_case()
    for name in ("AISMC_p", "AISMC_r"):
        g = default_gains(name)
        cs = initial_state(name, g)
        c1, c2, k2 = (np.asarray(getattr(g, a))[ZY] for a in ("c1", "c2", "k2"))
        integral = np.zeros(2)
        if name == "AISMC_p":
            alpha = np.asarray(g.alpha_i)[ZY].astype(float)
        else:
            r0, r1 = (np.asarray(getattr(g, a))[ZY].astype(float) for a in ("r0_i", "r1_i"))
        for _ in range(2):
            U, _, _, cs = smc_update(name, VT, g, x, r, cs, DT)
            s = c1 * e + e_dot + c2 * integral  # 3.30
            gain = alpha if name == "AISMC_p" else r0 + r1 * np.abs(e)  # 3.44
            u_eq = -c1 * e_dot - c2 * e + acc_d - f  # 3.31
            np.testing.assert_allclose(
                U[UZY], b_inv * (u_eq - gain * np.sign(s) - k2 * s), rtol=1e-12
            )
            integral = integral + DT * e
            if name == "AISMC_p":
                m = np.asarray(g.alpha_m)[ZY]
                rate = np.where(
                    alpha > m,
                    np.asarray(g.eta_alpha)[ZY] * np.abs(s) * np.sign(np.abs(s) - g.mu[ZY]),
                    np.asarray(g.eta_D)[ZY],
                )  # 3.37
                alpha = np.clip(alpha + DT * rate, m, np.asarray(g.alpha_max)[ZY])
                np.testing.assert_allclose(cs.alpha[ZY], alpha, rtol=1e-12)
            else:
                r0 = np.maximum(r0 + DT * (np.abs(s) - g.rho0[ZY] * r0), g.r0_m[ZY])  # 3.45
                r1 = np.maximum(
                    r1 + DT * (np.abs(s) * np.abs(e) - g.rho1[ZY] * r1), g.r1_m[ZY]
                )  # 3.46
                np.testing.assert_allclose(cs.r0[ZY], r0, rtol=1e-12)
                np.testing.assert_allclose(cs.r1[ZY], r1, rtol=1e-12)
