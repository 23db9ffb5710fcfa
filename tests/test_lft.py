"""grstab.lft: the uncertain LTP system closes to the model rebuilt with the perturbed parameters."""
import numpy as np
import pytest

from grstab import floquet
from grstab.lft import UncertainLTP
from grstab.model import state_matrix
from grstab.presets import hammond1974, sanches2013

PSI = np.linspace(0.0, 2 * np.pi, 9, endpoint=False) + 0.3


@pytest.mark.parametrize("uncertain, blades", [
    ("stiffness", None), ("stiffness", (3,)), ("damping", None), ("damping", (0, 2)), ("both", (1, 3)),
])
def test_closed_loop_equals_the_perturbed_model(uncertain, blades):
    # Around an aged, dissimilar nominal, at an off-nominal speed.
    rotor = sanches2013().aged(stiffness_deviation=[0.0, 0.1, -0.2, 0.3], damping_deviation=[0.0, -0.5, 0.2, 0.0])
    ltp = UncertainLTP(rotor, 27.0, uncertain, blades)
    delta = np.linspace(-0.8, 0.6, ltp.p)
    expected = state_matrix(ltp.perturbed_rotor(delta), PSI, 27.0)
    np.testing.assert_allclose(ltp.closed_loop(PSI, delta), expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def test_relative_deviation_scales_only_the_hinge_spring():
    # Independent reference: the parameters written out by hand, not through Rotor.aged.
    rotor = sanches2013()
    ltp = UncertainLTP(rotor, 30.0, "stiffness", (1, 3))
    stiffness = rotor.lag_stiffness.copy()
    stiffness[[1, 3]] *= [1.25, 0.0]  # delta = +0.25 on blade 2, -1 on blade 4 (spring removed)
    expected = state_matrix(rotor.replace(lag_stiffness=stiffness), PSI, 30.0)
    np.testing.assert_allclose(ltp.closed_loop(PSI, [0.25, -1.0]), expected, rtol=1e-12, atol=1e-9)
    damping = rotor.lag_damping.copy()
    damping[0] *= 3.0
    expected = state_matrix(rotor.replace(lag_damping=damping), PSI, 30.0)
    np.testing.assert_allclose(UncertainLTP(rotor, 30.0, "damping", (0,)).closed_loop(PSI, [2.0]), expected,
                               rtol=1e-12, atol=1e-9)


def test_output_channels_are_the_normalised_blade_quantities():
    rotor = sanches2013()
    ltp = UncertainLTP(rotor, 30.0, "both", (2,))
    a, b, c, d = ltp.matrices(PSI)
    assert a.shape == (9, 12, 12) and b.shape == (9, 12, 2) and c.shape == (9, 2, 12) and d.shape == (9, 2, 2)
    assert not d.any() and not b[:, :6].any()  # w enters the accelerations only
    state = np.arange(1.0, 13.0)
    z = c[0] @ state
    # z = [omega_b^2 phi_3, r_c phi_3'] with omega_b = 3 pi (spec 01) and r_c = C/J.
    assert z[0] == pytest.approx((3 * np.pi) ** 2 * state[4])
    assert z[1] == pytest.approx(432.0 / 458.375 * state[10])
    assert ltp.channels == (("stiffness", 2), ("damping", 2))
    scalar = ltp.matrices(0.3)
    assert scalar[0].shape == (12, 12)
    np.testing.assert_allclose(scalar[1], b[0])


def test_batched_closed_loop_equals_loop():
    ltp = UncertainLTP(sanches2013(), 31.0)
    deltas = np.random.default_rng(0).uniform(-0.5, 0.5, size=(2, 3, 4))
    batched = ltp.closed_loop(PSI, deltas)
    assert batched.shape == (2, 3, 9, 12, 12)
    for i in range(2):
        for j in range(3):
            np.testing.assert_array_equal(batched[i, j], ltp.closed_loop(PSI, deltas[i, j]))


def test_closed_loop_monodromy_matches_the_perturbed_rotor_floquet():
    ltp = UncertainLTP(sanches2013(), 10 * np.pi)
    delta = np.full(4, 0.085)
    got = ltp.monodromy(delta)
    np.testing.assert_allclose(got, floquet.monodromy(ltp.perturbed_rotor(delta), 10 * np.pi), rtol=1e-7, atol=1e-9)
    assert floquet.max_multiplier(got) == pytest.approx(1.0002, abs=1e-4)
    switched = ltp.switched_monodromy(np.stack([delta, np.zeros(4)]), 100)
    assert switched.shape == (2, 12, 12)
    assert floquet.max_multiplier(switched[1]) == pytest.approx(0.98199, abs=1e-4)


def test_zero_nominal_stiffness_is_refused():
    with pytest.raises(ValueError, match=r"^blades: nominal stiffness of blade\(s\) \[1, 2, 3, 4\]"):
        UncertainLTP(hammond1974(), 20.7, "stiffness")
    # A removed damper (C = 0) cannot carry a relative damping uncertainty either.
    no_damper = hammond1974().aged(damping_deviation=[0, 0, 0, -1])
    with pytest.raises(ValueError, match=r"nominal damping of blade\(s\) \[4\]"):
        UncertainLTP(no_damper, 20.7, "damping")
    assert UncertainLTP(no_damper, 20.7, "damping", (0, 1, 2)).p == 3  # the other blades are fine


@pytest.mark.parametrize("kwargs, name", [
    (dict(uncertain="mass"), "uncertain"), (dict(blades=(4,)), "blades"), (dict(blades=(1, 1)), "blades"),
    (dict(blades=()), "blades"), (dict(omega=0.0), "omega"),
])
def test_bad_construction_names_the_argument(kwargs, name):
    args = dict(rotor=sanches2013(), omega=30.0) | kwargs
    with pytest.raises(ValueError, match=rf"^{name}:"):
        UncertainLTP(**args)


def test_bad_delta_names_the_argument():
    ltp = UncertainLTP(sanches2013(), 30.0, blades=(0, 1))
    for bad in ([0.1, 0.2, 0.3], 0.1, [np.nan, 0.0]):
        with pytest.raises(ValueError, match=r"^delta:"):
            ltp.closed_loop(PSI, bad)
    with pytest.raises(ValueError, match=r"^delta:"):
        ltp.perturbed_rotor(np.zeros((2, 2)))


def test_a_reference_rotor_is_the_unit_of_delta():
    # Independent reference: K_k + delta K_k^ref written out by hand around an aged rotor.
    design = sanches2013()
    aged = design.aged(stiffness_deviation=[-0.7, 0.0, 0.2, 0.0], damping_deviation=[0.0, -1.0, 0.0, 0.0])
    ltp = UncertainLTP(aged, 30.0, "both", (0, 1), reference=design)
    delta = [-0.1, 0.05, 0.0, 0.3]  # stiffness of blades 1, 2; damping of blades 1, 2 (the lost damper)
    expected = state_matrix(aged.replace(lag_stiffness=aged.lag_stiffness + np.array([-0.1, 0.05, 0, 0]) * design.lag_stiffness,
                                         lag_damping=aged.lag_damping + np.array([0, 0.3, 0, 0]) * design.lag_damping),
                            PSI, 30.0)
    np.testing.assert_allclose(ltp.closed_loop(PSI, delta), expected, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(state_matrix(ltp.perturbed_rotor(delta), PSI, 30.0), expected, rtol=1e-12, atol=1e-9)
    # blade 1 has 0.3 of its design spring left, blade 2 no damper: what is physical follows
    assert ltp.is_physical([-0.3, 0.0, 0.0, 0.0]) and not ltp.is_physical([-0.31, 0.0, 0.0, 0.0])
    assert not ltp.is_physical([0.0, 0.0, 0.0, -0.01])
    with pytest.raises(ValueError, match="negative"):
        ltp.perturbed_rotor([-0.31, 0.0, 0.0, 0.0])
    # without a reference the rotor is its own (relative deviations), and a removed damper has no channel
    with pytest.raises(ValueError, match="is 0"):
        UncertainLTP(aged, 30.0, "damping", (1,))
