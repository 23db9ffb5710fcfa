"""The (damped) Mathieu equation, ``x'' + c x' + (a - 2 q cos 2t) x = 0``.

Source: the Mathieu equation in the form of Abramowitz and Stegun (1964), ch. 20, eq. 20.1.1, whose
characteristic values ``a_m(q)``, ``b_m(q)`` (``scipy.special.mathieu_a``/``mathieu_b``) are the
transition curves of the Ince-Strutt stability chart for ``c = 0``; used by Sanches et al. (JGCD
2013) as the tutorial case of the lifting procedure. Period ``T = pi`` (time ``t`` nondimensional),
state ``x = [x, x']``.

Uncertain part (an LFT with ``D = 0``): two real scalars, **absolute** changes of the
coefficients, ``a -> a + delta_a``, ``q -> q + delta_q``::

    w_a = delta_a z_a,  z_a = x;        w_q = delta_q z_q,  z_q = 2 cos(2t) x
    x'' = -c x' - (a - 2 q cos 2t) x - w_a + w_q

so ``B = [[0, 0], [-1, 1]]``, ``C(t) = [[1, 0], [2 cos 2t, 0]]``. A mu margin of ``m`` means:
stable for every ``|delta_a| < m`` and ``|delta_q| < m`` together (a stable nominal needs ``c > 0``:
without damping the multipliers of the stable regions lie on the unit circle).
"""
from __future__ import annotations

import numpy as np

from .base import LinearPeriodicSystem, SystemDescriptionError, scalar_or_stack

PARAMETERS = {
    "a": (1.2, "the constant coefficient a"),
    "q": (0.4, "the amplitude q of the cos 2t coefficient"),
    "c": (0.0, "the damping coefficient c (>= 0)"),
}


class Mathieu(LinearPeriodicSystem):
    """``x'' + c x' + (a - 2 q cos 2t) x = 0`` as ``x' = A(t) x``, ``x = [x, x']``, period ``pi``."""

    n_states = 2
    period = np.pi
    time_unit = "t"
    channels = ("a", "q")

    def __init__(self, a: float = 1.2, q: float = 0.4, c: float = 0.0):
        values = {"a": a, "q": q, "c": c}
        for key, value in values.items():
            if not np.isfinite(value):
                raise SystemDescriptionError(f"{key}: must be finite, got {value}")
        if c < 0.0:
            raise SystemDescriptionError(f"c: the damping must be >= 0, got {c}")
        self.a, self.q, self.c = float(a), float(q), float(c)
        self.parameters = {"a": self.a, "q": self.q, "c": self.c}
        self.name = f"mathieu(a={self.a:g}, q={self.q:g}, c={self.c:g})"
        self.lce_settings = {"periods": 400, "transient_periods": 40, "steps_per_period": 128}

    def state_matrix(self, t) -> np.ndarray:
        def build(ts):
            out = np.zeros(ts.shape + (2, 2))
            out[:, 0, 1] = 1.0
            out[:, 1, 0] = -(self.a - 2.0 * self.q * np.cos(2.0 * ts))
            out[:, 1, 1] = -self.c
            return out
        return scalar_or_stack(t, build)

    def lft_matrices(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        a = self.state_matrix(t)
        b = np.broadcast_to(np.array([[0.0, 0.0], [-1.0, 1.0]]), t.shape + (2, 2)).copy()
        c = np.zeros(t.shape + (2, 2))
        c[:, 0, 0] = 1.0
        c[:, 1, 0] = 2.0 * np.cos(2.0 * t)
        return a, b, c, np.zeros(t.shape + (2, 2))


def make(**parameters) -> Mathieu:
    return Mathieu(**parameters)
