"""Benchmark of the closed-loop step on the paper scenario: servoctc's backends against
the numerics of the paper and the tools a user would pick instead.

A benchmark, never a test: ``servoctc bench`` or ``make bench``; ``servoctc bench --model
acroboter_spatial`` times the spatial ACROBOTER's 8-s task the same way and adds the paper
scenario's compiled figures and compile times from the same run (``"planar"``).

Every method runs the whole 6-s paper scenario in closed loop (controller to ``||F||_inf <=
1e-10`` plus one RK4 plant step per control step) ``repeats`` times, interleaved so that
machine noise hits all methods alike. ``step_us`` is the median over all steps and repeats
of the wall time of one closed-loop step; for ``compiled_batch`` (the whole run in one C
call) it is the run's time divided by its steps, median over repeats. Each method's
trajectory is compared with the compiled one (``max_dq_m``) so that no method is timed on a
different problem.

Methods:

``paper_fd``
    Newton with a forward-difference Jacobian and ``numpy.linalg.solve``, as in the paper;
    the residual of eq. (8) is the CasADi function called with numpy arguments (what a
    straightforward Python implementation does).
``fsolve``
    ``scipy.optimize.fsolve`` (MINPACK hybrj, given the exact Jacobian: with its own
    finite differences, hybrd stalls at residuals near 1e-2 on this badly scaled system)
    on the same residual, ``xtol=1e-13``.
``casadi_rootfinder``
    ``casadi.rootfinder("newton")`` with the exact Jacobian, called once per step.
``vm``
    servoctc, CasADi virtual machine, exact Jacobian, buffered calls.
``compiled_api``
    servoctc, compiled backend, one ``ControlLoop.step`` and one ``BaumgartePlant.step``
    per control step through the Python API.
``compiled_batch``
    servoctc, compiled backend, the whole closed loop in one call of the C runtime.

The bounded step solver (:class:`~servoctc.solvers.Bounded`, issue 13) on the model's
bounded scenario (:data:`BOUNDED_SCENARIOS`: ``paper_bounded``, the paper's task with
cables that cannot push, for the planar model; ``spatial_fast_bounded`` for the spatial
one), its trajectories compared with that scenario's compiled batch run:

``bounded_vm``, ``bounded_compiled_api``, ``bounded_compiled_batch``
    as ``vm``, ``compiled_api``, ``compiled_batch`` above, every step;
``bounded_active``
    the ``bounded_compiled_api`` steps on which a bound is active (an input at a bound
    to 1e-9 relative), where the inner QP works;
``bounded_all_hard``
    ``Bounded()`` (every servo-constraint hard, no bound: Newton's problem) on the
    model's own scenario through the compiled API, against ``compiled_api``'s
    trajectory: the price of the bounded solver where it reduces to Newton.

The arithmetic floor counts the flops of one step (CasADi instructions of F and dF/dz per
Newton iteration, LU ``2/3 n^3`` and the solves, four KKT evaluations and solves of the
plant) and divides by the machine's dense-LU throughput measured with LAPACK
(``scipy.linalg.lu_factor`` on a 400 x 400 matrix): a lower bound no implementation of
this algorithm beats on this machine.

The package: :mod:`.run` (:func:`run_benchmark`, the compile times, the compiled
figures), :mod:`.methods` (the other tools' numerics, timed from Python) and
:mod:`.machine` (the machine and the arithmetic floor).
"""

from .machine import machine
from .run import BENCH_MODELS, BOUNDED_METHODS, METHODS, run_benchmark

__all__ = ["BENCH_MODELS", "BOUNDED_METHODS", "METHODS", "machine", "run_benchmark"]
