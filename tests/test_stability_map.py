"""grstab.stability_map: batched maps against per-point Floquet, the spec's stability boundaries, and
the hammond1974 unstable speed ranges."""
import numpy as np
import pytest

from grstab import floquet
from grstab.lft import UncertainLTP
from grstab.presets import hammond1974, sanches2013
from grstab.stability_map import plot, stability_map, unstable_intervals, write_csv

OMEGA = 10.0 * np.pi


def test_map_equals_the_per_point_switched_and_accurate_floquet():
    rotor = sanches2013()
    omegas, deltas = np.array([28.0, OMEGA, 36.0]), np.array([-0.3, 0.0, 0.1])
    smap = stability_map(rotor, omegas, deltas, "stiffness", (0, 3), n_h=100)
    assert smap.max_multiplier.shape == (3, 3) and smap.blades == (0, 3)
    for i, omega in enumerate(omegas):
        ltp = UncertainLTP(rotor, omega, "stiffness", (0, 3))
        for j, delta in enumerate(deltas):
            point = floquet.max_multiplier(ltp.switched_monodromy(np.full(2, delta), 100))
            assert smap.max_multiplier[i, j] == pytest.approx(point, abs=1e-12)
            accurate = floquet.max_multiplier(ltp.monodromy(np.full(2, delta)))
            assert smap.max_multiplier[i, j] == pytest.approx(accurate, abs=1e-4)


def test_symmetric_stiffness_boundary_is_at_the_spec_margin():
    # Spec 02: margin about 8.3 % (mu = 12), and +8.5 % on every blade is marginally unstable.
    smap = stability_map(sanches2013(), [OMEGA], np.linspace(0.0, 0.12, 25), "stiffness")
    (start, end), = unstable_intervals(smap.delta, smap.max_multiplier[0])
    assert 0.080 < start < 0.085 and end == pytest.approx(0.12)


def test_blade_4_alone_stays_stable_down_to_about_minus_90_percent():
    smap = stability_map(sanches2013(), [OMEGA], np.linspace(-1.0, 1.0, 41), "stiffness", (3,))
    (start, end), = unstable_intervals(-smap.delta[::-1], smap.max_multiplier[0, ::-1])
    assert 0.85 < start < 0.95 and end == pytest.approx(1.0)


def test_unstable_intervals_interpolates_the_crossings():
    x = np.arange(6.0)
    values = np.array([1.5, 0.5, 0.5, 1.5, 1.5, 0.5])
    assert unstable_intervals(x, values) == [(0.0, 0.5), (2.5, 4.5)]
    assert unstable_intervals(x, values, tol=0.6) == []
    assert unstable_intervals(x, np.full(6, 0.9)) == []
    with pytest.raises(ValueError, match="^x, max_multiplier_values:"):
        unstable_intervals(x, values[:3])


def test_hammond_unstable_speed_ranges():
    rotor = hammond1974()
    omegas = np.arange(10.0, 36.01, 0.25)
    # one lag damper out: the spec's roughly 22-32 rad/s
    one_out = stability_map(rotor, omegas, [-1.0], "damping", (3,), n_h=100)
    (start, end), = unstable_intervals(omegas, one_out.max_multiplier[:, 0])
    assert abs(start - 22.0) < 0.5 and abs(end - 32.0) < 0.5
    # no damping anywhere (lag and landing-gear dampers out): the spec's roughly 14-19 and 21-32 rad/s;
    # its stable multipliers lie on the unit circle, hence the round-off tolerance.
    undamped = stability_map(rotor.replace(hub_damping=np.zeros(2)), omegas, [-1.0], "damping", n_h=100)
    bands = unstable_intervals(omegas, undamped.max_multiplier[:, 0], tol=1e-9)
    assert len(bands) == 2
    for (start, end), (spec_start, spec_end) in zip(bands, [(14.0, 19.0), (21.0, 32.0)]):
        assert abs(start - spec_start) < 0.5 and abs(end - spec_end) < 0.5
    # lag dampers out but the gear dampers kept: the gear damping destabilises the regressing lag
    # mode at every speed (see docs/floquet-lifting.md), weakly at low speed.
    speeds = np.arange(2.0, 61.0, 4.0)
    gear_only = stability_map(rotor, speeds, [-1.0], "damping", n_h=100)
    assert np.all(gear_only.max_multiplier > 1.0 + 1e-6)
    low = UncertainLTP(rotor, 2.0, "damping")
    assert floquet.max_multiplier(low.monodromy(np.full(4, -1.0))) == pytest.approx(1.0000647, abs=5e-7)


def test_csv_and_png_are_written(tmp_path):
    smap = stability_map(sanches2013(), np.linspace(28.0, 36.0, 5), np.linspace(-0.1, 0.1, 4), "damping", n_h=20)
    csv = write_csv(smap, tmp_path / "map.csv")
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert csv.read_text().splitlines()[0] == "omega_rad_s,delta,max_multiplier"
    np.testing.assert_allclose(table[:, 2].reshape(5, 4), smap.max_multiplier, rtol=1e-9)
    np.testing.assert_allclose(table[:4, 1], smap.delta)
    assert smap.stable.any() and not smap.stable.all()  # the boundary crosses this grid
    for path in (plot(smap, tmp_path / "map.png"),
                 plot(stability_map(sanches2013(), [OMEGA], np.linspace(0, 0.1, 3), n_h=20), tmp_path / "line.png")):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("kwargs, name", [
    (dict(omegas=[]), "omegas, deltas"), (dict(uncertain="both"), "uncertain"), (dict(omegas=[-1.0]), "omega"),
])
def test_bad_input_names_the_argument(kwargs, name):
    args = dict(rotor=sanches2013(), omegas=[OMEGA], deltas=[0.0]) | kwargs
    with pytest.raises(ValueError, match=rf"^{name}:"):
        stability_map(**args)
