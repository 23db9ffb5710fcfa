"""gr_sim_node: the ground-resonance rotor simulator.

A thin ROS 2 adapter around :class:`grstab.simulate.RotorSimulator` (the model, aging, excitation
and noise all live in the ``grstab`` core). Parameters are documented in their descriptors and in
docs/gr_sim.md.

Topics and QoS (chosen for what each consumer needs; names and QoS from the one table,
:data:`grstab.outputs.TOPICS`; ``gr/...`` names are relative, so they resolve in the node's
namespace, e.g. ``/rotor1/gr/rotor_state`` with ``-r __ns:=/rotor1``):

- ``gr/rotor_state`` (gr_stability_msgs/RotorState), ``rate_hz`` samples per sim second:
  **reliable, keep_all**, volatile. The monitor identifies the rotor from consecutive samples
  and needs every one, and so does a bag recorder: with keep_all the writer keeps each sample
  until every reliable reader has acknowledged it, so a keep_all reader that falls behind (the
  monitor, the recorder) slows the publisher down (back-pressure: the simulator falls behind its
  pace, and says so) instead of losing samples. A reader that asks for keep_last (a dashboard)
  acknowledges on receipt and never holds the simulator back; it may lose its oldest samples.
- ``gr/sim/truth`` (gr_stability_msgs/SimTruth), ``truth_rate_hz``: **reliable, transient_local,
  depth 1**: a late joiner (plot, test, bag recorder) gets the current truth at once.
- ``/clock`` (rosgraph_msgs/Clock), only with ``real_time:=false``: **best effort, keep_last 1,
  volatile**, the profile rclpy's and rclcpp's time sources subscribe with (rclcpp::ClockQoS).

Stamps are sim time: with ``real_time:=true`` the wall-clock time of the start plus the sim time
(so stamps line up with other nodes' clocks); with ``real_time:=false`` the sim time itself, which
is also what ``/clock`` carries (run other nodes with ``use_sim_time:=true``).

Timing: in real time, a 100 Hz wall timer publishes every sample that became due since the last
tick. With ``real_time:=false`` the node steps as fast as it can (``time_scale`` 0) or paces at
``time_scale`` times real time (unpaced: 50 ms of sim time per batch, one ``/clock`` message
per batch). ``duration_s > 0`` ends the run
after that much sim time: the node waits (up to ``ACK_TIMEOUT_S``, 60 s) until reliable subscribers have
acknowledged every sample, then exits with code 0. Ctrl-C (SIGINT) exits with code 0 as well.
"""
from __future__ import annotations

import array
import math
import re
import time

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from gr_stability_msgs.msg import RotorState, SimTruth
from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RCLError  # what a publish that timed out raises
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from grstab import outputs
from grstab.aging import parse_blade_profiles
from grstab.excitation import ExcitationSettings
from grstab.model import DAMPER_LAWS, Airframe, AirframeMode
from grstab.pipeline import ParameterSpec
from grstab.presets import load_rotor
from grstab.ros import node_main, params, topics
from grstab.ros.waiting import SubscriberWait
from grstab.sensors import PRESETS as SENSOR_PRESETS
from grstab.sensors import SensorFaults
from grstab.simulate import (CHANNELS, DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, DEFAULT_NOISE_STD, DEFAULT_SENSORS,
                             RotorSimulator, SpeedProfile, SpeedVariation, small_angle_excess)

# Real-time / paced tick, s of wall time.
TICK_S = 0.01
# Sim time stepped per tick when unpaced (longer batches cost less executor overhead per sample).
UNPACED_BATCH_S = 0.05
# At most this much sim time per tick, so that parameter services stay responsive when behind.
MAX_BATCH_S = 0.25
# At the end of a run (duration_s), how long reliable readers that are behind get to acknowledge
# every sample (a recorder on a loaded machine can be seconds behind), s of wall time.
ACK_TIMEOUT_S = 60.0

# Noise parameter names and units, per measured channel of grstab.simulate.CHANNELS.
NOISE_UNITS = {"hub_displacement": "m", "lag_angle": "rad", "hub_velocity": "m_s", "lag_rate": "rad_s",
               "hub_acceleration": "m_s2", "lag_acceleration": "rad_s2"}
# Excitation parameter -> ExcitationSettings field.
EXCITATION_FIELDS = {"force_std_n": "force_std", "force_cutoff_hz": "cutoff_hz", "kick_amplitude_n": "kick_amplitude",
                     "kick_period_s": "kick_period", "kick_duration_s": "kick_duration",
                     "kick_direction_rad": "kick_direction"}
AGING_PARAMETERS = ("stiffness_aging", "damping_aging")
SPEED_VARIATION_FIELDS = {"speed_hunting_fraction": "hunting_fraction", "speed_hunting_hz": "hunting_hz",
                          "speed_random_fraction": "random_fraction", "speed_random_low_hz": "random_low_hz",
                          "speed_random_high_hz": "random_high_hz"}
"""Parameter -> :class:`grstab.simulate.SpeedVariation` field."""
AIRFRAME_MODE_FIELDS = {"airframe_mode_hz": "frequency_hz", "airframe_mode_damping_ratio": "damping_ratio",
                        "airframe_mode_mass_kg": "mass", "airframe_mode_direction_deg": "direction"}
"""Parameter (one value per mode) -> :class:`grstab.model.AirframeMode` field."""
AIRFRAME_PARAMETERS = ("gear_axis_angle_deg", "gear_hardening_per_m2", *AIRFRAME_MODE_FIELDS)
# Sensor-fault parameter -> SensorFaults.parse argument.
FAULT_PARAMETERS = {"sensor_stuck": "stuck", "sensor_dropped": "dropped", "sensor_bias_drift": "bias_drift"}


def noise_parameter(channel: str) -> str:
    return f"noise_{channel}_{NOISE_UNITS[channel]}"


def _spec(name, default, description, *, live=False, low=None, high=None, choices=()):
    """A row of :data:`PARAMETERS` (units are in the descriptions)."""
    return ParameterSpec(name, default, "-", description, low, high, tuple(choices), read_only=not live)


_BIG = 1e7
_AGING = ("one profile string per blade or one for all: 'const:0.05', 'drift:start=10,rate=0.001' (start s, "
          "rate 1/s), 'step:t=30,value=-1' (t s); times are sim time.")

PARAMETERS: tuple[ParameterSpec, ...] = (
    _spec("preset", "sanches2013", "Rotor description: a preset name (sanches2013, hammond1974) or the path of a "
          "YAML rotor file."),
    _spec("omega_rad_s", 0.0, "Rotor speed (start speed of a run-up) in rad/s; 0 = the rotor description's "
          "nominal speed.", low=0.0, high=1000.0),
    _spec("runup_omega_end_rad_s", 0.0, "Run-up (or run-down, to a lower speed): speed in rad/s reached at the "
          "end of the ramp; 0 = constant speed. The model includes the speed change's Omega' terms.",
          low=0.0, high=1000.0),
    _spec("runup_start_s", 0.0, "Run-up: sim time in s at which the ramp starts.", low=0.0, high=_BIG),
    _spec("runup_duration_s", 0.0, "Run-up: ramp duration in s (0 = a speed step).", low=0.0, high=_BIG),
    _spec("speed_hunting_fraction", 0.0, "Governor hunting: amplitude of a sinusoidal speed variation as a fraction "
          "of the governed speed (0.0075 = +-0.75 %; 0 = off). A live change restarts the variation at 0.",
          live=True, low=0.0, high=0.1),
    _spec("speed_hunting_hz", 0.3, "Governor hunting: frequency in Hz.", live=True, low=1e-3, high=50.0),
    _spec("speed_random_fraction", 0.0, "Random speed variation: standard deviation as a fraction of the governed "
          "speed (a sum of 32 sines of random frequencies in the band below, from seed; 0 = off).", live=True,
          low=0.0, high=0.1),
    _spec("speed_random_low_hz", 0.05, "Random speed variation: lowest frequency in Hz.", live=True, low=1e-3,
          high=50.0),
    _spec("speed_random_high_hz", 2.0, "Random speed variation: highest frequency in Hz (above speed_random_low_hz).",
          live=True, low=1e-3, high=50.0),
    _spec("damper_law", "", "Lag damper law of every blade; empty = as in the rotor description.",
          choices=("", *DAMPER_LAWS)),
    _spec("cl_ratio", 1.0, "Saturated damper: zero-rate slope C_L as a fraction of the linear C_d "
          "(dimensionless).", low=0.0, high=1.0),
    _spec("stiffness_aging", ("const:0",), f"Aging of the lag stiffness dK (relative, dimensionless), {_AGING}",
          live=True),
    _spec("damping_aging", ("const:0",), f"Aging of the lag damper dC (relative, dimensionless), {_AGING}", live=True),
    _spec("force_std_n", DEFAULT_EXCITATION.force_std, "Band-limited random hub force: standard deviation per axis in N (0 = off).",
          live=True, low=0.0, high=_BIG),
    _spec("force_cutoff_hz", DEFAULT_EXCITATION.cutoff_hz, "Band-limited random hub force: Butterworth low-pass cutoff in Hz "
          "(below rate_hz / 2).", live=True, low=0.01, high=1e5),
    _spec("kick_amplitude_n", 0.0, "Periodic hub kicks: amplitude in N (0 = off).", live=True, low=0.0, high=_BIG),
    _spec("kick_period_s", 5.0, "Periodic hub kicks: period in s (first kick after one period).", live=True,
          low=1e-3, high=_BIG),
    _spec("kick_duration_s", 0.02, "Periodic hub kicks: duration of each kick in s (at most the period).",
          live=True, low=1e-6, high=_BIG),
    _spec("kick_direction_rad", math.pi / 4, "Periodic hub kicks: direction in rad from the hub x axis.",
          live=True, low=-2 * math.pi, high=2 * math.pi),
    _spec("sensors", DEFAULT_SENSORS, "Sensor preset (docs/sensors.md): ideal (white noise on every channel, the "
          "noise_* figures), typical (realistic lag-angle sensors and accelerometers: noise, bias, quantisation, "
          "anti-alias filter, once-per-rev azimuth pulse), minimal (typical, but only lag angles, hub accelerations "
          "and the azimuth: the other channels are published empty, hub arrays NaN).", live=True,
          choices=tuple(SENSOR_PRESETS)),
    *(_spec(noise_parameter(channel), DEFAULT_NOISE_STD[channel],
            f"Measurement noise on {channel.replace('_', ' ')} with sensors ideal: standard deviation in "
            f"{NOISE_UNITS[channel].replace('_s2', '/s^2').replace('_s', '/s')} (0 = none; other presets use "
            f"their own figures).", live=True, low=0.0, high=_BIG) for channel in CHANNELS),
    _spec("noise_corner_hz", 0.0, "Measurement noise with sensors ideal: 0 = white; > 0 = coloured on every channel, "
          "the white noise through a first-order low-pass at this corner in Hz (below rate_hz / 2), the noise_* "
          "figures still its standard deviation.", live=True, low=0.0, high=_BIG),
    _spec("sensor_stuck", ("",), "Sensor fault: elements that stick at their value when the fault comes on, e.g. "
          "'lag_angle/2' (blade 2; hub elements 1 = x, 2 = y) or 'lag_angle' (all); '' = none.", live=True),
    _spec("sensor_dropped", ("",), "Sensor fault: channels that drop out (published empty, hub arrays NaN), e.g. "
          "'lag_rate'; '' = none.", live=True),
    _spec("sensor_bias_drift", ("",), "Sensor fault: elements whose bias ramps from when it is switched on, "
          "'element:rate' with the rate in the channel's unit per s, e.g. 'hub_acceleration/1:0.001'; '' = none.",
          live=True),
    _spec("gear_axis_angle_deg", 0.0, "Landing gear: angle in degrees of its principal axes from the hub x axis "
          "towards y; the rotor description's hub_stiffness / hub_damping [x, y] act along them.", live=True,
          low=-180.0, high=180.0),
    _spec("gear_hardening_per_m2", (0.0, 0.0), "Landing gear hardening, one value per principal axis in 1/m^2 "
          "(>= 0): the gear force along axis i is K_i (r_i + h_i r_i^3), r_i the hub displacement along it.",
          live=True),
    _spec("airframe_mode_hz", Parameter.Type.DOUBLE_ARRAY, "Airframe modes coupled to the hub (fuselage roll or "
          "pitch), one value per mode: natural frequency in Hz with the hub held fixed (> 0); unset or empty = no "
          "mode (the other airframe_mode_* arrays are then not used). A new mode starts at rest.", live=True),
    _spec("airframe_mode_damping_ratio", Parameter.Type.DOUBLE_ARRAY, "Airframe modes: damping ratio "
          "(dimensionless, >= 0), one value for every mode or one per mode of airframe_mode_hz.", live=True),
    _spec("airframe_mode_mass_kg", Parameter.Type.DOUBLE_ARRAY, "Airframe modes: modal mass in kg (> 0), one value "
          "for every mode or one per mode.", live=True),
    _spec("airframe_mode_direction_deg", Parameter.Type.DOUBLE_ARRAY, "Airframe modes: the hub direction each "
          "couples to, degrees from the hub x axis towards y (90 = a roll mode moving the hub along y), one value "
          "for every mode or one per mode.", live=True),
    _spec("initial_lag_rad", DEFAULT_INITIAL_LAG_RAD, "Initial lag angle of blade 1 in rad (the others start at rest).",
          low=-0.5, high=0.5),
    _spec("seed", 0, "Seed of the random hub force and the measurement noise.", low=0, high=2**31 - 1),
    _spec("duration_s", 0.0, "Sim time in s after which the node exits cleanly; 0 = run until stopped.",
          low=0.0, high=_BIG),
    _spec("rate_hz", 1000.0, "Rotor-state samples per sim second (Hz); the integration step is 1 / rate_hz.",
          low=1.0, high=1e5),
    _spec("truth_rate_hz", 10.0, "Sim-truth messages per sim second (Hz), at most rate_hz.", low=0.01, high=1e5),
    _spec("substeps", 1, "RK4 steps per sample interval.", low=1, high=100),
    _spec("real_time", True, "true: publish in real time (wall timer); false: as fast as possible (or paced by "
          "time_scale), publishing /clock."),
    _spec("wait_for_subscribers", 0, "Publish nothing until gr/rotor_state has this many subscribers "
          "(so that a bag recorder or test gets the first sample); the run starts then.", low=0, high=1000),
    _spec("time_scale", 0.0, "With real_time false: pace at this multiple of real time; 0 = unpaced "
          "(dimensionless).", low=0.0, high=1e4),
)
"""Every parameter of the node (its descriptors, the docs' table, --help and the launch checks)."""


def _describe(airframe: Airframe) -> str:
    """The airframe in one line (degrees, as the parameters give them)."""
    modes = "; ".join(f"{m.frequency_hz:g} Hz, zeta {m.damping_ratio:g}, {m.mass:g} kg at "
                      f"{math.degrees(m.direction):g} deg" for m in airframe.modes) or "none"
    return (f"gear axes at {math.degrees(airframe.gear_axis_angle):g} deg, hardening "
            f"{airframe.gear_hardening.tolist()} 1/m^2, modes: {modes}")


def _stamp(nanoseconds: int) -> Time:
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


class SimNode(Node):
    """Publishes the simulated rotor's motion and ground truth (see the module docstring)."""

    NODE_NAME = "gr_sim"
    EXECUTABLE = "gr_sim_node"
    PARAMETERS = PARAMETERS
    SUMMARY = "The ground-resonance rotor simulator: publishes gr/rotor_state and gr/sim/truth (and /clock in sim time)."

    def __init__(self):
        super().__init__(self.NODE_NAME)
        params.declare(self, self.PARAMETERS)
        p = self._values
        rotor = load_rotor(p("preset"))
        if p("damper_law"):
            rotor = rotor.with_damper(p("damper_law"), p("cl_ratio"))
        omega = p("omega_rad_s") or rotor.omega_nominal
        variation = self._speed_variation({}, start_s=0.0)
        if p("runup_omega_end_rad_s") > 0.0:
            speed = SpeedProfile(omega, p("runup_omega_end_rad_s"), p("runup_start_s"), p("runup_duration_s"),
                                 variation=variation)
        else:
            speed = SpeedProfile(omega, variation=variation)
        self.rate_hz, self.truth_rate_hz = p("rate_hz"), p("truth_rate_hz")
        if self.truth_rate_hz > self.rate_hz:
            raise ValueError(f"truth_rate_hz: must not exceed rate_hz = {self.rate_hz:g}, got {self.truth_rate_hz:g}")
        state0 = np.zeros(rotor.n_states)
        state0[2] = p("initial_lag_rad")  # blade 1: breaks the symmetry, so every mode starts moving
        self.sim = RotorSimulator(
            rotor, 1.0 / self.rate_hz, speed=speed, substeps=p("substeps"),
            stiffness_aging=parse_blade_profiles(p("stiffness_aging"), rotor.n_blades, "stiffness_aging"),
            damping_aging=parse_blade_profiles(p("damping_aging"), rotor.n_blades, "damping_aging"),
            excitation=self._excitation_settings({}), sensors=self._sensor_model({}),
            sensor_faults=self._sensor_faults({}, rotor.n_blades), seed=p("seed"), initial_state=state0,
            airframe=self._airframe({}))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.real_time = p("real_time")
        self.time_scale = 1.0 if self.real_time else p("time_scale")
        self.total_samples = round(p("duration_s") * self.rate_hz) if p("duration_s") > 0.0 else None
        self.finished = Future()
        self._batch = max(1, round(UNPACED_BATCH_S * self.rate_hz))
        self._max_batch = max(1, round(MAX_BATCH_S * self.rate_hz))
        self._epoch_ns = self.get_clock().now().nanoseconds if self.real_time else 0
        self._next_truth = 0.0
        self._behind_since = None
        self._left_small_angles = False
        self._stalled_writes = 0

        # names (relative: in the node's namespace; /clock absolute) and QoS from grstab.outputs.TOPICS
        self.state_pub = topics.publisher(self, outputs.ROTOR_STATE)
        self.truth_pub = topics.publisher(self, outputs.SIM_TRUTH)
        self.clock_pub = None if self.real_time else topics.publisher(self, outputs.CLOCK)
        want = p("wait_for_subscribers")
        self._subscriber_wait = SubscriberWait(self, [self.state_pub], want) if want else None
        self._wall_start = time.monotonic()
        paced = self.time_scale > 0.0
        self.timer = self.create_timer(TICK_S if paced else 0.0, self._tick)
        mode = "real time" if self.real_time else (f"{self.time_scale:g} x real time" if paced else "as fast as possible")
        self.get_logger().info(
            f"simulating {rotor.name} ({rotor.n_blades} blades, {', '.join(sorted(set(rotor.damper_law)))} dampers) "
            f"at {omega:.4g} rad/s, {self.rate_hz:g} Hz, {mode}"
            + (f", for {p('duration_s'):g} s" if self.total_samples else "")
            + ("" if self.sim.airframe.adds_nothing else f"; airframe: {_describe(self.sim.airframe)}"))

    # --- parameters -------------------------------------------------------------------------

    def _values(self, name):
        return self.get_parameter(name).value

    def on_finished(self):
        """Duration reached: let reliable subscribers catch up (up to ACK_TIMEOUT_S) before exiting:
        samples they have not acknowledged yet would be lost with the publisher."""
        if not self.state_pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S)):
            self.get_logger().warning(f"a rotor_state reader did not acknowledge every sample within "
                                      f"{ACK_TIMEOUT_S:g} s: it misses the last ones")
        self.get_logger().info(f"finished after {self.sim.time:g} s of sim time")

    def _excitation_settings(self, changes: dict) -> ExcitationSettings:
        return ExcitationSettings(**{field: float(changes.get(name, self._values(name)))
                                     for name, field in EXCITATION_FIELDS.items()})

    def _speed_variation(self, changes: dict, start_s: float) -> SpeedVariation:
        """The speed variation of the parameters with ``changes`` applied, starting at ``start_s``
        (sim time, s); ValueError naming the parameter when invalid."""
        try:
            return SpeedVariation(**{field: float(changes.get(name, self._values(name)))
                                     for name, field in SPEED_VARIATION_FIELDS.items()},
                                  seed=self._values("seed"), start_s=start_s)
        except ValueError as exc:  # the core names its fields: say the parameters' names
            message = str(exc)
            for name, field in SPEED_VARIATION_FIELDS.items():
                message = re.sub(rf"\b{field}\b", name, message)
            raise ValueError(message) from None

    def _sensor_model(self, changes: dict):
        """The sensor preset with ``changes`` applied (ideal: white noise of the noise_* parameters)."""
        name = changes.get("sensors", self._values("sensors"))
        if name not in SENSOR_PRESETS:
            raise ValueError(f"sensors: must be one of {list(SENSOR_PRESETS)}, got {name!r}")
        if name != "ideal":
            return SENSOR_PRESETS[name]
        noise = {c: float(changes.get(noise_parameter(c), self._values(noise_parameter(c)))) for c in CHANNELS}
        corner = float(changes.get("noise_corner_hz", self._values("noise_corner_hz")))
        return SENSOR_PRESETS["ideal"].with_noise_std(noise).with_noise_corner_hz(dict.fromkeys(CHANNELS, corner))

    def _airframe(self, changes: dict) -> Airframe:
        """The airframe of the parameters with ``changes`` applied; ValueError naming the parameter
        (and the mode, 0-based) when invalid."""
        def value(name):
            given = changes.get(name, self.get_parameter_or(name).value)  # None: declared without a value
            return [] if given is None else list(given)  # unset: no mode

        columns = {name: value(name) for name in AIRFRAME_MODE_FIELDS}
        n_modes = len(columns["airframe_mode_hz"])
        for name, values in columns.items():  # one value for every mode, or one per mode
            if n_modes and len(values) not in (1, n_modes):
                raise ValueError(f"{name}: expected 1 value (for every mode) or {n_modes} (one per mode of "
                                 f"airframe_mode_hz), got {len(values)}")
            columns[name] = values * n_modes if len(values) == 1 else values
        modes = []
        for j in range(n_modes):
            fields = {field: columns[name][j] for name, field in AIRFRAME_MODE_FIELDS.items()}
            fields["direction"] = math.radians(fields["direction"])
            try:
                modes.append(AirframeMode(**fields))
            except ValueError as exc:  # the core names its fields: say the parameter and the mode
                message = str(exc)
                for name, field in AIRFRAME_MODE_FIELDS.items():
                    message = message.replace(f"airframe mode {field}:", f"{name}[{j}]:")
                raise ValueError(message) from None
        hardening = value("gear_hardening_per_m2")
        try:
            return Airframe(gear_axis_angle=math.radians(float(changes.get("gear_axis_angle_deg",
                                                                           self._values("gear_axis_angle_deg")))),
                            gear_hardening=hardening, modes=tuple(modes))
        except ValueError as exc:
            raise ValueError(str(exc).replace("gear_hardening:", "gear_hardening_per_m2:", 1)) from None

    def _sensor_faults(self, changes: dict, n_blades: int) -> SensorFaults:
        return SensorFaults.parse(n_blades=n_blades, **{arg: list(changes.get(name, self._values(name)))
                                                        for name, arg in FAULT_PARAMETERS.items()})

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate live changes with the core and apply them all, or none (with the reason)."""
        changes = {p.name: p.value for p in params}
        n = self.sim.rotor.n_blades
        try:
            aging = {name: parse_blade_profiles(changes[name], n, name) for name in AGING_PARAMETERS if name in changes}
            excitation = None
            if any(name in changes for name in EXCITATION_FIELDS):
                excitation = self._excitation_settings(changes)
                excitation.validate(self.rate_hz)
            # noise levels need no check beyond their descriptors' ranges (finite, >= 0)
            sensing = "sensors" in changes or "noise_corner_hz" in changes or any(
                noise_parameter(c) in changes for c in CHANNELS)
            sensors = self._sensor_model(changes) if sensing else None
            if sensors is not None:
                sensors.validate(1.0 / self.rate_hz)
            faults = self._sensor_faults(changes, n) if any(name in changes for name in FAULT_PARAMETERS) else None
            variation = (self._speed_variation(changes, start_s=self.sim.time)
                         if any(name in changes for name in SPEED_VARIATION_FIELDS) else None)
            airframe = self._airframe(changes) if any(name in changes for name in AIRFRAME_PARAMETERS) else None
        except ValueError as exc:  # AgingProfileError, ExcitationError, SensorError, SpeedVariation's
            self.get_logger().warning(f"rejected parameter change: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.sim.set_aging(aging.get("stiffness_aging"), aging.get("damping_aging"))
        if excitation is not None:
            self.sim.excitation.configure(excitation)
        if sensors is not None or faults is not None:
            self.sim.set_sensors(sensors, faults)
        if variation is not None:
            self.sim.set_speed(variation=variation)
        if airframe is not None:
            self.sim.set_airframe(airframe)
            self.get_logger().info(f"airframe from t = {self.sim.time:g} s: {_describe(airframe)}")
        if aging:
            self._next_truth = self.sim.time  # publish the new truth with the next batch
        return SetParametersResult(successful=True)

    # --- stepping and publishing ------------------------------------------------------------

    def _tick(self):
        if self.finished.done():
            return
        if self._subscriber_wait is not None:
            if not self._subscriber_wait.ready():  # logs what it waits for, every few seconds
                return
            self._subscriber_wait = None
            self._wall_start = time.monotonic()
            if self.real_time:
                self._epoch_ns = self.get_clock().now().nanoseconds
        done = round(self.sim.time * self.rate_hz)
        if self.time_scale > 0.0:
            due = math.floor((time.monotonic() - self._wall_start) * self.time_scale * self.rate_hz) + 1
            self._warn_if_behind(due - done)
            count = min(due - done, self._max_batch)
        else:
            count = self._batch
        if self.total_samples is not None:
            count = min(count, self.total_samples - done)
        if count > 0:
            try:
                self._publish(self.sim.step(count))
            except Exception:
                if self.context.ok():
                    raise
                return  # shut down (SIGINT) in the middle of a batch: nothing left to do
        if self.total_samples is not None and done + count >= self.total_samples:
            self._publish_truth()
            self.finished.set_result(True)

    def _warn_if_behind(self, backlog: int):
        if backlog <= self._max_batch:
            self._behind_since = None
        elif self._behind_since is None:
            self._behind_since = self.sim.time
            remedy = ("lower rate_hz or substeps (or use real_time:=false)" if self.real_time
                      else "lower time_scale (0: unpaced), or a reader is holding the stream back")
            self.get_logger().warning(f"falling behind: {backlog / self.rate_hz:.2f} s of samples due; {remedy}")

    def _stamp_ns(self, t: float) -> int:
        return self._epoch_ns + round(t * 1e9)

    def _publish(self, samples):
        n = self.sim.rotor.n_dof
        if not self._left_small_angles:
            excess = small_angle_excess(self.sim.rotor.n_blades, samples.state)
            if excess:  # once: the run goes on (a diverging rotor is what the monitor must see)
                self._left_small_angles = True
                self.get_logger().warning(f"the motion leaves the small-angle model's validity at t = "
                                          f"{samples.time[-1]:.3f} s: {excess}; simulating on with the same equations")
        measured = samples.measured
        stamps = [self._stamp_ns(t) for t in samples.time.tolist()]
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=_stamp(stamps[-1])))
        # an absent per-blade channel is published empty; the fixed-size hub arrays stay NaN
        present = set(samples.present)
        lag_blocks = [(name, slice(block * n + 2, (block + 1) * n) if name in present else None)
                      for block, name in enumerate(("lag_angle", "lag_rate", "lag_acceleration"))]
        for i, (stamp, azimuth, omega) in enumerate(zip(stamps, samples.measured_azimuth.tolist(),
                                                        samples.measured_omega.tolist())):
            row = measured[i]
            msg = RotorState()
            msg.header.stamp = _stamp(stamp)
            msg.header.frame_id = "rotor_hub"
            msg.azimuth, msg.omega = azimuth, omega
            msg.hub_displacement, msg.hub_velocity, msg.hub_acceleration = row[0:2], row[n:n + 2], row[2 * n:2 * n + 2]
            for name, where in lag_blocks:
                setattr(msg, name, array.array("d", row[where].tobytes() if where is not None else b""))
            self._publish_state(msg)
        if self.sim.time >= self._next_truth:
            self._publish_truth()

    def _publish_state(self, msg):
        """Publish one rotor-state sample, waiting while a keep_all reader is full (back-pressure:
        Fast DDS gives up a blocked write after its max_blocking_time; the sample is retried, not
        dropped, so the stream stays lossless and sim time simply waits for the slowest reader)."""
        while True:
            try:
                self.state_pub.publish(msg)
                return
            except RCLError:
                if not self.context.ok():
                    raise
                self._stalled_writes += 1
                if self._stalled_writes in (1, 10, 100) or self._stalled_writes % 1000 == 0:
                    self.get_logger().warning(f"a rotor_state reader is full: waiting for it (back-pressure, "
                                              f"{self._stalled_writes} blocked writes so far)")

    def _publish_truth(self):
        truth = self.sim.truth()
        msg = SimTruth()
        msg.header.stamp = _stamp(self._stamp_ns(truth.time))
        msg.header.frame_id = "rotor_hub"
        msg.preset = self.sim.rotor.name
        msg.omega = truth.omega
        msg.stiffness_deviation = array.array("d", truth.stiffness_deviation.tobytes())
        msg.damping_deviation = array.array("d", truth.damping_deviation.tobytes())
        msg.damper_law = list(truth.damper_law)
        msg.damper_slope = array.array("d", truth.damper_slope.tobytes())
        self.truth_pub.publish(msg)
        self._next_truth = truth.time + 1.0 / self.truth_rate_hz


def main(args=None):
    return node_main.run(SimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
