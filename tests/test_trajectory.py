"""The fast path between full checks: accurate Floquet of the identified rotor moved along its rates
(grstab.forecast.trajectory_check), against the aged rotor built independently with Rotor.aged."""
import math
from types import SimpleNamespace

import numpy as np

from grstab import floquet, presets
from grstab.forecast import has_significant_change, moved_rotor, trajectory_check


def identified(rotor, dk, rate_k, rate_std=1e-4):
    n = rotor.n_blades
    zeros = np.zeros(n)
    return SimpleNamespace(rotor=rotor.aged(stiffness_deviation=dk), stiffness_rate=np.asarray(rate_k, float),
                           stiffness_rate_std=np.full(n, rate_std), damping_rate=zeros, damping_rate_std=np.full(n, 1e-4),
                           stiffness_deviation=np.asarray(dk, float), stiffness_std=np.full(n, 0.02),
                           damping_deviation=zeros, damping_std=np.full(n, 0.02))


def test_the_moved_rotor_is_the_aged_rotor_at_the_extrapolated_deviation():
    nominal = presets.sanches2013()
    now = identified(nominal, [-0.5, 0.0, 0.0, 0.0], [-0.01, 0.0, 0.0, 0.0])
    moved = moved_rotor(nominal, now, 20.0)
    np.testing.assert_allclose(moved.lag_stiffness, nominal.aged(stiffness_deviation=[-0.7, 0, 0, 0]).lag_stiffness)
    # an insignificant rate (within 3 sigma) moves nothing
    still = moved_rotor(nominal, identified(nominal, [-0.5, 0, 0, 0], [-0.01, 0, 0, 0], rate_std=0.01), 20.0)
    np.testing.assert_allclose(still.lag_stiffness, now.rotor.lag_stiffness)


def test_unstable_within_the_horizon_where_the_aged_rotor_is():
    nominal = presets.sanches2013()
    omega = nominal.omega_nominal

    def largest(dk1):
        return float(floquet.max_multiplier(floquet.monodromy(nominal.aged(stiffness_deviation=[dk1, 0, 0, 0]), omega)))

    # the independent reference: blade 1's spring alone, -85 % stable, -99 % unstable at this speed
    assert largest(-0.85) < 1.0 < largest(-0.99)
    check = trajectory_check(nominal, identified(nominal, [-0.85, 0, 0, 0], [-0.01, 0, 0, 0]), omega, (10.0, 30.0))
    assert check.multiplier_now < 1.0
    assert check.multiplier_at[0][0] == 10.0 and math.isclose(check.multiplier_at[0][1], largest(-0.95))
    expected = 10.0 if largest(-0.95) >= 1.0 else 30.0 if largest(-1.0) >= 1.0 else math.inf
    assert check.unstable_within() == expected
    # without a significant rate only the rotor now is checked
    assert trajectory_check(nominal, identified(nominal, [-0.85, 0, 0, 0], [0, 0, 0, 0]), omega, (10.0, 30.0)).multiplier_at == ()


def test_a_rotor_within_its_noise_of_the_design_is_not_checked():
    """The pipeline runs the trajectory only on a significant deviation or rate (5 sigma: the
    forecast's): a nominal rotor costs nothing between full checks."""
    nominal = presets.sanches2013()
    assert not has_significant_change(identified(nominal, [0.05, 0, 0, 0], [1e-4, 0, 0, 0]), 5.0)
    assert has_significant_change(identified(nominal, [0.15, 0, 0, 0], [1e-4, 0, 0, 0]), 5.0)  # 7.5 sigma
    assert has_significant_change(identified(nominal, [0.05, 0, 0, 0], [-0.01, 0, 0, 0]), 5.0)  # rate: 100 sigma
