"""Stability at the extremes: dt at the stability limits, huge stiffness and mass ratios, tiny dt,
coordinates far from the origin, degenerate geometry (zero lengths, coincident bodies), the
buoyancy boundaries and immovable particles in every force model.

Each test states the physics it checks and why its tolerance separates right from wrong.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from motes.components import Anchor, Buoyancy, Damping, Drag, Gravitating, Mass, Position, Velocity
from motes.ecs import BlowUpError, World
from motes.ecs.registry import integrator_class, integrators

NO_GRAVITY = (0.0, 0.0, 0.0)
G_VEC = np.array([0.0, 0.0, -9.807])
ALL = sorted(integrators())
# Integrators with a finite, positive stability limit omega dt < stable_omega_dt.
# Not the adaptive ones: their substeps keep any frame dt stable (their limit, one substep's, is
# for information).
CONDITIONAL = sorted(
    name
    for name, cls in integrators().items()
    if 0.0 < cls.stable_omega_dt < math.inf and not cls.adaptive
)
HAS_IMPLICIT = "implicit-euler" in integrators()


def forces_now(world: World) -> np.ndarray:
    out = np.zeros_like(world.positions)
    world.view.evaluator(world.view.columns.state, out)
    return out


def anchored(integrator: str, k: float = 1.0, m: float = 1.0, x0: float = 1.0) -> World:
    """x'' = -(k/m) x: a particle on a zero-rest-length anchor at the origin, no gravity."""
    world = World(gravity=NO_GRAVITY, integrator=integrator)
    world.spawn(Position(x0, 0.0, 0.0), Mass(m), Anchor((0.0, 0.0, 0.0), k, 0.0))
    return world


def amplitudes(world: World, omega: float, dt: float, steps: int, stop: float = math.inf):
    """Phase-space amplitude sqrt(x^2 + (v / omega)^2) after each step (stops past ``stop``).

    Returns (amplitudes, blew_up): ``blew_up`` is True if the world's guard raised BlowUpError.
    """
    out = []
    for _ in range(steps):
        try:
            world.step(dt)
        except BlowUpError:
            return np.array(out), True
        x, v = world.positions[0, 0], world.velocities[0, 0]
        out.append(math.hypot(x, v / omega))
        if not out[-1] <= stop:
            break
    return np.array(out), False


def crossing_times(signal: np.ndarray, dt: float) -> np.ndarray:
    """Times (s) at which ``signal`` (sampled at t = (i + 1) dt) changes sign, interpolated."""
    s = np.asarray(signal)
    i = np.flatnonzero(np.sign(s[1:]) != np.sign(s[:-1]))
    frac = s[i] / (s[i] - s[i + 1])
    return (i + 1 + frac) * dt


def measured_period(signal: np.ndarray, dt: float) -> float:
    """Period from a least-squares fit of the zero crossings (half a period apart)."""
    t = crossing_times(signal, dt)
    assert t.size >= 6, "too few oscillations to measure a period"
    slope = np.polyfit(np.arange(t.size), t, 1)[0]
    return 2.0 * slope


# --- dt at the stability limits ------------------------------------------------------------------


def test_registered_limits_are_the_textbook_values():
    # Oscillator stability of each method's amplification matrix: |lambda| <= 1 iff omega dt < 2
    # for both symplectic methods (trace 2 - z^2), |R(iz)| <= 1 iff z <= 2 sqrt(2) for RK4.
    expected = {"semi-implicit-euler": 2.0, "velocity-verlet": 2.0, "rk4": 2.0 * math.sqrt(2.0)}
    for name, limit in expected.items():
        assert integrator_class(name).stable_omega_dt == pytest.approx(limit, rel=1e-15)
    assert integrator_class("explicit-euler").stable_omega_dt == 0.0
    if HAS_IMPLICIT:
        assert integrator_class("implicit-euler").stable_omega_dt == math.inf


@pytest.mark.parametrize("integrator", CONDITIONAL)
def test_just_inside_the_limit_stays_bounded(integrator):
    # At 0.95 of the limit the symplectic methods keep the amplitude within sqrt((2+z)/(2-z)) =
    # 6.2 (semi-implicit Euler, its invariant ellipse) or 1/sqrt(1 - z^2/4) = 3.2 (Verlet) of the
    # start, and RK4 decays; 20x over 2000 steps would take a spectral radius > 1.0015.
    omega, k, m = math.sqrt(7.0 / 3.0), 7.0, 3.0
    dt = 0.95 * integrator_class(integrator).stable_omega_dt / omega
    world = anchored(integrator, k=k, m=m, x0=1.0)
    amp, blew_up = amplitudes(world, omega, dt, 2000)
    assert not blew_up
    assert amp.size == 2000
    assert np.all(np.isfinite(amp)) and amp.max() < 20.0


@pytest.mark.parametrize("integrator", CONDITIONAL)
def test_just_outside_the_limit_grows_without_bound(integrator):
    # At 1.05 of the limit the spectral radius is 1.88 (symplectic Euler and Verlet, z = 2.1),
    # 1.41 (RK4, z = 2.97), 2.03 (Forest-Ruth, z = 1.65) or 1.23 (PEFRL, z = 3.14): the
    # amplitude passes 1e6 within ~25 to ~70 steps; 2000 is ample.
    omega, k, m = math.sqrt(7.0 / 3.0), 7.0, 3.0
    dt = 1.05 * integrator_class(integrator).stable_omega_dt / omega
    world = anchored(integrator, k=k, m=m, x0=1.0)
    amp, blew_up = amplitudes(world, omega, dt, 2000, stop=1e6)
    assert blew_up or amp[-1] > 1e6
    # Steady growth, not a transient: over the last 10 steps before stopping the amplitude grew
    # by more than 1.2 ** 10, as only a spectral radius > 1.2 explains.
    assert amp[-1] / amp[-11] > 1.2**10


def test_blow_up_past_the_limit_is_reported_by_the_guard():
    omega = 1.0
    dt = 1.05 * integrator_class("semi-implicit-euler").stable_omega_dt / omega
    world = anchored("semi-implicit-euler")
    with pytest.raises(BlowUpError) as caught:
        world.run(2000, dt)
    error = caught.value
    assert error.entity == int(world.entity_ids[0])
    # |lambda| = 1.878 per step: the state passes float32 max (3.4e38) after about 140 steps.
    assert 100 < error.frame < 200
    assert "omega dt = 2.1" in str(error)


def test_explicit_euler_grows_at_any_dt():
    # Its map is sqrt(1 + z^2) times a rotation: the amplitude grows by exactly that every step,
    # however small dt is (limit 0).
    assert integrator_class("explicit-euler").stable_omega_dt == 0.0
    z, steps = 0.01, 2000
    world = anchored("explicit-euler")
    amp, blew_up = amplitudes(world, 1.0, z, steps)
    assert not blew_up
    assert np.all(np.diff(amp) > 0.0) and amp[0] > 1.0
    assert amp[-1] == pytest.approx((1.0 + z * z) ** (steps / 2), rel=1e-9)
    # At z = 0.2 the growth 1.0198 per step passes 1e6 in about 700 steps.
    amp, blew_up = amplitudes(anchored("explicit-euler"), 1.0, 0.2, 2000, stop=1e6)
    assert blew_up or amp[-1] > 1e6


@pytest.mark.skipif(not HAS_IMPLICIT, reason="implicit-euler is not registered")
def test_implicit_euler_is_bounded_at_a_hundred_times_the_explicit_limit():
    # z = 200: each step multiplies the energy by 1 / (1 + z^2), so the amplitude never grows.
    omega = math.sqrt(7.0 / 3.0)
    dt = 100.0 * 2.0 / omega
    world = anchored("implicit-euler", k=7.0, m=3.0)
    amp, blew_up = amplitudes(world, omega, dt, 2000)
    assert not blew_up and amp.size == 2000
    assert np.all(np.isfinite(amp))
    assert amp.max() <= 1.0
    # Monotone decay down to the underflow range: below ~1e-162 the squared norm of the solve's
    # right-hand side underflows to 0 and the step keeps the velocity (a harmless wobble at the
    # 1e-162 level, bounded: once the state grows past it the solve resumes).
    big = amp > 1e-150
    assert big[:60].all()
    assert np.all(np.diff(amp[big]) <= 0.0)
    assert amp[-1000:].max() < 1e-150


# --- stiffness -----------------------------------------------------------------------------------


@pytest.mark.parametrize("k", [1e3, 1e6, 1e9])
@pytest.mark.parametrize("integrator", ALL)
def test_stiff_anchor_stays_bounded_inside_the_limit(integrator, k):
    m, x0 = 1.0, 1e-3
    omega = math.sqrt(k / m)
    limit = integrator_class(integrator).stable_omega_dt
    if limit == 0.0:
        z = 1e-3  # explicit Euler: small enough that 2000 steps grow it by only 0.1 %
    elif math.isinf(limit):
        z = 100.0  # implicit: far past any explicit limit
    else:
        z = 0.9 * limit
    world = anchored(integrator, k=k, m=m, x0=x0)
    amp, blew_up = amplitudes(world, omega, z / omega, 2000)
    assert not blew_up and np.all(np.isfinite(world.positions))
    # Bounds of the invariant ellipse at z = 0.9 limit: 4.4 (semi-implicit Euler), 2.3 (Verlet).
    assert amp.max() < 20.0 * x0


@pytest.mark.parametrize("k", [1.0, 1e3, 1e6, 1e9])
def test_stiff_anchor_period_is_two_pi_sqrt_m_over_k_with_rk4(k):
    # RK4 at dt = T/64 (z = 0.098) has a phase error ~z^4/120 per radian, 1e-6 relative; the
    # fitted zero crossings add < 1e-5. A stiffness or mass off by even 0.2 % fails 1e-4.
    m, x0 = 2.5, 1e-3
    period = 2.0 * math.pi * math.sqrt(m / k)
    dt = period / 64
    world = anchored("rk4", k=k, m=m, x0=x0)
    x = []
    for _ in range(64 * 10):
        world.step(dt)
        x.append(world.positions[0, 0])
    x = np.array(x)
    assert np.all(np.isfinite(x)) and np.abs(x).max() <= x0
    assert measured_period(x, dt) == pytest.approx(period, rel=1e-4)


# --- mass ratio 1e9 ------------------------------------------------------------------------------


def light_and_heavy(integrator: str):
    m1, m2, k, rest = 1e-3, 1e6, 10.0, 1.0
    world = World(gravity=NO_GRAVITY, integrator=integrator)
    light = world.spawn(Position(1.1, 0.0, 0.0), Mass(m1))
    heavy = world.spawn(Position(0.0, 0.0, 0.0), Mass(m2))
    world.connect(light, heavy, stiffness=k, rest_length=rest)
    mu = m1 * m2 / (m1 + m2)
    return world, m1, m2, math.sqrt(k / mu)


@pytest.mark.parametrize("integrator", ALL)
def test_mass_ratio_of_a_billion_conserves_momentum_and_centre_of_mass(integrator):
    world, m1, m2, omega = light_and_heavy(integrator)
    dt = (2.0 * math.pi / omega) / 100  # z = 0.063: inside every limit but explicit Euler's
    light0, heavy0 = world.positions[0, 0], world.positions[1, 0]
    p_max, worst_p, worst_com, d1_max = 0.0, 0.0, 0.0, 0.0
    for _ in range(1000):
        world.step(dt)
        v1, v2 = world.velocities[0, 0], world.velocities[1, 0]
        p_max = max(p_max, abs(m1 * v1))
        worst_p = max(worst_p, abs(m1 * v1 + m2 * v2))
        d1 = world.positions[0, 0] - light0
        d2 = world.positions[1, 0] - heavy0
        d1_max = max(d1_max, abs(d1))
        # The centre of mass stays put, so the heavy one moves by -(m1/m2) d1: 1e-10 m here.
        worst_com = max(worst_com, abs(d2 + (m1 / m2) * d1))
    assert np.all(np.isfinite(world.positions))
    assert d1_max > 0.05  # the light one really oscillates (amplitude 0.1 m)
    # The pair forces are equal and opposite bit for bit, so the momentum error is the rounding
    # of 1000 velocity updates of the light one, ~1e3 eps m1 |v1|; dropping the force on either
    # end would make it m1 |v1|.
    assert worst_p < 1e-12 * p_max
    assert worst_com < 1e-6 * (m1 / m2) * d1_max
    assert np.abs(world.positions[1, 1:]).max() == 0.0


def test_mass_ratio_of_a_billion_oscillates_at_the_reduced_mass_frequency():
    world, _, _, omega = light_and_heavy("rk4")
    period = 2.0 * math.pi / omega
    dt = period / 100
    stretch = []
    for _ in range(1000):
        world.step(dt)
        stretch.append(world.positions[0, 0] - world.positions[1, 0] - 1.0)
    assert measured_period(np.array(stretch), dt) == pytest.approx(period, rel=1e-5)


# --- tiny dt -------------------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", ALL)
def test_projectile_at_dt_of_a_nanosecond_is_exact_to_rounding(integrator):
    # p0 = 0 so that the float64 spacing of the position is relative to the displacement (6e-6
    # m here); far from the origin p0's own spacing (4e-16 m near 3 m) would dominate it.
    # Verlet and RK4 are exact on constant acceleration; the Euler methods are exact to their
    # discrete sums, p = v0 t + g h^2 N (N -+ 1) / 2, which differ from the continuum by
    # g h t / 2 = 5e-15 m, a relative 8e-10: 1e-12 tells them apart.
    h, steps = 1e-9, 1000
    p0, v0 = np.zeros(3), np.array([3.0, -2.0, 5.0])
    world = World(gravity=G_VEC, integrator=integrator)
    world.spawn(Position(p0), Velocity(v0), Mass(0.7))
    world.run(steps, h)
    t = steps * h
    if integrator == "explicit-euler":
        expected = p0 + v0 * t + G_VEC * h * h * steps * (steps - 1) / 2
    elif integrator in ("semi-implicit-euler", "implicit-euler"):
        expected = p0 + v0 * t + G_VEC * h * h * steps * (steps + 1) / 2
    else:
        expected = p0 + v0 * t + 0.5 * G_VEC * t * t
    displacement = np.linalg.norm(expected - p0)
    assert np.abs(world.positions[0] - expected).max() < 1e-12 * displacement
    assert np.abs(world.velocities[0] - (v0 + G_VEC * t)).max() < 1e-12 * np.linalg.norm(v0)


# --- far from the origin -------------------------------------------------------------------------

FAR = 1e9
FAR_SCENE = textwrap.dedent(
    """\
    [world]
    dt = 0.005
    frames = 4000
    integrator = "semi-implicit-euler"
    gravity = [0.0, 0.0, -9.807]
    record_every = 1000

    [[particles]]
    name = "bob"
    position = [1e9, 1e9, 999999999.5]
    mass = 1.0
    damping = 0.01
    anchor = { point = [1e9, 1e9, 1e9], stiffness = 100.0, rest_length = 0.5 }
    """
)


@pytest.mark.parametrize("integrator", ALL)
def test_hanging_mass_a_billion_metres_out_resolves_its_extension(integrator):
    # float64 spacing near 1e9 m is 1.2e-7 m, so the equilibrium m g / k = 0.098 m is resolved
    # to well under 1 mm (float32, spacing 64 m there, could not resolve it at all). Damping
    # (v *= 0.01 ** dt) settles it: the amplitude falls by e^-46 over the 20 s, outpacing even
    # explicit Euler's growth (1 + (omega dt)^2)^(n/2) = e^5.
    m, k, rest = 1.0, 100.0, 0.5
    world = World(integrator=integrator)
    world.spawn(
        Position(FAR, FAR, FAR - rest),
        Mass(m),
        Damping(0.01),
        Anchor((FAR, FAR, FAR), stiffness=k, rest_length=rest),
    )
    world.run(4000, 0.005)
    extension = FAR - world.positions[0, 2] - rest
    assert abs(extension - m * 9.807 / k) < 1e-3
    assert abs(extension - m * 9.807 / k) < 1e-6  # in fact to ~10 float64 spacings
    assert world.positions[0, :2].tolist() == [FAR, FAR]


def test_scene_a_billion_metres_out_records_its_exact_state(tmp_path):
    from motes.cli.main import main
    from motes.replay.reader import read_recording

    scene, out = tmp_path / "far.toml", tmp_path / "far.rrd"
    scene.write_text(FAR_SCENE)
    assert main(["run", str(scene), "--out", str(out)]) == 0
    recording = read_recording(out)
    assert recording.frames.tolist() == [0, 1000, 2000, 3000, 4000]
    # The exact state is float64 and holds the equilibrium to within 1 mm...
    assert recording.position.dtype == np.float64
    extension = FAR - recording.position[-1, 0, 2] - 0.5
    assert abs(extension - 9.807 / 100.0) < 1e-3
    # ...while the viewer's float32 points are only good to half their 64 m spacing.
    assert recording.points.dtype == np.float32
    drawn = recording.points[recording.keyframes].astype(np.float64)
    assert np.abs(drawn - recording.position).max() <= 32.0


# --- degenerate geometry -------------------------------------------------------------------------


@pytest.mark.parametrize("rest", [0.0, 0.5])
@pytest.mark.parametrize("integrator", ALL)
def test_zero_length_spring_gives_no_nan(integrator, rest):
    world = World(integrator=integrator)  # with gravity: both fall, still coincident
    a = world.spawn(Position(1.0, 2.0, 3.0), Mass(1.0))
    b = world.spawn(Position(1.0, 2.0, 3.0), Mass(2.0))
    world.connect(a, b, stiffness=50.0, rest_length=rest)
    f = forces_now(world)
    # Rest length 0: f = -k d is smooth and 0 at d = 0; rest length > 0: direction undefined,
    # the engine's convention is no force. Either way only the weights remain.
    assert f.tolist() == [[0.0, 0.0, -9.807], [0.0, 0.0, -2 * 9.807]]
    world.run(100, 0.01)
    assert np.all(np.isfinite(world.positions)) and np.all(np.isfinite(world.velocities))
    assert np.array_equal(world.positions[0], world.positions[1])


@pytest.mark.parametrize("rest", [0.0, 0.5])
@pytest.mark.parametrize("integrator", ALL)
def test_zero_length_spring_between_still_bodies_stays_put(integrator, rest):
    world = World(gravity=NO_GRAVITY, integrator=integrator)
    a = world.spawn(Position(1.0, 2.0, 3.0), Mass(1.0))
    b = world.spawn(Position(1.0, 2.0, 3.0), Mass(2.0))
    world.connect(a, b, stiffness=50.0, rest_length=rest)
    assert np.all(forces_now(world) == 0.0)
    world.run(50, 0.01)
    assert world.positions.tolist() == [[1.0, 2.0, 3.0]] * 2
    assert np.all(world.velocities == 0.0)


@pytest.mark.parametrize(("rest", "bungee"), [(0.0, False), (0.5, False), (0.5, True)])
@pytest.mark.parametrize("integrator", ALL)
def test_particle_exactly_on_its_anchor_gives_no_nan(integrator, rest, bungee):
    m, k = 1.0, 50.0
    world = World(integrator=integrator)
    world.spawn(Position(0.0, 0.0, 1.0), Mass(m), Anchor((0.0, 0.0, 1.0), k, rest, bungee))
    # The anchor contributes nothing at L = 0 (for l = 0 because -k d = 0 there).
    assert forces_now(world).tolist() == [[0.0, 0.0, -9.807]]
    world.run(200, 0.005)  # omega dt = 0.035: inside every limit
    assert np.all(np.isfinite(world.positions)) and np.all(np.isfinite(world.velocities))
    # It falls and is caught: it never goes farther than rest + 2 m g / k below (+ Euler growth).
    assert world.positions[0, 2] > 1.0 - rest - 2.5 * m * 9.807 / k


@pytest.mark.parametrize("integrator", ALL)
@pytest.mark.parametrize("softening", [0.0, 0.1])
def test_coincident_gravitating_bodies_give_no_nan(integrator, softening):
    world = World(
        gravity=NO_GRAVITY, integrator=integrator, gravitational_constant=1.0, softening=softening
    )
    world.spawn(Position(0.5, 0.5, 0.5), Mass(1.0), Gravitating())
    world.spawn(Position(0.5, 0.5, 0.5), Mass(3.0), Gravitating())
    assert np.all(forces_now(world) == 0.0)
    energy = world.view.potential_energy()
    assert np.isfinite(energy)
    if softening > 0.0:
        assert energy == pytest.approx(-1.0 * 3.0 / softening, rel=1e-15)
    world.run(50, 0.01)
    assert np.all(np.isfinite(world.positions)) and np.all(np.isfinite(world.velocities))
    assert world.positions.tolist() == [[0.5, 0.5, 0.5]] * 2


def test_softened_gravity_deep_in_the_core_is_harmonic():
    # At r << eps, (r^2 + eps^2)^(-3/2) = eps^-3 (1 - 1.5 (r/eps)^2): relative 1.5e-12 at
    # r = 1e-6 eps, so f = -G m1 m2 d / eps^3 to 1e-9; unsoftened it would be 1e18 times larger.
    G, m1, m2, eps = 6.674e-11, 2.0e3, 5.0e2, 0.25
    r = 1e-6 * eps
    direction = np.array([1.0, -2.0, 2.0]) / 3.0
    world = World(gravity=NO_GRAVITY, gravitational_constant=G, softening=eps)
    world.spawn(Position(0.0, 0.0, 0.0), Mass(m1), Gravitating())
    world.spawn(Position(r * direction), Mass(m2), Gravitating())
    f = forces_now(world)
    d = world.positions[0] - world.positions[1]
    expected = -G * m1 * m2 * d / eps**3
    assert np.allclose(f[0], expected, rtol=1e-9, atol=0.0)
    assert np.allclose(f[1], -expected, rtol=1e-9, atol=0.0)
    magnitude = np.linalg.norm(f[0])
    assert magnitude == pytest.approx(G * m1 * m2 * r / eps**3, rel=1e-9)


@pytest.mark.parametrize("integrator", ["rk4", "velocity-verlet"])
def test_softened_pair_oscillates_through_each_other_at_the_core_frequency(integrator):
    # Released at r0 = 1e-3 eps the pair feels d'' = -G (m1 + m2) d / eps^3 (to 1.5e-6): it
    # passes through coincidence every half period without NaN, at omega^2 = G M / eps^3.
    G, m1, m2, eps = 1.0, 2.0, 1.0, 0.5
    omega = math.sqrt(G * (m1 + m2) / eps**3)
    period = 2.0 * math.pi / omega
    world = World(
        gravity=NO_GRAVITY, integrator=integrator, gravitational_constant=G, softening=eps
    )
    r0 = 1e-3 * eps
    # Centre of mass at the origin; the steps straddle d = 0 twice a period, where the softened
    # force passes smoothly through zero (unsoftened it would be singular there).
    world.spawn(Position(-r0 * m2 / (m1 + m2), 0, 0), Mass(m1), Gravitating())
    world.spawn(Position(r0 * m1 / (m1 + m2), 0, 0), Mass(m2), Gravitating())
    dt = period / 200
    separation = []
    for _ in range(200 * 5):
        world.step(dt)
        separation.append(world.positions[1, 0] - world.positions[0, 0])
    separation = np.array(separation)
    assert np.all(np.isfinite(world.positions)) and np.all(np.isfinite(world.velocities))
    assert np.abs(separation).max() <= r0 * (1.0 + 1e-6)
    assert measured_period(separation, dt) == pytest.approx(period, rel=1e-4)


# --- buoyancy boundaries -------------------------------------------------------------------------


def buoy_world(h: float, s: float) -> World:
    world = World()
    world.spawn(Position(0.0, 0.0, h), Mass(0.3), Buoyancy(1e-3, s, h, 1000.0))
    return world


def vertical_force_at(world: World, z: float) -> float:
    world.positions = (0.0, 0.0, z)  # the one buoy, at height z
    return forces_now(world)[0, 2]


@pytest.mark.parametrize(("h", "s"), [(0.0, 0.05), (2.5, 0.01), (-40.0, 1.5)])
def test_buoyancy_is_continuous_across_the_surface_and_the_full_depth(h, s):
    world = buoy_world(h, s)
    full = 1000.0 * 1e-3 * 9.807  # rho V g, N
    weight = 0.3 * 9.807
    for edge in (h + s, h - s):
        below, above = vertical_force_at(world, edge - 1e-9), vertical_force_at(world, edge + 1e-9)
        # The linear ramp changes by rho V g * 2e-9 / (2 s) across 2e-9 m: at most 2e-7 of full
        # here; a step (the seed's sign error, or q jumping at an edge) is of order 1.
        assert abs(below - above) < 1e-6 * full
    assert vertical_force_at(world, h + s + 1.0) == -weight  # dry: weight only
    assert vertical_force_at(world, h + s) == -weight
    assert vertical_force_at(world, h - s) == pytest.approx(full - weight, rel=1e-12)
    assert vertical_force_at(world, h) == pytest.approx(0.5 * full - weight, rel=1e-12)


@pytest.mark.parametrize(("h", "s"), [(0.0, 0.05), (2.5, 0.01)])
def test_buoyancy_force_is_monotone_non_increasing_in_height(h, s):
    world = buoy_world(h, s)
    z = np.concatenate(
        [
            np.linspace(h - 3 * s, h + 3 * s, 301),
            [h - s - 1e-9, h - s, h - s + 1e-9, h + s - 1e-9, h + s, h + s + 1e-9],
        ]
    )
    z.sort()
    f = np.array([vertical_force_at(world, float(zi)) for zi in z])
    # Every step of q = clip((h + s - z) / (2 s), 0, 1) is monotone even in rounding.
    assert np.all(np.diff(f) <= 0.0)
    assert f[0] > f[-1]


# --- infinite masses -----------------------------------------------------------------------------


def immovable_in_every_model(integrator: str, velocity=(0.0, 0.0, 0.0)):
    """An immovable particle with an anchor, buoyancy (submerged), drag, damping, a spring to a
    second immovable one and a spring to a hanging 2 kg bob, with gravity on."""
    world = World(integrator=integrator)
    fixed = world.spawn(
        Position(1.0, 2.0, 3.0),
        Velocity(*velocity),
        Mass(math.inf),
        Anchor((0.0, 0.0, 0.0), 100.0, 0.0),  # stretched: pulls with ~370 N
        Buoyancy(1.0, 0.5, 10.0, 1000.0),  # fully under: pushes up with ~9.8 kN
        Drag(1.0, 1.0),
    )
    other_fixed = world.spawn(Position(4.0, 2.0, 3.0), Velocity(*velocity), Mass(math.inf))
    world.connect(fixed, other_fixed, stiffness=1e3, rest_length=1.0)  # stretched by 2 m
    bob = world.spawn(Position(1.0, 2.0, 2.5), Mass(2.0))
    world.connect(fixed, bob, stiffness=200.0, rest_length=0.5)  # unstretched at the start
    return world, fixed, bob


@pytest.mark.parametrize("integrator", ALL)
def test_immovable_particle_stays_exactly_put_in_every_force_model(integrator):
    world, fixed, _ = immovable_in_every_model(integrator)
    world.add_component(fixed, Damping(0.5))
    m, k = 2.0, 200.0
    omega = math.sqrt(k / m)
    dt = 0.001  # omega dt = 0.01
    steps = 700  # about 1.1 periods
    worst = 0.0
    for n in range(1, steps + 1):
        world.step(dt)
        # The bob hangs from a fixed point: z(t) = z0 - (m g / k)(1 - cos omega t).
        exact = 2.5 - (m * 9.807 / k) * (1.0 - math.cos(omega * n * dt))
        worst = max(worst, abs(world.positions[2, 2] - exact))
    assert world.positions[:2].tolist() == [[1.0, 2.0, 3.0], [4.0, 2.0, 3.0]]
    assert np.all(world.velocities[:2] == 0.0)
    assert np.all(np.isfinite(world.positions)) and np.all(np.isfinite(world.velocities))
    assert world.positions[2, :2].tolist() == [1.0, 2.0]
    # The bob's error by order (amplitude m g / k = 0.098 m): first-order methods err by ~z/2
    # of it (their energy drifts by (1 + z^2)^n at most 7 % in amplitude), Verlet by ~z^2,
    # the fourth- and fifth-order ones by ~z^4 (Forest-Ruth 3e-10, the others far less). A bob
    # pulled by an inf * 0 = NaN force, or one that moved the fixed end, fails.
    high_order = dict.fromkeys(["rk4", "forest-ruth", "pefrl", "dopri5"], 1e-9)
    tolerance = {"velocity-verlet": 1e-5, **high_order}.get(integrator, 0.05 * m * 9.807 / k)
    assert worst < tolerance


@pytest.mark.parametrize("integrator", ALL)
def test_moving_immovable_particle_keeps_its_velocity_in_every_force_model(integrator):
    # Drag on a moving immovable particle is a finite force, anchor, springs and buoyancy too;
    # with inverse mass 0 none of them may change its velocity (inf mass times anything is
    # never formed). No damping here: damping scales velocities directly, by design.
    v = (0.5, -0.25, 0.125)
    world, _, _ = immovable_in_every_model(integrator, velocity=v)
    dt, steps = 0.001, 300
    start = world.positions[:2].copy()
    world.run(steps, dt)
    assert world.velocities[:2].tolist() == [list(v)] * 2
    expected = start + np.array(v) * dt * steps
    assert np.allclose(world.positions[:2], expected, rtol=0.0, atol=1e-12)
    assert np.all(np.isfinite(world.positions)) and np.all(np.isfinite(world.velocities))


def test_immovable_gravitating_particle_is_rejected_naming_it():
    """Made immovable after it was spawned (a spawn of one is refused at once): the step says
    which."""
    world = World(gravity=NO_GRAVITY)
    world.spawn(Position(0, 0, 0), Mass(1.0), Gravitating())
    fixed = world.spawn(Position(1, 0, 0), Mass(1.0), Gravitating())
    world.component(fixed, Mass).kg = math.inf
    with pytest.raises(ValueError, match=rf"entity {fixed}\b.*infinite"):
        world.step(0.01)
