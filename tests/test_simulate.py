"""Fixed-step RK4 and the streaming RotorSimulator against independent references."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from grstab.aging import Constant, Drift, Step
from grstab.excitation import ExcitationSettings
from grstab.model import accelerations, state_derivative
from grstab.presets import hammond1974, sanches2013
from grstab.simulate import CHANNELS, RotorSimulator, SpeedProfile, integrate

DURATION = 2.0


def perturbed(rotor, lag=0.01, lag_rate=0.0):
    """At rest but for blade 1's lag angle (rad) and rate (rad/s)."""
    state = np.zeros(rotor.n_states)
    state[2], state[rotor.n_dof + 2] = lag, lag_rate
    return state


def reference(rotor, state0, speed, dt, n_samples):
    """scipy DOP853 at rtol 1e-11 on the model's state derivative."""
    t = np.arange(n_samples) * dt
    sol = solve_ivp(lambda tau, y: state_derivative(rotor, y, speed.azimuth(tau), speed.omega(tau)), (0.0, t[-1]),
                    state0, method="DOP853", rtol=1e-11, atol=1e-14, t_eval=t)
    assert sol.success
    return sol.y.T


# rotor, initial lag rate (rad/s; enough to drive the saturated damper well past v_L), error bound
CASES = {
    "sanches2013-linear": (sanches2013(), 0.0, 2e-9),
    "hammond1974-saturated": (hammond1974().with_damper("saturated", cl_ratio=0.2), 0.2, 2e-6),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    rotor, lag_rate, tolerance = CASES[request.param]
    speed = SpeedProfile(rotor.omega_nominal)
    state0 = perturbed(rotor, lag_rate=lag_rate)
    ref = reference(rotor, state0, speed, 1e-3, int(DURATION / 1e-3) + 1)
    return request.param, rotor, speed, state0, ref, tolerance


def errors(rotor, state0, ref, dt):
    stride = int(round(dt / 1e-3))
    out = RotorSimulator(rotor, dt, initial_state=state0).step(ref[::stride].shape[0])
    return np.abs(out.state - ref[::stride]).max()


def test_rk4_error_against_dop853(case):
    name, rotor, speed, state0, ref, tolerance = case
    err = errors(rotor, state0, ref, 1e-3)
    print(f"{name}: max |RK4 (dt 1 ms) - DOP853| over {DURATION} s = {err:.3g}")
    assert err < tolerance
    if "saturated" in name:  # the trajectory crosses the damper's kink
        rates = np.abs(ref[:, rotor.n_dof + 2:])
        assert rates.max() > 2 * rotor.damper_v_limit and rates.min() < 0.5 * rotor.damper_v_limit


def test_rk4_fourth_order_convergence(case):
    name, rotor, speed, state0, ref, _ = case
    errs = [errors(rotor, state0, ref, dt) for dt in (4e-3, 2e-3, 1e-3)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print(f"{name}: observed orders {orders}")
    if "linear" in name:
        assert np.all((orders > 3.8) & (orders < 4.2))
    else:
        # the damper's slope jumps at |phi'| = v_L (f is only C^0 there): each crossing inside a
        # step costs a low-order local error, so the observed global order falls well below 4
        assert orders.mean() > 1.5


def test_simulator_matches_rk4_step_integrate_with_force_aging_substeps():
    rotor = sanches2013()
    settings = ExcitationSettings(force_std=300.0, cutoff_hz=25.0, kick_amplitude=2e3, kick_period=0.2)
    aging = (Constant(0.05), Constant(0.0), Constant(-0.1), Constant(0.2))
    sim = RotorSimulator(rotor, 2e-3, substeps=3, stiffness_aging=aging, damping_aging=aging[::-1],
                         excitation=settings, seed=4, initial_state=perturbed(rotor))
    out = sim.step(400)
    aged = rotor.aged([p.deviation for p in aging], [p.deviation for p in aging[::-1]])
    _, states = integrate(aged, perturbed(rotor), SpeedProfile(rotor.omega_nominal), 399 * 2e-3, 2e-3, substeps=3,
                          force=out.force)
    assert np.allclose(out.state, states, rtol=1e-10, atol=1e-13)
    assert np.abs(out.force).max() > 1e3  # the kicks were in
    expected_acc = [accelerations(aged, s, p, w, f) for s, p, w, f in zip(out.state, out.azimuth, out.omega, out.force)]
    assert np.allclose(out.acceleration, expected_acc, rtol=1e-9, atol=1e-12)


def test_streaming_and_seeding():
    rotor = sanches2013()
    kwargs = dict(excitation=ExcitationSettings(force_std=100.0), noise_std={"lag_angle": 1e-4}, seed=11,
                  initial_state=perturbed(rotor))
    a, b = RotorSimulator(rotor, 1e-3, **kwargs), RotorSimulator(rotor, 1e-3, **kwargs)
    first, second = a.step(70), a.step(130)
    whole = b.step(200)
    assert np.array_equal(np.concatenate([first.measured, second.measured]), whole.measured)
    assert np.allclose(np.concatenate([first.time, second.time]), np.arange(200) * 1e-3)
    assert a.time == pytest.approx(0.2)


def test_measurement_noise_per_channel():
    rotor = sanches2013()
    std = {"hub_displacement": 1e-5, "lag_angle": 2e-4, "hub_velocity": 0.0, "lag_rate": 3e-3,
           "hub_acceleration": 1e-2, "lag_acceleration": 0.5}
    out = RotorSimulator(rotor, 1e-3, noise_std=std, initial_state=perturbed(rotor)).step(20_000)
    truth = np.concatenate([out.state, out.acceleration], axis=1)
    noise = out.measured - truth
    slices = {"hub_displacement": np.s_[:, 0:2], "lag_angle": np.s_[:, 2:6], "hub_velocity": np.s_[:, 6:8],
              "lag_rate": np.s_[:, 8:12], "hub_acceleration": np.s_[:, 12:14], "lag_acceleration": np.s_[:, 14:18]}
    for name in CHANNELS:
        measured_std = noise[slices[name]].std(axis=0)
        assert measured_std == pytest.approx(np.full(measured_std.shape, std[name]), rel=0.05, abs=1e-15)
        assert np.array_equal(out.channel(name), out.measured[slices[name]])


def test_step_and_drift_aging_take_effect_at_their_time():
    rotor = sanches2013()
    sim = RotorSimulator(rotor, 1e-3, damping_aging=(Step(0.1, -1.0),) + (Constant(0.0),) * 3,
                         stiffness_aging=(Drift(rate=0.5, start=0.05),) * 4)
    out = sim.step(200)
    assert np.array_equal(out.damping_deviation[:, 0], np.where(out.time >= 0.1 - 1e-12, -1.0, 0.0))
    assert np.allclose(out.stiffness_deviation[:, 2], 0.5 * np.maximum(out.time - 0.05, 0.0))
    truth = sim.truth()
    assert truth.time == pytest.approx(0.2)
    assert np.allclose(truth.damper_slope, rotor.lag_damping * [0.0, 1.0, 1.0, 1.0])
    assert np.allclose(truth.stiffness_deviation, 0.5 * 0.15)


def test_run_up_speed_and_wrapped_azimuth():
    rotor = sanches2013()
    speed = SpeedProfile(10.0, 30.0, ramp_start=0.1, ramp_duration=0.2)
    out = RotorSimulator(rotor, 1e-3, speed=speed, initial_state=perturbed(rotor)).step(500)
    assert np.allclose(out.omega, speed.omega(out.time))
    assert np.allclose(out.azimuth, np.mod(speed.azimuth(out.time), 2 * np.pi))
    assert out.azimuth.min() >= 0.0 and out.azimuth.max() < 2 * np.pi


def test_invalid_arguments():
    rotor = sanches2013()
    with pytest.raises(ValueError, match="substeps"):
        RotorSimulator(rotor, 1e-3, substeps=0)
    with pytest.raises(ValueError, match="initial_state"):
        RotorSimulator(rotor, 1e-3, initial_state=np.zeros(5))
    with pytest.raises(ValueError, match="stiffness_aging: expected 4 profiles"):
        RotorSimulator(rotor, 1e-3, stiffness_aging=(Constant(0.0),))
    with pytest.raises(ValueError, match="unknown channel 'lag'"):
        RotorSimulator(rotor, 1e-3, noise_std={"lag": 1.0})
    with pytest.raises(ValueError, match="cutoff_hz"):
        RotorSimulator(rotor, 1e-2, excitation=ExcitationSettings(cutoff_hz=60.0))
