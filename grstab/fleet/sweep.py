"""Sweeps on the fleet's engine: ``grstab map`` and the Monte-Carlo margin study on a Dask client.

The speed axis is cut into chunks, one task each; every task runs the serial function of
:mod:`grstab.stability_map` on its speeds, so each speed is computed by the same operations as in
the serial run and the results are identical (the Monte-Carlo draws are made once, here, and sent
to every task).
"""
from __future__ import annotations

import numpy as np

from .. import stability_map
from ..model import Rotor

CHUNKS_PER_WORKER = 4


def _chunks(values: np.ndarray, client) -> list[np.ndarray]:
    slots = max(1, sum(client.nthreads().values()))
    return [c for c in np.array_split(values, min(values.size, CHUNKS_PER_WORKER * slots)) if c.size]


def _map_chunk(rotor, omegas, deltas, uncertain, blades, n_h) -> np.ndarray:
    return stability_map.stability_map(rotor, omegas, deltas, uncertain, blades, n_h).max_multiplier


def _monte_carlo_chunk(rotor, omegas, deviations, uncertain, blades, n_h) -> np.ndarray:
    return stability_map.monte_carlo(rotor, omegas, deviations, uncertain, blades, n_h).max_multiplier


def _gather(client, function, rotor: Rotor, omegas, data, *rest) -> np.ndarray:
    """``function`` over the speed chunks on ``client``; the (n_omega, ...) results stacked in order."""
    shared = client.scatter(data, broadcast=True)
    futures = [client.submit(function, rotor, chunk, shared, *rest, pure=False) for chunk in _chunks(omegas, client)]
    return np.concatenate(client.gather(futures), axis=0)


def stability_map_on(client, rotor: Rotor, omegas, deltas, uncertain: str = "stiffness", blades=None,
                     n_h: int = 100) -> stability_map.StabilityMap:
    """:func:`grstab.stability_map.stability_map` computed on a ``distributed.Client``."""
    omegas, deltas = np.atleast_1d(np.asarray(omegas, float)), np.atleast_1d(np.asarray(deltas, float))
    head = stability_map.stability_map(rotor, omegas[:1], deltas[:1], uncertain, blades, 1)  # validates here
    values = _gather(client, _map_chunk, rotor, omegas, deltas, uncertain, blades, n_h)
    return stability_map.StabilityMap(rotor_name=rotor.name, omega=omegas, delta=deltas, max_multiplier=values,
                                      uncertain=uncertain, blades=head.blades, n_h=int(n_h))


def monte_carlo_on(client, rotor: Rotor, omegas, deviations, uncertain: str = "stiffness", blades=None,
                   n_h: int = 100) -> stability_map.MonteCarloStudy:
    """:func:`grstab.stability_map.monte_carlo` computed on a ``distributed.Client``."""
    omegas = np.atleast_1d(np.asarray(omegas, float))
    deviations = np.atleast_2d(np.asarray(deviations, float))
    head = stability_map.monte_carlo(rotor, omegas[:1], deviations[:1], uncertain, blades, 1)  # validates here
    values = _gather(client, _monte_carlo_chunk, rotor, omegas, deviations, uncertain, blades, n_h)
    return stability_map.MonteCarloStudy(rotor_name=rotor.name, omega=omegas, deviations=deviations,
                                         max_multiplier=values, uncertain=uncertain, blades=head.blades, n_h=int(n_h))
