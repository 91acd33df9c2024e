"""A scenario's controller and plant as FMI 2.0 co-simulation FMUs (``servoctc export
fmu``; see ``docs/fmu.md``).

:func:`export_fmu` writes the controller (or, ``plant=True``, the Baumgarte plant) of a
scenario as a self-contained FMU: the compiled backend's generated C and runtime, the
scenario's reference ``p(t)`` generated from its CasADi expressions, every parameter
compiled in, and a small FMI wrapper (package data, ``c/``), built against the FMI
headers of the installed ``fmpy`` (the optional extra ``servoctc[fmu]``).
"""

from .export import check_fmu_target, export_fmu, fmi_headers, model_identifier

__all__ = ["check_fmu_target", "export_fmu", "fmi_headers", "model_identifier"]
