"""Argument helpers shared by the ``grstab`` subcommands.

Every analysis subcommand describes the rotor the same way::

    --preset sanches2013 | --rotor my_rotor.yaml     (exactly one; default: --preset sanches2013)
    --omega 31.4                                     (rad/s; default: the rotor's nominal speed)
    --aging dK=0,0,0,0.5,dC=0,0,0,-1                 (relative per-blade deviations, repeatable)
    --blades 1,3-4                                   (1-based on the command line, 0-based in code)
    --json                                           (machine-readable output on stdout)

Typical use in a subcommand module::

    def register(subparsers):
        p = subparsers.add_parser("floquet", help=...)
        add_rotor_arguments(p)
        add_json_argument(p)
        p.set_defaults(func=run)

    def run(args):
        rotor, omega = rotor_from_args(args)
        ...
        emit(args, payload, text)

Parsing errors raise :class:`grstab.cli.CliError` with a message naming the option, which
``grstab.cli.main`` prints as one line.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
from dataclasses import dataclass

import numpy as np

from ..aging import AgingProfileError, check_deviation
from ..model import Rotor, state_matrix
from ..presets import PRESETS, load_rotor, preset
from . import CliError

AGING_KEYS = {"dK": "stiffness_deviation", "dC": "damping_deviation"}


class ArgumentParser(argparse.ArgumentParser):
    """argparse with usage errors as one :class:`CliError` line (``grstab: lce: argument --method:
    invalid choice ...; see grstab lce --help``) instead of a usage block; the subcommands' parsers
    are of the same class (argparse makes them of the parent's)."""

    def error(self, message):
        command = self.prog.removeprefix("grstab").strip()
        raise CliError(f"{command + ': ' if command else ''}{' '.join(str(message).split())}; "
                       f"see grstab {command + ' ' if command else ''}--help")


def add_rotor_arguments(parser: argparse.ArgumentParser, omega: bool = True, aging: bool = True) -> None:
    """Add ``--preset``/``--rotor`` (mutually exclusive), and optionally ``--omega`` and ``--aging``."""
    allow_negative_ranges(parser)
    source = parser.add_mutually_exclusive_group()
    # No argparse ``choices``: an unknown preset is reported by load_rotor as one line.
    source.add_argument("--preset", metavar="NAME", help=f"rotor parameter set, one of {', '.join(sorted(PRESETS))} "
                                                        "(default: sanches2013)")
    source.add_argument("--rotor", metavar="YAML", help="rotor description file (see grstab.presets)")
    if omega:
        parser.add_argument("--omega", type=str, metavar="RAD_S",
                            help="rotor speed in rad/s (default: the rotor's nominal speed); 'pi' allowed, e.g. 10pi")
    if aging:
        parser.add_argument("--aging", action="append", default=[], metavar="dK=..,dC=..",
                            help="nominal aged state: relative per-blade deviations, e.g. dK=0,0,0,0.5 or "
                                 "dC=-1 (one value: every blade); repeatable")


def allow_negative_ranges(parser: argparse.ArgumentParser) -> None:
    """Let option values such as ``-0.2:0.2:41`` or ``-pi`` through as values.

    argparse takes any token starting with ``-`` for an option unless it looks like a plain
    negative number; widening the parser's negative-number pattern (a long-standing argparse
    attribute) spares users the ``--delta-range=-0.2:0.2:41`` spelling. None of our options
    starts with a digit, so nothing becomes ambiguous.
    """
    parser._negative_number_matcher = re.compile(r"^-(\d|\.\d|pi)[^=]*$")


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def add_cluster_arguments(parser: argparse.ArgumentParser, default_help: str = "in this process") -> None:
    """``--workers N`` (a Dask LocalCluster of N processes) and ``--scheduler ADDRESS`` (an existing
    Dask scheduler); see :func:`grstab.fleet.cluster.client_for`."""
    group = parser.add_argument_group("parallel (Dask distributed; see docs/fleet.md)")
    group.add_argument("--workers", type=int, metavar="N", help=f"a LocalCluster of N worker processes (default: "
                                                                f"{default_help})")
    group.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (e.g. tcp://host:8786)")


def check_cluster_arguments(args, serial_workers: int | None = None) -> bool:
    """Whether the options ask for Dask (``--scheduler``, or ``--workers`` other than
    ``serial_workers``); CliError for a negative ``--workers`` or both options."""
    if args.workers is not None and args.workers < 0:
        raise CliError(f"--workers: must be >= 0, got {args.workers}")
    if args.scheduler is not None and args.workers is not None:
        raise CliError("--workers: not with --scheduler (the cluster has its own workers)")
    return args.scheduler is not None or (args.workers is not None and args.workers != serial_workers)


def add_blades_argument(parser: argparse.ArgumentParser, help_text: str = "blades, 1-based (e.g. 1,3-4; default: all)") -> None:
    parser.add_argument("--blades", metavar="LIST", help=help_text)


def load_rotor_arg(args) -> Rotor:
    """The rotor named by ``--preset``/``--rotor`` with ``--aging`` applied (if the parser has it)."""
    path = getattr(args, "rotor", None)
    rotor = load_rotor(path) if path else preset(getattr(args, "preset", None) or "sanches2013")
    aging = getattr(args, "aging", None)
    if aging:
        rotor = rotor.aged(**parse_aging(aging, rotor.n_blades))
    return rotor


def rotor_from_args(args) -> tuple[Rotor, float]:
    """``(rotor, omega)``: the (aged) rotor and the speed in rad/s (``--omega`` or the nominal)."""
    rotor = load_rotor_arg(args)
    text = getattr(args, "omega", None)
    omega = rotor.omega_nominal if text is None else parse_float(text, "--omega")
    if not omega > 0.0:
        raise CliError(f"--omega: the rotor speed must be positive, got {omega}")
    rotor_rate(rotor, omega)  # CliError when the model overflows at this speed
    return rotor, omega


def parse_float(text: str, option: str) -> float:
    """A finite float; ``pi`` and a ``pi`` suffix are accepted (``10pi``, ``2.5*pi``)."""
    raw = str(text).strip()
    try:
        if raw.lower().endswith("pi"):
            factor = raw[:-2].rstrip("*").strip()
            value = float(factor + "1" if factor in ("", "+", "-") else factor) * math.pi
        else:
            value = float(raw)
    except ValueError:
        raise CliError(f"{option}: expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise CliError(f"{option}: expected a finite number, got {text!r}")
    return value


def parse_aging(values, n_blades: int) -> dict[str, np.ndarray]:
    """Parse ``--aging`` strings into ``Rotor.aged`` keyword arguments.

    Each string is a comma-separated list where a token ``KEY=v`` starts a new key and bare
    tokens continue it: ``dK=0,0,0,0.5,dC=0,0,0,-1``. Keys are ``dK`` (stiffness) and ``dC``
    (damping); one value applies to every blade, otherwise exactly ``n_blades`` values.
    """
    if isinstance(values, str):
        values = [values]
    collected: dict[str, list[float]] = {}
    for text in values:
        key = None
        for token in str(text).replace(";", ",").split(","):
            token = token.strip()
            if not token:
                continue
            if "=" in token:
                key, token = (part.strip() for part in token.split("=", 1))
                if key not in AGING_KEYS:
                    raise CliError(f"--aging: unknown key {key!r}; known: {', '.join(AGING_KEYS)}")
                if key in collected:
                    raise CliError(f"--aging: {key} given twice")
                collected[key] = []
            elif key is None:
                raise CliError(f"--aging: expected KEY=values (dK=... or dC=...), got {text!r}")
            collected[key].append(parse_float(token, f"--aging {key}"))
    result = {}
    for key, numbers in collected.items():
        if len(numbers) not in (1, n_blades):
            raise CliError(f"--aging: {key} needs 1 or {n_blades} values (one per blade), got {len(numbers)}")
        _check_deviation(f"--aging {key}", min(numbers))
        result[AGING_KEYS[key]] = np.broadcast_to(np.array(numbers), (n_blades,)).copy()
    return result


def _check_deviation(option: str, value: float) -> None:
    """CliError unless ``value`` is a valid relative deviation (:func:`grstab.aging.check_deviation`)."""
    try:
        check_deviation(option, value)
    except AgingProfileError as exc:
        raise CliError(str(exc)) from None


def parse_blades(text: str | None, n_blades: int) -> tuple[int, ...] | None:
    """``--blades`` (1-based, ``1,3-4`` or ``all``) -> sorted 0-based tuple; ``None`` for all blades."""
    if text is None or str(text).strip().lower() == "all":
        return None
    chosen: set[int] = set()
    for token in str(text).split(","):
        token = token.strip()
        try:
            if "-" in token:
                first, last = (int(part) for part in token.split("-", 1))
            else:
                first = last = int(token)
        except ValueError:
            raise CliError(f"--blades: expected 1-based blade numbers like 1,3-4, got {text!r}") from None
        if first > last or first < 1 or last > n_blades:
            raise CliError(f"--blades: blade numbers must be within 1..{n_blades}, got {token!r}")
        chosen.update(range(first - 1, last))
    return tuple(sorted(chosen))


def parse_list(text: str, convert, option: str, allowed=None) -> list:
    """A comma-separated list converted element by element (``int``, ``str``, ...)."""
    items = [item.strip() for item in str(text).split(",") if item.strip()]
    if not items:
        raise CliError(f"{option}: expected a comma-separated list, got {text!r}")
    try:
        values = [convert(item) for item in items]
    except ValueError:
        raise CliError(f"{option}: cannot read {text!r} as a list of {getattr(convert, '__name__', 'values')}") from None
    if allowed is not None:
        bad = [v for v in values if v not in allowed]
        if bad:
            raise CliError(f"{option}: {bad[0]!r} is not one of {', '.join(map(str, allowed))}")
    return values


MAX_RANGE_COUNT = 10**7
"""Most values one ``START:STOP:COUNT`` range may have (80 MB of values; a grid's cost is
checked against the limits by :func:`check_cost` before it is built)."""


def parse_range_spec(text: str, option: str, deviation: bool = False) -> tuple[float, float, int]:
    """``A:B:N`` -> ``(A, B, N)`` (``1 <= N <= MAX_RANGE_COUNT``; ``pi`` allowed in A and B); with
    ``deviation`` both ends must be relative deviations ``>= -1``, as ``--aging``'s."""
    parts = str(text).split(":")
    if len(parts) != 3:
        raise CliError(f"{option}: expected START:STOP:COUNT, got {text!r}")
    start, stop = parse_float(parts[0], option), parse_float(parts[1], option)
    try:
        count = int(parts[2])
    except ValueError:
        raise CliError(f"{option}: COUNT must be an integer, got {parts[2].strip()[:40]!r}") from None
    if count < 1:
        raise CliError(f"{option}: COUNT must be at least 1, got {count}")
    if count > MAX_RANGE_COUNT:
        raise CliError(f"{option}: COUNT must be at most {MAX_RANGE_COUNT}, got {_short(count)}")
    if deviation:
        _check_deviation(option, min(start, stop))
    return start, stop, count


def parse_range(text: str, option: str, deviation: bool = False) -> np.ndarray:
    """``A:B:N`` -> ``np.linspace(A, B, N)``; see :func:`parse_range_spec`."""
    return np.linspace(*parse_range_spec(text, option, deviation))


def _short(number) -> str:
    text = str(number)
    return text if len(text) <= 20 else f"{float(number):.3g}" if number < 1e300 else f"a {len(text)}-digit number"


def to_jsonable(value):
    """Convert numpy scalars/arrays and complex numbers (``{"re": .., "im": ..}``) for ``json``."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (complex, np.complexfloating)):
        return {"re": float(value.real), "im": float(value.imag)}
    if isinstance(value, np.generic):
        return value.item()
    return value


def emit(args, payload: dict, text: str) -> None:
    """Print ``payload`` as JSON if ``--json`` was given, else the human-readable ``text``."""
    if getattr(args, "json", False):
        print(json.dumps(to_jsonable(payload), indent=2))
    else:
        print(text)


# --- resource limits: every size and time checked against the machine before anything is allocated ---

MAX_SECONDS_ENV = "GRSTAB_MAX_SECONDS"
MAX_MEMORY_ENV = "GRSTAB_MAX_MEMORY_GB"
DEFAULT_MAX_SECONDS = 600.0
"""Default time limit (s): a computation estimated to take longer is refused (typically a typo
such as ``--duration 1e9``); ``--max-seconds`` or ``$GRSTAB_MAX_SECONDS`` lifts it."""

# Cost model constants, measured on the 2-core development machine under load (the estimates are
# meant to be within a few times of the truth, enough to tell a minute from a week):
FEV_S = 1.0e-4
"""One right-hand-side evaluation of the monodromy ODE (``grstab floquet``; 72-160 us measured)."""
SUBINTERVAL_S = 2.0e-5
"""One sub-interval of a switched or lifted monodromy (one small expm and product; ``map``, ``lift-check``)."""
LCE_STEP_S = 1.5e-4
"""One RK4 step of the nonlinear model plus its Jacobian and QR (``lce``; 184 us measured for 12 states)."""
FLOP_S = 1.0e-9
"""One dense floating-point operation of the size-dependent parts (n^3 terms)."""
MU_ANGLE_FLOP_FACTOR = 2.5
"""``mu``: seconds per angle of the upper-bound grid = this x FLOP_S x (p n_h)^3."""


def add_limit_arguments(parser: argparse.ArgumentParser) -> None:
    """``--max-seconds`` and ``--max-memory-gb`` (see :func:`check_cost`)."""
    group = parser.add_argument_group("resource limits (checked before computing)")
    group.add_argument("--max-seconds", metavar="S",
                       help=f"refuse a computation estimated to take longer than S seconds (default: "
                            f"${MAX_SECONDS_ENV}, else {DEFAULT_MAX_SECONDS:g})")
    group.add_argument("--max-memory-gb", metavar="GB",
                       help=f"refuse a computation estimated to need more memory (default: ${MAX_MEMORY_ENV}, "
                            "else half of this machine's memory or what is free, whichever is less)")


def machine_memory_bytes() -> float:
    """The default memory limit: half of the physical memory, or the memory available now
    (``MemAvailable`` of /proc/meminfo, where there is one) if that is less."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        total = 8 * 2**30
    limit = 0.5 * total
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    limit = min(limit, 1024.0 * float(line.split()[1]))
    except (OSError, ValueError, IndexError):
        pass
    return limit


def _limit(args, option: str, env: str, default) -> float:
    """The value of ``option``, else of the environment variable ``env``, else ``default()``."""
    text = getattr(args, option.lstrip("-").replace("-", "_"), None)
    source = option
    if text is None and os.environ.get(env):
        text, source = os.environ[env], f"${env}"
    if text is None:
        return default()
    value = parse_float(text, source)
    if not value > 0.0:
        raise CliError(f"{source}: must be positive, got {value:g}")
    return value


def limits(args) -> tuple[float, float]:
    """``(seconds, bytes)``: the time and memory limits of this run."""
    seconds = _limit(args, "--max-seconds", MAX_SECONDS_ENV, lambda: DEFAULT_MAX_SECONDS)
    gigabytes = _limit(args, "--max-memory-gb", MAX_MEMORY_ENV, lambda: machine_memory_bytes() / 1e9)
    return seconds, 1e9 * gigabytes


@dataclass(frozen=True)
class Cost:
    """An estimate of a computation: wall time (s), peak memory (bytes) and what it is made of
    (``"4.8e+11 integration steps"``, for the message). ``a + b``: one after the other (the times
    add up, the larger peak memory counts, the message names the longer part)."""

    seconds: float
    memory_bytes: float
    size: str

    def __add__(self, other: "Cost") -> "Cost":
        return Cost(self.seconds + other.seconds, max(self.memory_bytes, other.memory_bytes),
                    self.size if self.seconds >= other.seconds else other.size)


def as_count(value) -> float:
    """A (possibly huge) count as a float; inf beyond float range."""
    try:
        return float(value)
    except OverflowError:
        return math.inf


def _human_seconds(seconds: float) -> str:
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 10 * size:
            return f"{seconds:.3g} s ({seconds / size:.3g} {unit})"
    return f"{seconds:.3g} s"


def check_cost(args, cost: Cost) -> None:
    """CliError (one line: the estimate, the limit, how to lift it) when ``cost`` exceeds the time
    or memory limit of :func:`limits`. Call it after validating the options and before computing."""
    seconds_limit, memory_limit = limits(args)
    over = []
    if not cost.seconds <= seconds_limit:
        over.append(f"about {_human_seconds(cost.seconds)}, over the limit of {seconds_limit:g} s "
                    f"(--max-seconds S or ${MAX_SECONDS_ENV} lifts it)")
    if not cost.memory_bytes <= memory_limit:
        over.append(f"about {cost.memory_bytes / 1e9:.3g} GB of memory, over the limit of "
                    f"{memory_limit / 1e9:.3g} GB (--max-memory-gb GB or ${MAX_MEMORY_ENV} lifts it)")
    if over:
        command = getattr(args, "command", None)
        raise CliError(f"{command + ': ' if command else ''}{cost.size} would take {' and '.join(over)}")


MAX_TIME_SCALE_SPAN = 1e15
"""Largest ratio of the fastest to the slowest (non-zero) rate of a model that an integration is
attempted for: beyond it double precision (eps 2.2e-16) cannot carry both time scales, and the
adaptive integrator's steps grow without bound (sanches2013 at 1e20 rad/s, a span of 1e19)."""


def rate_range(a_stack, option: str = "--omega") -> tuple[float, float]:
    """``(fastest, slowest)``: the largest and the smallest non-zero eigenvalue modulus (1/s) of
    the state matrices ``a_stack`` (shape (m, n, n)) of a periodic system over its period; the
    fastest is the motion an integrator has to follow. CliError when the matrices are not finite
    (a speed so large that the model's terms overflow) or span more than :data:`MAX_TIME_SCALE_SPAN`."""
    a_stack = np.asarray(a_stack, dtype=float)
    if not np.all(np.isfinite(a_stack)):
        raise CliError(f"{option}: the model's matrices overflow (are not finite) at this speed")
    moduli = np.abs(np.linalg.eigvals(a_stack)).ravel()
    fastest = float(moduli.max())
    nonzero = moduli[moduli > 1e-300]
    slowest = float(nonzero.min()) if nonzero.size else fastest
    if fastest > MAX_TIME_SCALE_SPAN * slowest:
        raise CliError(f"{option}: the model's time scales span a factor {fastest / slowest:.2g} at this speed "
                       f"(fastest / slowest motion), more than double precision resolves ({MAX_TIME_SCALE_SPAN:g})")
    return fastest, slowest


def fastest_rate(a_stack, option: str = "--omega") -> float:
    """The fastest rate of :func:`rate_range`."""
    return rate_range(a_stack, option)[0]


def rotor_rates(rotor: Rotor, omega: float, option: str = "--omega") -> tuple[float, float]:
    """:func:`rate_range` of the rotor's LTP model at ``omega`` (8 azimuths over a revolution)."""
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            a_stack = state_matrix(rotor, np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False), omega)
    except OverflowError:
        a_stack = np.full((1, 1, 1), np.inf)
    return rate_range(a_stack, option)


def rotor_rate(rotor: Rotor, omega: float, option: str = "--omega") -> float:
    """The fastest rate of :func:`rotor_rates`."""
    return rotor_rates(rotor, omega, option)[0]


def integration_cost(n: int, rate: float, period: float, rtol: float = 1e-10, slowest: float | None = None) -> Cost:
    """Adaptive DOP853 integration of the ``n x n`` monodromy over ``period`` (s) of a system whose
    fastest rate is ``rate`` (1/s) (:func:`grstab.floquet.ltp_monodromy`; for the rotor an upper
    bound: :func:`grstab.floquet.monodromy` integrates adaptively only where its cheaper fixed
    steps do not converge). Steps (fitted to the
    step counts of the presets from 0.01 to 1e16 rad/s): accuracy-limited ``min(3x, 40 sqrt(x))``
    for ``x = rate T`` radians of the fastest motion, times ``1 + (span / 1e9)^0.42`` for a span
    ``rate / slowest`` of time scales (rounding makes the error control work harder), at least the
    explicit method's stability limit ``x / 6``; solve_ivp keeps every step's state."""
    x = rate * period
    span = rate / slowest if slowest else 1.0
    accuracy = min(3.0 * x, 40.0 * math.sqrt(x)) * (1e-10 / rtol) ** 0.125
    steps = max((20.0 + accuracy) * (1.0 + (span / 1e9) ** 0.42), x / 6.0)
    seconds = steps * 12 * (FEV_S + FLOP_S * 2 * n**3)
    return Cost(seconds, steps * (n * n + 2) * 8.0 + 1e6, f"{steps:.2g} integration steps")


def switched_cost(monodromies: float, n_h: float, n: int, label: str = "points") -> Cost:
    """``monodromies`` switched/lifted monodromies of ``n_h`` sub-intervals each, ``n`` states
    (:func:`grstab.floquet.switched_monodromy`, :mod:`grstab.lifting`), batched over the deviations
    of one speed."""
    monodromies, n_h = as_count(monodromies), as_count(n_h)
    seconds = monodromies * n_h * (SUBINTERVAL_S + FLOP_S * 12 * n**3)
    memory = monodromies * (4 * n * n * 8.0 + 200.0) + n_h * 4 * n * n * 8.0 + 1e6
    return Cost(seconds, memory, f"{monodromies:.3g} {label} x {n_h:.3g} sub-intervals")


def stepping_cost(steps: float, n: int) -> Cost:
    """``steps`` fixed RK4 steps of an ``n``-state model with the Jacobian and QR of each
    (:func:`grstab.lce.rotor_lce`): the trajectory, the accelerations, the stage times and the
    exponent history are kept for every step (about 1.1 kB per step measured for 12 states)."""
    steps = as_count(steps)
    return Cost(steps * (LCE_STEP_S + FLOP_S * 4 * n**3), steps * (400.0 + 60.0 * n) + 1e6,
                f"{steps:.3g} time steps")


def lifted_mu_cost(p: int, n_h: float, grid: float, n: int) -> Cost:
    """The mu bounds of a lifted model (:func:`grstab.margin.mu_margin`): ``p`` uncertain scalars
    repeated ``n_h`` times, an upper bound on ``grid`` angles, each a dense problem of size
    ``P = p n_h`` (time ~ P^3, a ``P x P`` matrix kept per angle)."""
    size, grid = p * as_count(n_h), as_count(grid)
    seconds = grid * MU_ANGLE_FLOP_FACTOR * FLOP_S * size**3 + switched_cost(1, n_h, n + 2 * p).seconds
    memory = grid * size**2 * 8.0 * 1.5 + as_count(n_h) * (n + 2 * p) ** 2 * 8.0 * 10 + 1e6
    return Cost(seconds, memory, f"a lifted model of {size:.3g} x {size:.3g} on {grid:.3g} angles")


# --- systems other than the rotor (grstab.systems) ------------------------------------------

_ROTOR_OPTIONS = ("preset", "rotor", "omega", "aging", "blades")


def add_system_arguments(parser: argparse.ArgumentParser) -> None:
    """``--system NAME|YAML`` and ``--param k=v,...`` (a built-in of :mod:`grstab.systems` or a
    YAML file of harmonic coefficient matrices, instead of the rotor)."""
    from ..systems import SYSTEMS

    group = parser.add_argument_group("a system other than the rotor (docs/systems.md)")
    group.add_argument("--system", metavar="NAME|YAML",
                       help=f"analyse this system instead of the rotor: {', '.join(SYSTEMS)}, or a YAML file of "
                            "harmonic coefficient matrices")
    group.add_argument("--param", action="append", default=[], metavar="K=V,..",
                       help="parameters of a built-in --system, e.g. a=1.2,q=0.4 (repeatable)")


def parse_params(values) -> dict[str, float]:
    """``--param`` strings (``a=1.2,q=0.4``, repeatable) -> ``{name: value}``; ``pi`` allowed."""
    params: dict[str, float] = {}
    for text in ([values] if isinstance(values, str) else values or []):
        for token in str(text).split(","):
            token = token.strip()
            if not token:
                continue
            if "=" not in token:
                raise CliError(f"--param: expected NAME=VALUE, got {token!r}")
            key, value = (part.strip() for part in token.split("=", 1))
            if key in params:
                raise CliError(f"--param: {key} given twice")
            params[key] = parse_float(value, f"--param {key}")
    return params


def system_from_args(args):
    """The system of ``--system``/``--param``, or None when no ``--system`` was given (the rotor)."""
    name = getattr(args, "system", None)
    params = parse_params(getattr(args, "param", None))
    if name is None:
        if params:
            raise CliError("--param: only meaningful with --system")
        return None
    given = [option for option in _ROTOR_OPTIONS if getattr(args, option, None)]
    if given:
        raise CliError(f"--{given[0]}: a rotor option; --system {name} describes the system instead")
    from ..systems import get_system

    return get_system(name, **params)


def system_rate(system, option: str = "--param") -> float:
    """:func:`fastest_rate` of a system's ``state_matrix`` (8 instants over its period), 1 / time unit."""
    with np.errstate(over="ignore", invalid="ignore"):
        a_stack = system.state_matrix(np.linspace(0.0, system.period, 8, endpoint=False))
    return fastest_rate(a_stack, option)


def system_payload(system) -> dict:
    """The keys every ``--system`` result starts with."""
    return {"system": system.name, "parameters": getattr(system, "parameters", None),
            "period": system.period, "time_unit": system.time_unit}
