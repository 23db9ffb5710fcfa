"""grstab.margin.mu_margin on the rotor, against references that do not go through it.

References: the values of spec 02, section 2.5 (sanches2013, Omega = 10 pi, foh, n_h = 30);
the rotor rebuilt by hand with the perturbed parameters (``Rotor.replace``, not
``UncertainLTP.perturbed_rotor`` or ``Rotor.aged``) and its accurate monodromy by
``grstab.floquet``; the lifted LFT closed with ``Delta_worst`` (``LiftedLFT.close``, a different code
path from the interval product the margin searches on); 1-D scans over delta, with the accurate
Floquet multiplier and with the discrete model; the accurate stability boundary along the worst
direction, found by Brent on the Floquet multiplier.
"""
import functools

import numpy as np
import pytest
import scipy.optimize

from grstab import floquet
from grstab.cli.common import parse_aging
from grstab.lft import UncertainLTP
from grstab.lifting import discretize_ltp, lifted_lft
from grstab.margin import mu_margin
from grstab.presets import preset

OMEGA = 10.0 * np.pi
# Discretisation tolerance of foh, n_h = 30, on the largest multiplier, relative to the nominal margin.
DISCRETISATION = 0.05


def rotor_of(name, aging=None):
    rotor = preset(name)
    return rotor.aged(**parse_aging([aging], rotor.n_blades)) if aging else rotor


@functools.cache
def margin(name="sanches2013", uncertain="stiffness", blades=None, n_h=30, method="foh", aging=None, omega=OMEGA):
    return mu_margin(rotor_of(name, aging), omega, uncertain, blades, n_h=n_h, method=method)


def expected_channels(rotor, uncertain, blades):
    blades = range(rotor.n_blades) if blades is None else blades
    parameters = ("stiffness", "damping") if uncertain == "both" else (uncertain,)
    return tuple((parameter, k) for parameter in parameters for k in blades)


def rebuilt(rotor, channels, delta):
    """The rotor with K_k -> (1 + delta) K_k / C_k -> (1 + delta) C_k written out by hand."""
    stiffness, damping = rotor.lag_stiffness.copy(), rotor.lag_damping.copy()
    for (parameter, k), value in zip(channels, delta):
        if parameter == "stiffness":
            stiffness[k] *= 1.0 + value
        else:
            damping[k] *= 1.0 + value
    return rotor.replace(lag_stiffness=stiffness, lag_damping=damping)


def accurate_max_multiplier(rotor, omega, channels, delta) -> float:
    return float(floquet.max_multiplier(floquet.monodromy(rebuilt(rotor, channels, delta), omega)))


# Cases for the bracket and worst-case checks: (preset, uncertain, blades (0-based), aging).
CASES = [
    ("sanches2013", "stiffness", None, None),
    ("sanches2013", "damping", None, None),
    ("sanches2013", "stiffness", (3,), None),
    ("sanches2013", "damping", (0,), None),
    ("sanches2013", "stiffness", (0, 2), None),
    ("sanches2013", "stiffness", None, "dK=0,0,0,0.5"),  # an aged (dissimilar) nominal
    ("hammond1974", "damping", None, None),
]


def omega_of(name):
    return OMEGA if name == "sanches2013" else preset(name).omega_nominal


def case_margin(name, uncertain, blades, aging):
    rotor = rotor_of(name, aging)
    nominal = float(floquet.max_multiplier(floquet.monodromy(rotor, omega_of(name))))
    assert nominal < 1.0, f"case chosen as stable: {name} has max multiplier {nominal:.4f}"  # a margin needs it
    return rotor, margin(name, uncertain, blades, aging=aging, omega=omega_of(name))


# --- the spec's reference ---------------------------------------------------------------------------

def test_sanches2013_four_stiffnesses_reproduce_the_spec():
    result = margin()
    # spec 2.5: max mu_upper ~ 12 (margin ~ 8.3 %), lower bound ~ upper bound
    assert 11.4 <= result.mu_upper <= 12.3
    assert result.margin == pytest.approx(1.0 / result.mu_upper)
    assert result.mu_lower <= result.mu_upper and result.bound_gap < 1e-4
    # Delta_worst ~ diag(0.085, 0.085, 0.085, 0.085): the symmetric perturbation is the worst
    np.testing.assert_allclose(result.worst_delta, 0.085, atol=1.5e-3)
    np.testing.assert_allclose(result.worst_delta, result.worst_delta[0], rtol=1e-6)
    # Floquet at Delta_worst: one multiplier pair of modulus ~ 1.0002-1.0003
    assert 1.0001 <= result.floquet_max_multiplier_at_worst <= 1.0005
    assert result.floquet_confirmed
    assert result.floquet_max_multiplier_nominal == pytest.approx(0.98199, abs=5e-5)
    assert result.n_h == 30 and result.method == "foh" and result.blades == (0, 1, 2, 3)


def test_the_floquet_pair_at_the_worst_case_is_one_complex_pair_on_the_unit_circle():
    rotor, result = preset("sanches2013"), margin()
    channels = expected_channels(rotor, "stiffness", None)
    moduli = np.abs(floquet.multipliers(floquet.monodromy(rebuilt(rotor, channels, result.worst_delta), OMEGA)))
    near_one = np.sort(moduli)[::-1][:3]
    assert 1.0001 <= near_one[0] <= 1.0005 and near_one[1] == pytest.approx(near_one[0], rel=1e-9)
    assert near_one[2] < 0.999  # only one pair reaches the circle


# --- the bounds bracket mu, for several structures ----------------------------------------------------

@pytest.mark.parametrize("name, uncertain, blades, aging", CASES)
def test_lower_bound_never_exceeds_the_upper_bound(name, uncertain, blades, aging):
    rotor, result = case_margin(name, uncertain, blades, aging)
    assert result.channels == expected_channels(rotor, uncertain, blades)
    assert 0.0 < result.mu_lower <= result.mu_upper * (1.0 + 1e-8)
    assert result.bound_gap == pytest.approx(max(0.0, result.mu_upper - result.mu_lower) / result.mu_upper, abs=1e-15)
    assert result.bound_gap < 1e-3  # these cases are all tight
    assert np.abs(result.worst_delta).max() == pytest.approx(1.0 / result.mu_lower, rel=1e-12)
    assert result.worst_delta.shape == (len(result.channels),)
    assert result.floquet_confirmed


@pytest.mark.parametrize("name, uncertain, blades, aging", CASES)
def test_worst_delta_destabilises_the_rebuilt_rotor_and_a_smaller_one_does_not(name, uncertain, blades, aging):
    rotor, result = case_margin(name, uncertain, blades, aging)
    omega = omega_of(name)
    channels = expected_channels(rotor, uncertain, blades)
    assert np.all(result.worst_delta > -1.0)  # a property stays positive: the rotor can be rebuilt
    nominal = accurate_max_multiplier(rotor, omega, channels, np.zeros(len(channels)))
    assert nominal == pytest.approx(result.floquet_max_multiplier_nominal, rel=1e-9)
    at_worst = accurate_max_multiplier(rotor, omega, channels, result.worst_delta)
    assert at_worst == pytest.approx(result.floquet_max_multiplier_at_worst, rel=1e-9)
    # foh with n_h = 30: spec 2.3 measures 1.4-1.9 % of the nominal margin 1 - nominal for blade 4
    # over |delta| <= 1; two blades at |delta| = 0.79 reach ~3 % (0.8 % at n_h = 60, second order)
    assert abs(at_worst - 1.0) <= DISCRETISATION * (1.0 - nominal)
    assert accurate_max_multiplier(rotor, omega, channels, 0.98 * result.worst_delta) < 1.0


@pytest.mark.parametrize("uncertain", ["stiffness", "damping"])
def test_critical_angle_is_the_argument_of_the_closed_loop_eigenvalue(uncertain):
    rotor, result = preset("sanches2013"), margin(uncertain=uncertain)
    ltp = UncertainLTP(rotor, OMEGA, uncertain)
    lifted = lifted_lft(discretize_ltp(ltp, 30, "foh"))
    values = np.linalg.eigvals(lifted.close(result.worst_delta))
    dominant = values[np.argmax(np.abs(values))]
    assert abs(dominant) == pytest.approx(1.0, abs=1e-8)
    assert abs(np.angle(dominant)) == pytest.approx(result.critical_angle_rad, abs=1e-6)
    assert 0.0 < result.critical_angle_rad < np.pi  # a complex pair, not a real multiplier
    period = 2.0 * np.pi / OMEGA
    assert result.critical_frequency_rad_s == pytest.approx(2.0 / period * np.tan(result.critical_angle_rad / 2))
    # det(I - M(e^{j theta}) Delta_worst) = 0 on the lifted frequency response
    m = lifted.frequency_response(result.critical_angle_rad)
    singular = np.linalg.svd(np.eye(m.shape[0]) - m * np.repeat(result.worst_delta, 30), compute_uv=False)
    assert singular[-1] < 1e-6 * singular[0]
    # the accurate monodromy's dominant multiplier sits at (nearly) the same angle
    channels = expected_channels(rotor, uncertain, None)
    accurate = floquet.multipliers(floquet.monodromy(rebuilt(rotor, channels, result.worst_delta), OMEGA))
    assert abs(np.angle(accurate[0])) == pytest.approx(result.critical_angle_rad, abs=0.02)


# --- brute force --------------------------------------------------------------------------------------

def first_crossings(function, grid, xtol):
    """Roots of ``function`` (the largest multiplier minus 1) bracketed by sign changes on ``grid``."""
    values = np.array([function(x) for x in grid])
    roots = []
    for i in np.nonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0]:
        roots.append(scipy.optimize.brentq(function, grid[i], grid[i + 1], xtol=xtol))
    return roots


@pytest.mark.parametrize("uncertain, blade", [("stiffness", 3), ("damping", 0)])
def test_one_blade_brute_force_scan_finds_the_same_smallest_destabilising_delta(uncertain, blade):
    rotor, result = preset("sanches2013"), margin(uncertain=uncertain, blades=(blade,))
    channels = ((uncertain, blade),)
    # accurate Floquet, the rotor rebuilt at each delta of a 1-D grid; delta = -1 removes the part
    accurate = first_crossings(lambda d: accurate_max_multiplier(rotor, OMEGA, channels, [d]) - 1.0,
                               np.linspace(-1.0, 1.0, 41), xtol=1e-6)
    assert accurate, "the scan finds no destabilising delta in [-1, 1]"
    smallest = min(accurate, key=abs)
    # within the discretisation tolerance, mapped from the multiplier to delta by the slope there
    nominal = result.floquet_max_multiplier_nominal
    step = 1e-3
    slope = (accurate_max_multiplier(rotor, OMEGA, channels, [smallest + step])
             - accurate_max_multiplier(rotor, OMEGA, channels, [smallest - step])) / (2 * step)
    tolerance = DISCRETISATION * (1.0 - nominal) / abs(slope)
    assert tolerance < 0.05 * abs(smallest)  # the check means something
    assert abs(abs(smallest) - 1.0 / result.mu_lower) <= tolerance
    assert np.sign(smallest) == np.sign(result.worst_delta[0])
    # the discrete model the bounds are computed on: a fine scan over the whole search range
    disc = discretize_ltp(UncertainLTP(rotor, OMEGA, uncertain, (blade,)), 30, "foh")
    lifted = lifted_lft(disc)

    def discrete(d):
        return float(np.abs(np.linalg.eigvals(lifted.close([d]))).max() - 1.0)

    grid = np.linspace(-2.0, 2.0, 801)
    radius = np.abs(np.linalg.eigvals(lifted.close(grid[:, None]))).max(axis=-1) - 1.0
    crossings = [scipy.optimize.brentq(discrete, grid[i], grid[i + 1], xtol=1e-13)
                 for i in np.nonzero(np.sign(radius[:-1]) != np.sign(radius[1:]))[0]]
    assert min(abs(c) for c in crossings) == pytest.approx(1.0 / result.mu_lower, rel=1e-7)
    assert np.all(radius[np.abs(grid) < result.margin] < 0.0)  # the guarantee holds on the scan


def test_margin_box_is_stable_on_the_discrete_and_accurate_models():
    rotor, result = preset("sanches2013"), margin()
    disc = discretize_ltp(UncertainLTP(rotor, OMEGA, "stiffness"), 30, "foh")
    lifted = lifted_lft(disc)
    vertices = np.array([[1.0 - 2.0 * ((k >> i) & 1) for i in range(4)] for k in range(16)])
    rng = np.random.default_rng(7)
    inside = np.vstack([vertices, rng.uniform(-1.0, 1.0, (500, 4))]) * 0.999 * result.margin
    radius = np.abs(np.linalg.eigvals(lifted.close(inside))).max(axis=-1)
    assert radius.max() < 1.0
    outside = np.abs(np.linalg.eigvals(lifted.close(1.001 * result.worst_delta))).max()
    assert outside > 1.0
    channels = expected_channels(rotor, "stiffness", None)
    accurate = [accurate_max_multiplier(rotor, OMEGA, channels, 0.98 * result.margin * v) for v in vertices]
    assert max(accurate) < 1.0


# --- discretisation convergence -------------------------------------------------------------------------

def test_increasing_nh_moves_the_margin_towards_the_accurate_floquet_boundary():
    rotor = preset("sanches2013")
    channels = expected_channels(rotor, "stiffness", None)
    boundary = scipy.optimize.brentq(lambda t: accurate_max_multiplier(rotor, OMEGA, channels, np.full(4, t)) - 1.0,
                                     0.05, 0.12, xtol=1e-8)
    errors = []
    for n_h in (10, 20, 30, 40):
        result = margin(n_h=n_h)
        np.testing.assert_allclose(result.worst_delta, result.worst_delta[0], rtol=1e-6)  # symmetric at every n_h
        assert result.worst_delta[0] > 0.0
        errors.append(abs(result.margin - boundary))
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    assert errors[0] / errors[1] > 3.0  # foh is second order in h
    assert errors[-1] < 0.015 * boundary
    # at the same n_h, the first-order zoh is further from the boundary than foh
    assert abs(margin(method="zoh").margin - boundary) > 2.0 * errors[2]


# --- bad input -------------------------------------------------------------------------------------------

def test_unstable_nominal_and_undefined_channels_raise_value_error():
    with pytest.raises(ValueError, match="not stable"):
        mu_margin(preset("sanches2013"), 35.0, "stiffness")
    with pytest.raises(ValueError, match="nominal stiffness"):
        mu_margin(preset("hammond1974"), 20.7, "stiffness")
    with pytest.raises(ValueError, match="method"):
        mu_margin(preset("sanches2013"), OMEGA, n_h=10, method="euler")


def test_no_destabilising_delta_within_the_search_limit():
    """Blade 4 alone needs |delta_4| ~ 0.92: searched only up to 0.5, there is no worst case, and
    the upper bound still certifies at least the searched range (quickly: it is optimised towards
    1 / search_limit, not towards 0)."""
    full = margin(blades=(3,))
    result = mu_margin(preset("sanches2013"), OMEGA, "stiffness", (3,), search_limit=0.5)
    assert result.mu_lower == 0.0 and result.bound_gap == 1.0
    assert np.all(np.isnan(result.worst_delta)) and np.isnan(result.critical_angle_rad)
    assert not result.floquet_confirmed
    assert 0.5 <= result.margin <= full.margin * (1.0 + 1e-9)  # a guarantee cannot exceed the true margin
    assert result.seconds < 15.0  # was > 60 s with the bound optimised towards 0 at every angle


def test_a_margin_in_design_units_is_the_relative_one_times_what_is_left():
    """One channel: around a rotor with half its design spring on blade 4, a step of delta in design
    units is 2 delta relative to what is left, so the margin halves; the worst case, written out by
    hand on the rebuilt rotor, destabilises it (accurate Floquet)."""
    design = preset("sanches2013")
    aged = design.aged(stiffness_deviation=[0.0, 0.0, 0.0, -0.5])
    relative = mu_margin(aged, OMEGA, "stiffness", (3,))
    in_design = mu_margin(aged, OMEGA, "stiffness", (3,), reference=design)
    assert in_design.margin == pytest.approx(0.5 * relative.margin, rel=1e-6)
    assert in_design.mu_lower == pytest.approx(2.0 * relative.mu_lower, rel=1e-6)
    stiffness = aged.lag_stiffness.copy()
    stiffness[3] += 1.02 * in_design.worst_delta[0] * design.lag_stiffness[3]
    rebuilt = aged.replace(lag_stiffness=stiffness)
    nominal = in_design.floquet_max_multiplier_nominal
    assert floquet.max_multiplier(floquet.monodromy(rebuilt, OMEGA)) > 1.0 - DISCRETISATION * (1.0 - nominal)
