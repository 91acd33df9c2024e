"""The base of every pydantic schema of a servoctc file (scenario, sweep, a solver's table).

One root class, so that the scenario layer recognises every schema (its error messages
strip pydantic's union tags by the names of :class:`StrictSpec`'s subclasses), wherever it
is declared: the step solvers declare the schemas of their scenario-file tables next to
themselves (:mod:`servoctc.solvers`), below the scenario layer.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["NonNegative", "Positive", "StrictSpec"]


class StrictSpec(BaseModel):
    """Base of every schema: unknown keys, wrong types and non-finite numbers are errors;
    validated specs are immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
