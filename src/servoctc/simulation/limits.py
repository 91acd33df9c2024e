"""Input limits: the run-time value object of ``simulate(..., limits=...)``.

A cable cannot push: its tension must stay at or above a minimum ``T_min`` (N),
and drives and thrusters have force limits. :class:`InputLimits` states the limits
(the cables are the model's unilateral inputs, :attr:`servoctc.Model.unilateral_inputs`);
they are checked against the controller's inputs

* during a run, one step at a time, with ``simulate(..., limits=...)`` (the hook
  calls :meth:`InputLimits.check` after every controller step; with
  ``on_violation="raise"`` the run stops with :class:`InputLimitError` naming the
  input, the time and the value);
* after a run or on any input history, with :meth:`InputLimits.violations` (a
  post-hoc pass over the ``u`` array, usable with any simulation backend);
* before running, on the ideal inverse-dynamics inputs along the planned trajectory
  (:func:`servoctc.analysis.feasibility.ideal_inputs`,
  :func:`servoctc.analysis.feasibility.feasibility`; ``servoctc check``).

Input rows follow the result convention: ``u`` of row ``i`` is held on
``[t_i, t_i + h]``; an interval of violating rows ``i..j`` is reported as
``[t_i, t_j + h]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from .._core import validate as v
from .._core.bounds import MAGNITUDES
from .._core.errors import ConfigError, SimulationError
from .metrics import intervals

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["InputLimitError", "InputLimits"]


class InputLimitError(SimulationError):
    """The controller's input left its limits and ``on_violation="raise"`` was asked.

    Attributes ``t`` (s), ``input`` (name), ``value`` and ``limit`` (N).
    """

    def __init__(self, message: str, *, t: float, input: str, value: float, limit: float):
        super().__init__(message, t=t)
        self.input, self.value, self.limit = input, value, limit


@dataclass(frozen=True, slots=True)
class InputLimits:
    """Limits on the inputs (N).

    Parameters
    ----------
    min_tension : float or None
        Lower bound of every cable's tension (the model's unilateral inputs; default 0:
        a cable may go slack but not push); ``None`` for no cable bound.
    max_abs : mapping of input name to float
        ``|u_k| <= max`` for the named inputs (e.g. ``{"F_T": 30, "F_L": 500}``).
    lower, upper : mapping of input name to float
        Further per-input bounds (a ``lower`` entry of a cable overrides ``min_tension``).
    on_violation : {"record", "raise"}
        ``"record"``: the run goes on and the violations are reported;
        ``"raise"``: :func:`~servoctc.simulate` stops at the first violating step.
    """

    min_tension: float | None = 0.0
    max_abs: Any = ()
    lower: Any = ()
    upper: Any = ()
    on_violation: Literal["record", "raise"] = "record"

    def __post_init__(self) -> None:
        o = "InputLimits"
        size = MAGNITUDES["input"]
        if self.min_tension is not None:
            tension = v.finite(o, "min_tension", self.min_tension, error=ConfigError)
            object.__setattr__(self, "min_tension", size.check(o, "min_tension", tension))
        for key in ("max_abs", "lower", "upper"):
            pairs = v.named_numbers(
                o, key, getattr(self, key), what="input name", error=ConfigError
            )
            for k, x in pairs:
                size.check(o, f"{key}[{k!r}]", x)
            object.__setattr__(self, key, pairs)
        for k, x in self.max_abs:
            if x < 0:
                raise ConfigError(f"{o}: max_abs[{k!r}]={x!r} is invalid; expected a number >= 0")
        v.choice(o, "on_violation", self.on_violation, ("record", "raise"), error=ConfigError)

    def bounds(self, model: Model) -> tuple[np.ndarray, np.ndarray]:
        """Per-input lower and upper bounds in the model's input order (``-inf``/``inf``
        where unbounded); a ConfigError names an unknown input."""
        names = tuple(model.input_names)
        lo, hi = np.full(len(names), -np.inf), np.full(len(names), np.inf)
        cables = set(model.unilateral_inputs)
        if self.min_tension is not None:
            for k, nm in enumerate(names):
                if nm in cables:
                    lo[k] = self.min_tension
        for key, pairs in (("max_abs", self.max_abs), ("lower", self.lower), ("upper", self.upper)):
            for nm, x in pairs:
                if nm not in names:
                    raise ConfigError(
                        f"InputLimits: {key} names input {nm!r}; the model's inputs are "
                        f"{list(names)}"
                    )
                k = names.index(nm)
                if key == "max_abs":
                    lo[k], hi[k] = max(lo[k], -x), min(hi[k], x)
                elif key == "lower":
                    lo[k] = x
                else:
                    hi[k] = x
        return lo, hi

    def check(self, t: float, u: Any, model: Model) -> list[tuple[str, float, float]]:
        """The violated limits at one step as ``(input, value, limit)``; with
        ``on_violation="raise"`` the first one raises :class:`InputLimitError`."""
        lo, hi = self.bounds(model)
        u = np.asarray(u, dtype=float)
        out = []
        for k, nm in enumerate(model.input_names):
            if u[k] < lo[k]:
                out.append((nm, float(u[k]), float(lo[k])))
            elif u[k] > hi[k]:
                out.append((nm, float(u[k]), float(hi[k])))
        if out and self.on_violation == "raise":
            nm, val, lim = out[0]
            side = "below its lower" if val < lim else "above its upper"
            hint = (
                "; a cable would have to push" if nm in model.unilateral_inputs and val < 0 else ""
            )
            raise InputLimitError(
                f"input {nm!r} = {val:.6g} N at t = {t:.6g} s is {side} limit {lim:.6g} N{hint}",
                t=float(t),
                input=nm,
                value=val,
                limit=lim,
            )
        return out

    def violations(self, t: Any, U: Any, model: Model, h: float | None = None) -> dict[str, Any]:
        """Post-hoc pass over an input history ``U`` (rows at times ``t``).

        Returns ``{input: {"steps": k, "rows": [i, ...], "values": [u_i, ...], "worst":
        value, "t_worst": s, "limit": ..., "intervals": [[a, b], ...]}}`` for the inputs
        that leave their bounds (one entry per violating step in ``rows``/``values``), and
        the per-step mask under ``"_mask"`` (rows x inputs, bool).
        """
        t, U = np.asarray(t, float), np.asarray(U, float)
        lo, hi = self.bounds(model)
        below, above = U < lo, U > hi
        mask = below | above
        out: dict[str, Any] = {}
        for k, nm in enumerate(model.input_names):
            if not mask[:, k].any():
                continue
            excess = np.where(
                below[:, k], lo[k] - U[:, k], np.where(above[:, k], U[:, k] - hi[k], 0)
            )
            j = int(np.argmax(excess))
            rows = np.flatnonzero(mask[:, k])
            out[nm] = {
                "steps": int(rows.size),
                "rows": rows.tolist(),
                "values": U[rows, k].tolist(),
                "worst": float(U[j, k]),
                "t_worst": float(t[j]),
                "limit": float(lo[k] if below[j, k] else hi[k]),
                "intervals": intervals(t, mask[:, k], h),
            }
        out["_mask"] = mask
        return out

    def record(self, t: Any, U: Any, model: Model, h: float | None = None) -> dict[str, Any]:
        """What a run records in ``result.info.input_limits``: the limits, the resolved
        bounds ``{input: [low, high]}`` (``None`` where unbounded; figures draw them) and
        the violations of the input history ``U``."""
        viol = self.violations(t, U, model, h)
        viol.pop("_mask")
        lo, hi = self.bounds(model)
        bounds = {
            nm: [None if np.isinf(a) else float(a), None if np.isinf(b) else float(b)]
            for nm, a, b in zip(model.input_names, lo, hi, strict=True)
            if np.isfinite(a) or np.isfinite(b)
        }
        return {"limits": self.to_dict(), "bounds": bounds, "violations": viol}

    def to_dict(self) -> dict[str, Any]:
        return {
            "min_tension": self.min_tension,
            "max_abs": dict(self.max_abs),
            "lower": dict(self.lower),
            "upper": dict(self.upper),
            "on_violation": self.on_violation,
        }
