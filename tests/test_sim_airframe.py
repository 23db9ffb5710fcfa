"""The simulator on an airframe (RotorSimulator(airframe=...), gr_sim_node's airframe parameters).

The default airframe leaves the simulator's output exactly as it was; a mode, a rotated and a
hardening gear are integrated as :func:`grstab.model.coupled_state_derivative` says (against
scipy's DOP853), can change while running, are not measured; the hardening gear's free
oscillation has the frequency of the Duffing oscillator (exact, by the elliptic integral, and the
harmonic balance); the node takes the new parameters live and refuses bad ones in one line.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import ellipk

from grstab.excitation import ExcitationSettings
from grstab.model import Airframe, AirframeMode, Rotor, coupled_state_derivative
from grstab.presets import sanches2013
from grstab.simulate import DEFAULT_EXCITATION, RotorSimulator

ROLL_AND_PITCH = Airframe(gear_axis_angle=0.5, gear_hardening=[40.0, 80.0],
                          modes=(AirframeMode(3.0, 0.03, 500.0, math.pi / 2), AirframeMode(6.0, 0.02, 300.0, 0.2)))


def _simulator(rotor, **kwargs):
    state0 = np.zeros(rotor.n_states)
    state0[2] = 0.01
    return RotorSimulator(rotor, 1e-3, excitation=DEFAULT_EXCITATION, sensors="typical", seed=7, initial_state=state0,
                          **kwargs)


def test_default_airframe_leaves_the_output_exactly_as_it_was():
    rotor = sanches2013()
    plain, default = _simulator(rotor).step(1500), _simulator(rotor, airframe=Airframe()).step(1500)
    for name in ("state", "acceleration", "measured", "measured_azimuth", "measured_omega", "force"):
        assert np.array_equal(getattr(plain, name), getattr(default, name), equal_nan=True), name
    assert default.airframe_state.shape == (1500, 0)
    # the coupled path, given an airframe that changes nothing physically (an isotropic gear
    # rotated), gives the same motion to round-off
    isotropic = rotor.replace(hub_stiffness=np.full(2, rotor.hub_stiffness[0]), hub_damping=np.full(2, 6e3))
    rotated = _simulator(isotropic, airframe=Airframe(gear_axis_angle=0.9)).step(1500)
    reference = _simulator(isotropic).step(1500)
    scale = np.abs(reference.state).max(axis=0)
    assert np.abs(rotated.state - reference.state).max(axis=0) == pytest.approx(0.0, abs=1e-9 * scale.max())
    assert np.all(np.abs(rotated.state - reference.state).max(axis=0) <= 1e-9 * scale)


def test_simulator_integrates_the_coupled_equations_and_measures_the_rotor_only():
    rotor = sanches2013()
    sim = _simulator(rotor, airframe=ROLL_AND_PITCH)
    samples = sim.step(201)
    n, n_modes = rotor.n_dof, ROLL_AND_PITCH.n_modes
    assert samples.measured.shape == (201, 3 * n) and samples.state.shape == (201, 2 * n)
    assert samples.airframe_state.shape == (201, 2 * n_modes)
    ours = np.concatenate([samples.state[:, :n], samples.airframe_state[:, :n_modes], samples.state[:, n:],
                           samples.airframe_state[:, n_modes:]], axis=1)  # [q, z, q', z']
    # every sample's acceleration is the coupled model's at its state, force and azimuth
    for i in range(0, 201, 20):
        expected = coupled_state_derivative(rotor, ROLL_AND_PITCH, ours[i], samples.azimuth[i], samples.omega[i],
                                            samples.force[i])[n + n_modes:2 * n + n_modes]
        np.testing.assert_allclose(samples.acceleration[i], expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    # and the integration follows them: free motion from a displaced hub (hardening at work)
    start = np.zeros(rotor.n_states)
    start[:3] = 0.03, -0.02, 0.01
    free = RotorSimulator(rotor, 1e-3, excitation=ExcitationSettings(force_std=0.0), initial_state=start,
                          airframe=ROLL_AND_PITCH).step(301)
    integrated = np.concatenate([free.state[:, :n], free.airframe_state[:, :n_modes], free.state[:, n:],
                                 free.airframe_state[:, n_modes:]], axis=1)
    reference = solve_ivp(lambda t, x: coupled_state_derivative(rotor, ROLL_AND_PITCH, x, rotor.omega_nominal * t,
                                                                rotor.omega_nominal),
                          (0.0, free.time[-1]), integrated[0], method="DOP853", rtol=1e-9, atol=1e-13,
                          t_eval=free.time).y.T
    scale = np.abs(reference).max(axis=0)
    assert np.all(np.abs(integrated - reference).max(axis=0) <= 1e-5 * scale)
    assert np.abs(samples.airframe_state[:, :n_modes]).max() > 1e-3 * np.abs(samples.state[:, :2]).max()  # it moves
    # the hub's motion differs from the rotor alone's under the same force
    alone = _simulator(rotor).step(201)
    assert np.abs(alone.state[:, :2] - samples.state[:, :2]).max() > 0.1 * np.abs(alone.state[:, :2]).max()


def test_set_airframe_keeps_the_state_continuous():
    rotor = sanches2013()
    sim = _simulator(rotor)
    sim.step(300)
    rotor_state = sim.state.copy()
    sim.set_airframe(ROLL_AND_PITCH)
    assert np.array_equal(sim.state, rotor_state) and np.array_equal(sim.airframe_state, np.zeros(4))  # at rest
    first = sim.step(200)
    assert np.array_equal(first.state[0], rotor_state) and np.array_equal(first.airframe_state[0], np.zeros(4))
    moving = sim.airframe_state.copy()
    assert np.all(moving != 0.0)
    # the first mode changed, the second removed: the first keeps its state, the second's is dropped
    one = Airframe(modes=(AirframeMode(3.5, 0.05, 400.0, math.pi / 2),))
    sim.set_airframe(one)
    assert np.array_equal(sim.airframe_state, moving[[0, 2]])
    assert sim.step(100).airframe_state.shape == (100, 2)
    sim.set_airframe(Airframe())
    assert sim.airframe_state.shape == (0,) and sim.step(10).airframe_state.shape == (10, 0)
    with pytest.raises(ValueError, match="airframe"):
        sim.set_airframe("roll")


def _free_oscillation_frequency(rotor, airframe, amplitude, axis_angle):
    """Hub frequency (Hz) from the upward zero crossings of the free oscillation started at
    ``amplitude`` (m) along the gear's first axis (no excitation, no noise)."""
    state0 = np.zeros(rotor.n_states)
    state0[:2] = amplitude * np.array([math.cos(axis_angle), math.sin(axis_angle)])
    sim = RotorSimulator(rotor, 5e-4, excitation=ExcitationSettings(force_std=0.0), initial_state=state0,
                         airframe=airframe)
    samples = sim.step(6000)
    along = samples.state[:, :2] @ np.array([math.cos(axis_angle), math.sin(axis_angle)])
    up = np.flatnonzero((along[:-1] < 0.0) & (along[1:] >= 0.0))
    crossings = samples.time[up] - along[up] * (samples.time[up + 1] - samples.time[up]) / (along[up + 1] - along[up])
    assert len(crossings) >= 8
    return (len(crossings) - 1) / (crossings[-1] - crossings[0])


def test_gear_hardening_raises_the_free_oscillation_frequency():
    """Hub on a hardening gear, blades decoupled (tiny static moments), no damping: the Duffing
    oscillator ``x'' + w0^2 (x + h x^3) = 0``. Its exact frequency at amplitude ``A`` is
    ``w0 pi sqrt(1 + h A^2) / (2 K(m))``, ``m = h A^2 / (2 (1 + h A^2))``; the first-order
    harmonic balance gives ``w^2 / w0^2 = 1 + 3/4 h A^2`` (``w / w0 ~ 1 + 3/8 h A^2``)."""
    hub_mass, gear = 3000.0, np.array([1.1e6, 2.0e6])
    rotor = Rotor(name="decoupled", static_moment=1e-9, inertia=400.0, lag_stiffness=4e4, lag_damping=10.0,
                  hinge_offset=0.0, hub_mass=[hub_mass, hub_mass], hub_damping=[0.0, 0.0], hub_stiffness=gear,
                  omega_nominal=30.0)
    angle, amplitude, hardening = 0.6, 0.05, 80.0  # h A^2 = 0.2
    f0 = math.sqrt(gear[0] / hub_mass) / (2 * math.pi)
    linear = _free_oscillation_frequency(rotor, Airframe(gear_axis_angle=angle), amplitude, angle)
    hard = _free_oscillation_frequency(rotor, Airframe(gear_axis_angle=angle, gear_hardening=[hardening, 0.0]),
                                       amplitude, angle)
    lam = hardening * amplitude**2
    exact = f0 * math.pi * math.sqrt(1 + lam) / (2 * ellipk(lam / (2 * (1 + lam))))
    balance = f0 * math.sqrt(1 + 0.75 * lam)
    assert linear == pytest.approx(f0, rel=2e-4)
    assert hard == pytest.approx(exact, rel=2e-4)
    assert hard == pytest.approx(balance, rel=3e-3)  # the harmonic balance's own error at h A^2 = 0.2
    assert hard / linear - 1 > 20 * 3e-3  # a rise far beyond the tolerances: it can fail
    # hardening along the other axis does not touch a motion along the first
    other = _free_oscillation_frequency(rotor, Airframe(gear_axis_angle=angle, gear_hardening=[0.0, hardening]),
                                        amplitude, angle)
    assert other == pytest.approx(linear, rel=1e-6)


@pytest.mark.dds
def test_node_takes_the_airframe_parameters_live_and_refuses_bad_ones(tmp_path):
    """gr_sim_node (domain 45) started with a mode: two modes, a hardening and a rotated gear set
    live (one parameter at a time, as ``ros2 param set`` does: one value stands for every mode);
    arrays of the wrong length, a negative frequency, a zero mass and three hardening values
    refused in one line naming the parameter, the node publishing on; the modes removed again."""
    from gr_stability_msgs.msg import RotorState
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from ros_helpers import DdsPeer, start_node, stop_node, wait_until

    peer = DdsPeer(45, "sim_airframe_test")
    states = []
    peer.node.create_subscription(RotorState, "/gr/rotor_state", peer.keeper(states),
                                  QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    peer.start()
    log = tmp_path / "node.log"
    proc = start_node("gr_sim", "gr_sim_node", peer.env, "-p", "airframe_mode_hz:=[6.0]",
                      "-p", "airframe_mode_damping_ratio:=[0.02]", "-p", "airframe_mode_mass_kg:=[500.0]",
                      "-p", "airframe_mode_direction_deg:=[90.0]", log_path=log)
    client = peer.node.create_client(SetParameters, "/gr_sim/set_parameters")

    def set_arrays(**values):  # typed explicitly: an empty list has no type of its own
        request = SetParameters.Request(parameters=[
            Parameter(k, Parameter.Type.DOUBLE_ARRAY if isinstance(v, list) else Parameter.Type.DOUBLE, v
                      ).to_parameter_msg() for k, v in values.items()])
        future = client.call_async(request)
        assert wait_until(future.done, 10.0)
        return future.result().results

    try:
        assert wait_until(lambda: len(peer.snapshot(states)) > 200, 20.0), "no rotor state"
        assert client.wait_for_service(timeout_sec=10.0)
        for change in (dict(airframe_mode_hz=[3.0, 6.0]), dict(airframe_mode_damping_ratio=[0.03, 0.02]),
                       dict(airframe_mode_mass_kg=[400.0, 500.0]), dict(airframe_mode_direction_deg=[90.0, 0.0]),
                       dict(gear_hardening_per_m2=[50.0, 20.0]), dict(gear_axis_angle_deg=30.0)):
            (ok,) = set_arrays(**change)
            assert ok.successful, ok.reason
        for values, name in [(dict(airframe_mode_hz=[3.0, 4.0, 5.0]), "airframe_mode_damping_ratio: expected 1"),
                             (dict(airframe_mode_hz=[-3.0, 6.0]), "airframe_mode_hz[0]"),
                             (dict(airframe_mode_mass_kg=[400.0, 0.0]), "airframe_mode_mass_kg[1]"),
                             (dict(gear_hardening_per_m2=[1.0, 2.0, 3.0]), "gear_hardening_per_m2"),
                             (dict(gear_hardening_per_m2=[1.0, -2.0]), "gear_hardening_per_m2")]:
            (result,) = set_arrays(**values)
            assert not result.successful and result.reason.startswith(name) and "\n" not in result.reason, result.reason
        (removed,) = set_arrays(airframe_mode_hz=[])
        assert removed.successful, removed.reason
        count = len(peer.snapshot(states))
        assert wait_until(lambda: len(peer.snapshot(states)) > count + 200, 10.0)
        assert proc.poll() is None
    finally:
        assert stop_node(proc) == 0
        peer.close()
    text = log.read_text()
    assert "Traceback" not in text
    assert "airframe: gear axes at 0 deg, hardening [0.0, 0.0] 1/m^2, modes: 6 Hz, zeta 0.02, 500 kg at 90 deg" in text
    assert "modes: 3 Hz, zeta 0.03, 400 kg at 90 deg; 6 Hz, zeta 0.02, 500 kg at 0 deg" in text
    assert "gear axes at 30 deg, hardening [50.0, 20.0]" in text and text.rstrip().count("modes: none") >= 1
