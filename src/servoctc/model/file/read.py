"""Reading a model file (TOML) or a dict of the same layout: validate, then build."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..._core import tomlsafe as _toml
from ..._core.errors import ModelError
from ..model import Model
from .build import Builder, ModelFile
from .messages import pydantic_message
from .schema import file_schema

__all__ = ["load_model", "model_file_from_dict", "model_from_dict", "read_model_file"]


def read_model_file(path: str | Path, parameters: Mapping[str, float] | None = None) -> ModelFile:
    """Read, validate and build a TOML model file.

    Parameters
    ----------
    path : str or Path
        The ``.toml`` file.
    parameters : mapping, optional
        Overrides of the file's ``[parameters]`` (each key must be declared there).

    Raises
    ------
    ModelError
        For a missing or unreadable file, invalid TOML, or any invalid entry; the
        message names the file, the key path, the value and what was expected.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelError(f"model file {str(p)!r} does not exist") from None
    except IsADirectoryError:
        raise ModelError(f"model file {str(p)!r} is a folder; expected a TOML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"model file {str(p)!r} cannot be read: {exc}") from None
    try:
        data = _toml.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"model file {str(p)!r} is not valid TOML: {exc}") from None
    return model_file_from_dict(data, parameters, source=str(p))


def load_model(path: str | Path, parameters: Mapping[str, float] | None = None) -> Model:
    """The :class:`~servoctc.Model` of a TOML model file (see :func:`read_model_file`)."""
    return read_model_file(path, parameters).model


def model_from_dict(
    data: Mapping[str, Any], parameters: Mapping[str, float] | None = None
) -> Model:
    """The :class:`~servoctc.Model` of a model description already parsed into a dict
    (the same layout as the TOML file)."""
    return model_file_from_dict(data, parameters).model


def model_file_from_dict(
    data: Mapping[str, Any],
    parameters: Mapping[str, float] | None = None,
    *,
    source: str = "<dict>",
) -> ModelFile:
    """Validate a model description (the TOML layout as a dict) and build it."""
    if not isinstance(data, Mapping):
        raise ModelError(f"{source}: expected a table of model sections, got {type(data).__name__}")
    schema = file_schema()
    try:
        spec = schema.model.model_validate(dict(data))
    except ValidationError as exc:
        raise ModelError(f"{source}: {pydantic_message(exc, schema)}") from None
    return Builder(spec, schema, source, parameters).build()
