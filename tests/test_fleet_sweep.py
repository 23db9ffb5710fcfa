"""Sweeps on Dask (grstab.fleet.sweep): stability maps and the Monte-Carlo margin study on a
LocalCluster (2 worker processes, one thread each) and through --workers / --scheduler, equal to
the serial run value for value."""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from grstab import stability_map
from grstab.cli import main
from grstab.fleet.cluster import client_for
from grstab.fleet.sweep import monte_carlo_on, stability_map_on
from grstab.presets import sanches2013

GRSTAB = str(pathlib.Path(sys.executable).with_name("grstab"))
ROTOR = sanches2013()
OMEGAS = np.linspace(8 * np.pi, 12 * np.pi, 7)


@pytest.fixture(scope="module")
def client():
    with client_for(workers=2) as c:
        yield c


def serial(*args) -> dict:
    """The serial command in a subprocess (one BLAS thread, as a worker has)."""
    done = subprocess.run([GRSTAB, *map(str, args), "--json"], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_map_on_the_cluster_equals_the_serial_map(client):
    deltas = np.linspace(-0.1, 0.1, 5)
    smap = stability_map_on(client, ROTOR, OMEGAS, deltas, "damping", (1, 2), n_h=20)
    reference = stability_map.stability_map(ROTOR, OMEGAS, deltas, "damping", (1, 2), n_h=20)
    np.testing.assert_array_equal(smap.max_multiplier, reference.max_multiplier)
    assert (smap.blades, smap.uncertain, smap.n_h) == (reference.blades, reference.uncertain, reference.n_h)


def test_monte_carlo_on_the_cluster_equals_the_serial_study(client):
    draws = stability_map.draw_deviations(30, 4, mean=0.04, std=0.05, seed=3)
    study = monte_carlo_on(client, ROTOR, OMEGAS, draws, "stiffness", None, n_h=20)
    reference = stability_map.monte_carlo(ROTOR, OMEGAS, draws, "stiffness", None, n_h=20)
    np.testing.assert_array_equal(study.max_multiplier, reference.max_multiplier)
    assert 0.0 <= study.probability.min() and study.probability.max() <= 1.0
    assert study.probability.max() > 0.0  # +4 % on average: some draws are past the 8.5 % margin somewhere


def test_draws_repeat_and_respect_the_bounds():
    a, b = stability_map.draw_deviations(100, 4, 0.0, 2.0, seed=1), stability_map.draw_deviations(100, 4, 0.0, 2.0, seed=1)
    np.testing.assert_array_equal(a, b)
    assert a.min() == -1.0 and a.shape == (100, 4)


def test_commands_with_a_scheduler_equal_the_serial_commands(client, tmp_path, capsys):
    address = client.scheduler_info()["address"]
    common = ["--omega-range", "8pi:12pi:5", "--nh", "20"]
    for command, extra in (("map", ["--delta-range", "-0.1:0.1:3"]),
                           ("monte-carlo", ["--samples", "20", "--std", "0.05", "--seed", "4"])):
        reference = serial(command, *common, *extra, "-o", tmp_path / f"{command}_serial.png")
        assert main([command, *common, *extra, "-o", str(tmp_path / f"{command}_dask.png"), "--scheduler", address,
                     "--json"]) == 0
        payload = json.loads(capsys.readouterr().out)
        assert (tmp_path / f"{command}_dask.csv").read_text() == (tmp_path / f"{command}_serial.csv").read_text()
        for key in ("max_multiplier", "max_probability"):
            assert payload.get(key) == reference.get(key)


def test_cluster_options_are_checked(capsys, monkeypatch):
    monkeypatch.setattr("grstab.fleet.cluster.CONNECT_TIMEOUT", "1s")
    assert main(["map", "--omega-range", "30:31:2", "--delta-range", "0:0.1:2", "-o", "/tmp/x.png",
                 "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "not with --scheduler" in capsys.readouterr().err
    assert main(["monte-carlo", "--omega-range", "30:31:2", "-o", "/tmp/x.png", "--scheduler",
                 "tcp://127.0.0.1:1"]) == 2
    assert "cannot connect" in capsys.readouterr().err
