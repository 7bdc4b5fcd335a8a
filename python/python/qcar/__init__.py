"""qcar: ensembles of nonlinear quarter-car models, from Python.

Each study takes the same arguments as its command (``qcar sweep --help`` lists them),
with the same names (``f_min``, ``nf``, ``phi0``, ``ics``), the same defaults and the
same checks, plus ``backend=``, ``precision=`` and ``threads=``. It returns a
:class:`Result`: a dict of numpy columns, which ``pandas.DataFrame(r)`` and
``polars.DataFrame(r)`` take as it is, with each column's unit in ``r.units`` and the
study's other tables (jumps, attractors, summary) as results of their own.

>>> import qcar
>>> r = qcar.sweep(qcar.Vehicle(), f=(0.3, 30, 200), phi0=[0.05])
>>> r.columns[:3]
['f_hz', 'phi0_m', 'direction']
"""

from __future__ import annotations

import os
import warnings
from typing import Any, Callable, Iterable, Optional, Union

import numpy as np

from . import _qcar
from ._qcar import EngineError, Error, StudyError

__all__ = [
    "Vehicle",
    "Result",
    "sweep",
    "map",
    "basin",
    "road",
    "folds",
    "modes",
    "ensemble",
    "simulate",
    "orbit",
    "strobe",
    "continuation",
    "Error",
    "EngineError",
    "StudyError",
    "ModelWarning",
]


class ModelWarning(UserWarning):
    """A result from where the model itself is in doubt: the smooth tyre pulling the wheel
    onto the road where a real one would lift off (``qcar.Vehicle(contact="unilateral")``
    lets it)."""

#: Flags of the commands that name files or the command line's own behaviour: a study
#: here returns its result instead of writing it, and the vehicle is a :class:`Vehicle`.
_NOT_HERE = {
    "out": "the result is returned, not written",
    "strobe_out": "the points are the result's .strobe",
    "plot": "the result is returned; plot it with matplotlib",
    "no_plot": "nothing is plotted here",
    "jumps_out": "the jumps are the result's .jumps",
    "resume": "a run here keeps no checkpoints",
    "checkpoint_every": "a run here keeps no checkpoints",
    "folds": "it only draws fold curves on the command's figures",
    "config": "pass qcar.Vehicle.from_toml(path)",
    "param": "pass qcar.Vehicle(name=value)",
    "contact": "pass qcar.Vehicle(contact=...)",
    "quiet": "nothing is printed here",
    "heartbeat": "use progress=",
    "strict": "diverged members are in the result's columns",
}

Progress = Union[bool, Callable[[str, int, int], Any], None]


def _text(value: Any) -> str:
    """A value as the command line reads it: floats in full (repr round-trips), ints,
    strings (``"5cm"``, ``"80km/h"``) as they are."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool):
        raise TypeError("a flag's value, not a bool")
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _flags(command: str, kwargs: dict) -> list:
    """The command line of ``kwargs``: ``nf=200`` is ``--nf 200``, ``phi0=[0.05, 0.1]``
    is ``--phi0 0.05,0.1``, ``no_newton=True`` is ``--no-newton``, ``class_="C"`` is
    ``--class C``; ``f=(lo, hi, n)`` is
    ``--f-min lo --f-max hi --nf n`` for a sweep or a map."""
    if command in ("sweep", "map") and isinstance(kwargs.get("f"), (tuple, list, np.ndarray)):
        f = kwargs.pop("f")
        if len(f) != 3:
            raise TypeError(f"qcar.{command}(f=...) takes (f_min, f_max, nf), not {f!r}")
        f = [v.item() if isinstance(v, np.generic) else v for v in f]
        if isinstance(f[2], float) and f[2].is_integer():
            f[2] = int(f[2])  # a count that came in a float array
        for key, value in zip(("f_min", "f_max", "nf"), f):
            if key in kwargs:
                raise TypeError(f"qcar.{command}() got f= and {key}=")
            kwargs[key] = value
    out = []
    for key, value in kwargs.items():
        if isinstance(value, np.generic):
            value = value.item()
        # A trailing _ stands for a Python keyword: class_="C" is --class C.
        name = key.rstrip("_")
        if name in _NOT_HERE:
            raise TypeError(f"qcar.{command}() takes no {key}=: {_NOT_HERE[name]}")
        flag = "--" + name.replace("_", "-")
        if value is None or value is False:
            continue
        if value is True:
            out.append(flag)
        elif isinstance(value, (list, tuple, np.ndarray)) and any(
            isinstance(v, (list, tuple, np.ndarray)) for v in value
        ):
            # A list of states (strobe's y0=[[x1, v1, x2, v2], ...]): the flag repeated.
            for v in value:
                out += [flag, ",".join(_text(x) for x in v)]
        elif isinstance(value, (list, tuple, np.ndarray)):
            out += [flag, ",".join(_text(v) for v in value)]
        else:
            out += [flag, _text(value)]
    return out


class Vehicle:
    """A quarter car: the paper's case study unless parameters say otherwise (SI units:
    ``m_body`` kg, ``k_s`` N/m, ``e_s`` N/m^3, ``b_s`` N s/m, ...), with ``contact``
    ``"smooth"`` (the paper's tyre) or ``"unilateral"`` (the wheel lifts off). Checked
    as the command line checks ``--param``: a bad value raises ``ValueError``."""

    def __init__(self, *, contact: Optional[str] = None, **params: float):
        self._flags = self._flags_of(params, contact)
        self.params = _qcar.vehicle(self._flags)

    @staticmethod
    def _flags_of(params: dict, contact: Optional[str]) -> list:
        flags = []
        for name, value in params.items():
            flags += ["--param", f"{name}={_text(value)}"]
        if contact is not None:
            flags += ["--contact", contact]
        return flags

    @classmethod
    def from_toml(
        cls, path: Union[str, os.PathLike], *, contact: Optional[str] = None, **params: float
    ) -> "Vehicle":
        """The vehicle of a configuration file's ``[vehicle]`` table (as ``--config``),
        with ``params`` overriding it (as ``--param``)."""
        v = cls.__new__(cls)
        v._flags = ["--config", os.fspath(path)] + cls._flags_of(params, contact)
        v.params = _qcar.vehicle(v._flags)
        return v

    def __getattr__(self, name: str) -> Any:
        params = self.__dict__.get("params", {})
        if name in params:
            return params[name]
        raise AttributeError(name)

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"qcar.Vehicle({inner})"


class Result(dict):
    """One result table: column name -> numpy array (float64, int64, bool, or str for
    labels; NaN where the CSV leaves a cell empty). ``units`` maps each column to its unit
    (``"Hz"``, ``"m"``, ``""`` for counts and labels); the study's other tables are
    attributes (``r.jumps``, ``r.attractors``, ``r.summary``), and the command's notes on
    it in ``r.notes`` (its warnings are also raised as :class:`ModelWarning`)."""

    def __init__(self, name: str, columns: Iterable, backend: str, seconds: float):
        super().__init__()
        self.name = name
        self.units = {}
        #: The engine, in words.
        self.backend = backend
        #: The run's own time in Rust, s (flags to tables, without this package's part).
        self.seconds = seconds
        #: The command's warnings and notes on the result (main table only).
        self.notes = []
        for column, unit, dtype, values in columns:
            # The native module's bytes, read in place (native byte order; labels as
            # fixed-width UCS-4, "U<width>").
            self[column] = np.frombuffer(values, dtype=np.dtype(dtype))
            self.units[column] = unit

    @property
    def columns(self) -> list:
        """The column names, in the CSV's order."""
        return list(self.keys())

    @property
    def rows(self) -> int:
        """Rows (0 without columns)."""
        return len(next(iter(self.values()))) if self else 0

    def __repr__(self) -> str:
        names = ", ".join(self.columns[:6]) + (", ..." if len(self) > 6 else "")
        return f"<qcar.Result {self.name}: {self.rows} rows x {len(self)} columns ({names})>"


def _tqdm_progress():
    """A progress callback drawing one tqdm bar per phase, and its closer; ``None``
    where tqdm is not installed."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        warnings.warn("progress=True needs tqdm (pip install tqdm): running without a bar")
        return None, lambda: None
    state = {"bar": None, "phase": None}

    def update(phase: str, done: int, total: int) -> None:
        if state["bar"] is None or phase != state["phase"]:
            if state["bar"] is not None:
                state["bar"].close()
            state["bar"] = tqdm(total=total or None, desc=phase or "run")
            state["phase"] = phase
        bar = state["bar"]
        bar.total = total or None
        bar.n = done
        bar.refresh()

    def close() -> None:
        if state["bar"] is not None:
            state["bar"].close()

    return update, close


def _run(command: str, vehicle: Optional[Vehicle], progress: Progress, kwargs: dict) -> Result:
    if vehicle is not None and not isinstance(vehicle, Vehicle):
        raise TypeError(f"qcar.{command}(vehicle): a qcar.Vehicle, not {type(vehicle).__name__}")
    flags = (vehicle._flags if vehicle is not None else []) + _flags(command, dict(kwargs))
    close = lambda: None  # noqa: E731
    if progress is True:
        progress, close = _tqdm_progress()
    elif progress is False:
        progress = None
    try:
        backend, seconds, tables, notes = _qcar.run(command, flags, progress)
    finally:
        close()
    first = Result(tables[0][0], tables[0][1], backend, seconds)
    for name, columns in tables[1:]:
        setattr(first, name, Result(name, columns, backend, seconds))
    # The command's notes on the result; its warnings also as Python warnings.
    first.notes = [
        n.replace("--contact unilateral", 'qcar.Vehicle(contact="unilateral")') for n in notes
    ]
    for note in first.notes:
        if note.startswith("warning: "):
            warnings.warn(note[len("warning: ") :], ModelWarning, stacklevel=3)
    return first


def sweep(vehicle: Optional[Vehicle] = None, *, progress: Progress = None, **flags) -> Result:
    """Transmission functions: continuation sweeps up and down in frequency at each
    amplitude ``phi0`` (m), with jumps and hysteresis (``qcar sweep``). One row per steady
    state; ``.jumps`` has one row per jump. ``f=(f_min, f_max, nf)`` sets the frequencies;
    with ``explain=True``, ``.branch`` and ``.events`` are the continued branches the jumps
    leave and land on."""
    return _run("sweep", vehicle, progress, flags)


def map(vehicle: Optional[Vehicle] = None, *, progress: Progress = None, **flags) -> Result:  # noqa: A001
    """A frequency x amplitude (or parameter) map of coexisting attractors (``qcar map``).
    One row per cell; ``.attractors`` has one row per (cell, attractor)."""
    return _run("map", vehicle, progress, flags)


def basin(vehicle: Optional[Vehicle] = None, *, progress: Progress = None, **flags) -> Result:
    """The basins of attraction in a plane of initial states at one forcing
    (``qcar basin``). One row per pixel; ``.attractors`` has one row per attractor."""
    return _run("basin", vehicle, progress, flags)


def road(vehicle: Optional[Vehicle] = None, *, progress: Progress = None, **flags) -> Result:
    """Ride comfort and road holding on ISO 8608 roads, an obstacle or a measured profile
    (``qcar road``). One row per member (realisation x speed); ``.summary`` has one row
    per speed."""
    return _run("road", vehicle, progress, flags)


def folds(vehicle: Optional[Vehicle] = None, *, progress: Progress = None, **flags) -> Result:
    """The fold curves of the period-1 response in the (f, phi0) plane, traced from the
    folds of the branch at the largest amplitude, and their cusps, where hysteresis begins
    (``qcar folds``). One row per curve point; ``.cusps`` has one row per cusp."""
    return _run("folds", vehicle, progress, flags)


def modes(vehicle: Optional[Vehicle] = None) -> Result:
    """The modes of the linearised model: undamped and damped natural frequencies (Hz)
    and damping ratios, slowest first (``qcar modes --csv``)."""
    return _run("modes", vehicle, None, {})


def strobe(vehicle: Optional[Vehicle] = None, *, progress: Progress = None, **flags) -> Result:
    """Stroboscopic maps of one or a few members (``qcar strobe``): every point
    ``y(kT)`` from ``skip`` on, one row per member and point; ``y0=[[x1, v1, x2, v2], ...]``
    starts several members."""
    return _run("strobe", vehicle, progress, flags)


def simulate(vehicle: Optional[Vehicle] = None, *, progress: Progress = None, **flags) -> Result:
    """One vehicle integrated for ``periods`` forcing periods from ``y0`` (``qcar
    simulate``), by RK4 or ``method="dop853"``: one row per ``every``-th step with the
    ground input, travel, tyre force and body acceleration; ``.strobe`` has the
    stroboscopic points ``y(kT)`` and ``.summary`` the status, the stroboscopic period and
    the transient. The trajectory is kept in memory: raise ``every`` for long runs."""
    return _run("simulate", vehicle, progress, flags)


def orbit(vehicle: Optional[Vehicle] = None, **flags) -> Result:
    """A periodic orbit by Newton's method on the stroboscopic map, and its Floquet
    multipliers (``qcar orbit --out``): one row with the fixed point, the amplitudes,
    ``stable``, ``mu1_re`` ... ``mu4_im``, ``det_monodromy`` and the Newton residual."""
    return _run("orbit", vehicle, None, flags)


def continuation(
    vehicle: Optional[Vehicle] = None, *, progress: Progress = None, **flags
) -> Result:
    """Pseudo-arclength continuation of a periodic orbit in f (at each ``phi0``) or in
    phi0 (at ``f``), with its stability and bifurcations (``qcar continue``): one row per
    branch point; ``.events`` has the folds, period doublings, Neimark-Sacker and branch
    points, and with ``from_attractors=[...]`` ``.attractors`` the attractors found."""
    return _run("continue", vehicle, progress, flags)


def ensemble(vehicle: Optional[Vehicle] = None, *, progress: Progress = None, **flags) -> Result:
    """A frequency-spread ensemble integrated for ``periods`` forcing periods, ``record``
    of them recorded (``qcar ensemble``): one row per member with its extremes, final
    state and, with ``floquet=True`` or ``lyapunov=True``, its multipliers or exponent;
    ``.strobe`` has the stroboscopic points each member kept."""
    return _run("ensemble", vehicle, progress, flags)
