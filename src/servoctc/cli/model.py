"""``servoctc model show``: a model file's coordinates, matrices, counts and structure."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ._app import app, parse_assignments

if TYPE_CHECKING:
    import numpy as np

    from ..model.file import ModelFile
    from ..model.model import Model
    from ..model.structure import StructuralCheck

model_app = typer.Typer(
    help="Inspect model files (TOML) and the built-in models.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
app.add_typer(model_app, name="model")


def _overrides(items: list[str]) -> dict[str, float] | None:
    return parse_assignments(items, "--set", "NAME", "m_load=8", value="NUMBER") or None


#: ``--set NAME=VALUE``: a [parameters] entry of the model file overridden
ParameterOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="NAME=VALUE",
        help="Override a [parameters] entry of the file (repeatable).",
    ),
]


def _read(source: str, parameters: dict[str, float] | None = None):
    from ..model.file import read_model_file
    from ..model.library import builtin_models, read_builtin

    # a bare name is a built-in model even when a folder or file of that name is in the
    # working folder; a path (with a separator or a suffix) is a path
    bare = "/" not in source and os.sep not in source and not Path(source).suffix
    if source in builtin_models() and bare:
        return read_builtin(source, parameters)
    if Path(source).is_dir():
        raise typer.BadParameter(
            f"{source!r} is a folder; expected a model file (.toml) or a built-in model "
            f"({', '.join(builtin_models())})",
            param_hint="'MODEL'",
        )
    if not Path(source).exists():
        raise typer.BadParameter(
            f"{source!r} is neither a model file nor a built-in model "
            f"({', '.join(builtin_models())})",
            param_hint="'MODEL'",
        )
    return read_model_file(source, parameters)


def _matrix(a: np.ndarray, rows, cols) -> str:
    w = max([len(str(c)) for c in cols] + [10])
    rw = max([len(str(r)) for r in rows] + [1])
    head = " " * rw + "  " + "  ".join(f"{c:>{w}}" for c in cols)
    body = [
        f"{r!s:>{rw}}  " + "  ".join(f"{x + 0.0:>{w}.6g}" for x in row)
        for r, row in zip(rows, a, strict=True)
    ]
    return "\n".join([head, *body])


def _as_json(mf: ModelFile, q: np.ndarray, chk: StructuralCheck) -> dict[str, Any]:
    """What ``show --json`` prints."""
    md = mf.model
    return {
        "source": mf.source,
        "model": md.describe(),
        "parameters": dict(mf.parameters),
        "reference_pose": dict(zip(md.coordinates, q.tolist(), strict=True)),
        "M": md.M.tolist(),
        "Q_g": md.Q_g.tolist(),
        "phi": dict(zip(md.constraint_names, md.phi(q).tolist(), strict=True)),
        "Phi_q": md.Phi_q(q).tolist(),
        "H": md.H(q).tolist(),
        "g": dict(zip(md.output_names, md.g(q).tolist(), strict=True)),
        "structural_check": chk.to_dict(),
    }


def _model_lines(mf: ModelFile, q: np.ndarray) -> list[str]:
    """Name, source, coordinates, parameters, reference pose, M and Q_g."""
    md = mf.model
    coords = list(md.coordinates)
    return [
        f"model {md.name!r} from {mf.source}",
        *([f"  {mf.description}"] if mf.description else []),
        "",
        "coordinates (m): " + ", ".join(coords),
        "parameters: " + (", ".join(f"{k} = {v:g}" for k, v in mf.parameters.items()) or "none"),
        "reference pose: " + ", ".join(f"{c} = {x:g}" for c, x in zip(coords, q, strict=True)),
        "",
        "mass matrix M (constant):",
        _matrix(md.M, coords, coords),
        "",
        "gravity force Q_g: "
        + ", ".join(f"{c}: {x:.6g}" for c, x in zip(coords, md.Q_g, strict=True)),
        "",
    ]


def _constraint_lines(md: Model, q: np.ndarray) -> list[str]:
    """The geometric constraints and their residuals at the pose."""
    lines = ["geometric constraints phi(q) = 0:"]
    if not md.constraints:
        return [*lines, "  none"]
    for c in md.constraints:
        d = c.describe()
        detail = ", ".join(f"{k}={v}" for k, v in d.items() if k not in ("type", "name"))
        lines.append(f"  {c.name}: {d['type']}({detail})")
    phi = md.phi(q)
    lines.append(
        "  at the pose: "
        + ", ".join(f"{n} = {x:.3g}" for n, x in zip(md.constraint_names, phi, strict=True))
    )
    return lines


def _outputs_text(md: Model, q: np.ndarray) -> str:
    """``name = g(q)`` per output; a velocity-level output's value at rest and its angle."""
    levels = md.output_levels
    rest = md.servo(q, 0.0 * q) if any(levels) else md.g(q)
    return ", ".join(
        f"{o.name} = {r:.6g} at rest (a rate, J(q) qdot; its angle {x:.6g})"
        if lv
        else f"{o.name} = {x:.6g}"
        for o, x, r, lv in zip(md.outputs, md.g(q), rest, levels, strict=True)
    )


def _servo_lines(md: Model, q: np.ndarray, chk: StructuralCheck) -> list[str]:
    """Inputs, H(q), the servo-constraint outputs, the counts and the structural check."""
    coords = list(md.coordinates)
    return [
        "",
        "inputs u: " + ", ".join(f"{a.name} ({a.describe()['type']})" for a in md.actuators),
        "H(q) at the reference pose:",
        _matrix(md.H(q), coords, md.input_names),
        "",
        "servo-constraint outputs g(q): " + _outputs_text(md, q),
        "",
        f"counts: {chk.n} coordinates, {chk.m} geometric constraints "
        f"({chk.constraint_rank} independent at the pose), DoF = {chk.dof}, "
        f"{chk.l} inputs, {chk.servo_constraints} servo-constraints, degree of underactuation "
        f"{chk.underactuation}",
        "",
        "structural check at the reference pose:",
        "  A = [[g_q M^-1 H, -g_q M^-1 Phi_q^T], [Phi_q M^-1 H, -Phi_q M^-1 Phi_q^T]]",
        _matrix(
            chk.matrix,
            [*md.output_names, *md.constraint_names],
            [*md.input_names, *(f"lambda[{c}]" for c in md.constraint_names)],
        ),
        "  singular values: " + ", ".join(f"{s:.3g}" for s in chk.singular_values),
        "  " + chk.message,
        "  " + chk.index_message,
    ]


@model_app.command("show")
def show(
    model: Annotated[
        str, typer.Argument(metavar="MODEL", help="A model file (.toml) or a built-in model name.")
    ],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of text.")] = False,
    set_: ParameterOption = None,
) -> None:
    """Coordinates, M, constraints, H(q) at the reference pose, counts and the structural
    check of the servo-constraint method."""
    mf = _read(model, _overrides(set_ or []))
    md = mf.model
    q = mf.reference_pose
    if q is None:
        raise typer.BadParameter(
            f"{mf.source}: the file has no [reference_pose]; add one (a value per coordinate) "
            "to see H(q) and the structural check",
            param_hint="'MODEL'",
        )
    chk = md.structural_check(q)
    if as_json:
        typer.echo(json.dumps(_as_json(mf, q, chk), indent=2))
        return
    lines = [*_model_lines(mf, q), *_constraint_lines(md, q), *_servo_lines(md, q, chk)]
    typer.echo("\n".join(lines))


@model_app.command("export")
def export(
    model: Annotated[
        str, typer.Argument(metavar="MODEL", help="A model file (.toml) or a built-in model name.")
    ],
    mjcf: Annotated[
        Path,
        typer.Option("--mjcf", metavar="OUT.xml", help="Write the model as MuJoCo MJCF here."),
    ],
    set_: ParameterOption = None,
) -> None:
    """Write the model as MJCF for MuJoCo (point masses and planar bodies with slide and
    hinge joints, spatial bodies with free joints or on the hinge and ball joints of their
    revolute and ball joint elements, drives and joint torques as joint motors, cables as
    spatial tendons, thrusters as site motors, gravity; the file's reference pose as the
    keyframe "reference_pose"). An element MuJoCo cannot represent exactly is refused,
    naming it."""
    from ..plants import write_mjcf

    if mjcf.exists() and mjcf.is_dir():
        raise typer.BadParameter(
            f"{str(mjcf)!r} is a folder; expected a file", param_hint="'--mjcf'"
        )
    mf = _read(model, _overrides(set_ or []))
    try:
        path = write_mjcf(mf.model, mjcf, pose=mf.reference_pose)
    except OSError as exc:  # a full disk or a device: the message names the file
        if exc.filename is not None:
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), str(mjcf)) from None
    typer.echo(f"wrote {path} (MJCF of model {mf.model.name!r})")


@model_app.command("import")
def import_(
    robot: Annotated[
        Path,
        typer.Argument(metavar="ROBOT.xml", help="A MuJoCo model file (MJCF, or URDF)."),
    ],
    out: Annotated[
        Path,
        typer.Option("--out", metavar="MODEL.toml", help="Write the servoctc model file here."),
    ],
) -> None:
    """Read a MuJoCo model with MuJoCo itself and write it as a servoctc model file in
    natural coordinates (planar trees: hinges about y, slides along x or z): a point per
    body, sites as points, inertia, gravity, joint damping/stiffness/armature, motors as
    inputs of MuJoCo's ctrl. What it cannot represent exactly is refused by name; limited
    joints are warned about. The file has no outputs: add [outputs.NAME] for the task, and
    run MuJoCo on the original file with [plant] kind = "mujoco", mjcf = "ROBOT.xml"."""
    from ..plants import from_mjcf

    if out.exists() and out.is_dir():
        raise typer.BadParameter(f"{str(out)!r} is a folder; expected a file", param_hint="'--out'")
    imp = from_mjcf(robot)
    for w in imp.warnings:
        typer.echo(f"warning: {w}", err=True)
    path = imp.write(out)
    md = imp.model
    typer.echo(
        f"wrote {path} (model {md.name!r} from {robot.name}: {md.n} coordinates, {md.m} "
        f"constraints, {md.dof} degrees of freedom, inputs {', '.join(md.input_names) or 'none'}"
        "); add its task as [outputs.NAME]"
    )
