"""Feasibility of a planned motion before it is run: the ideal inverse-dynamics inputs
along the planned trajectory against :class:`~servoctc.simulation.limits.InputLimits`
(``servoctc check``).

Input rows follow the result convention: ``u`` of row ``i`` is held on
``[t_i, t_i + h]``; an interval of violating rows ``i..j`` is reported as
``[t_i, t_j + h]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.fastcall import mapped
from ..simulation.limits import InputLimits
from ..simulation.metrics import bound_activity
from ..simulation.simulate import steps

if TYPE_CHECKING:
    from ..scenario.scenario import Scenario

__all__ = ["feasibility", "ideal_inputs"]


def ideal_inputs(scenario: Scenario) -> dict[str, np.ndarray]:
    """Ideal inverse-dynamics inputs along the planned trajectory.

    The scenario's controller is run with the measured state equal to its own desired
    state at every step (``q_i = q^d_i, qdot_i = y^d_i``, from the desired start
    ``qd0``), so the PD terms see only the one-step lag of Backward Euler. Returns
    ``{"t", "u", "qd", "yd"}`` with the rows of a result (``u`` of row ``i`` held on
    ``[t_i, t_i + h]``).
    """
    ctrl = scenario.controller()
    N = steps(scenario.t_final, scenario.h)
    loop = ctrl.loop(scenario.reference, scenario.qd0, scenario.yd0)
    md = scenario.model
    U = np.empty((N + 1, md.l))
    Qd, Yd = np.empty((N + 1, md.n)), np.empty((N + 1, md.n))
    for i in range(N + 1):
        Qd[i], Yd[i] = loop.desired.qd, loop.desired.yd
        U[i] = loop.step(loop.desired.qd, loop.desired.yd).u
    return {"t": np.arange(N + 1) * scenario.h, "u": U, "qd": Qd, "yd": Yd}


def feasibility(scenario: Scenario, limits: InputLimits | None = None) -> dict[str, Any]:
    """Check the planned trajectory: ideal inputs (:func:`ideal_inputs`) against
    ``limits`` (default: cables must not push). Returns a JSON-ready report with
    ``feasible``, per-input ``min``/``max``, ``min_cable_tension`` (the model's
    unilateral inputs) and the violations; for a scenario of the bounded step solver also
    ``bounded``, where along the plan its bounds are active and its soft
    servo-constraints released (:func:`~servoctc.simulation.metrics.bound_activity`).

    Raises :class:`~servoctc.ConvergenceError` when a step of the plan has no solution (a
    bounded solver whose bounds cannot hold with its hard servo-constraints)."""
    limits = InputLimits() if limits is None else limits
    md = scenario.model
    ideal = ideal_inputs(scenario)
    t, U = ideal["t"], ideal["u"]
    viol = limits.violations(t, U, md, scenario.h)
    viol.pop("_mask")
    cables = md.unilateral_inputs
    extra = {}
    if scenario.solver.reports_active_set:
        spec = scenario.solver.report_spec()
        idx = [md.output_names.index(nm) for nm in spec["soft"]]
        soft = (mapped(md.functions["g"], ideal["qd"]) - scenario.reference(t))[:, idx]
        _, extra["bounded"] = bound_activity(t, U, soft, spec, md.input_names, scenario.h)
    return {
        "scenario": scenario.name,
        "feasible": not viol,
        "limits": limits.to_dict(),
        "min_input": {nm: float(U[:, k].min()) for k, nm in enumerate(md.input_names)},
        "max_input": {nm: float(U[:, k].max()) for k, nm in enumerate(md.input_names)},
        "min_cable_tension": {
            nm: float(U[:, k].min()) for k, nm in enumerate(md.input_names) if nm in cables
        },
        "violations": viol,
        **extra,
    }
