"""The one strict configuration base of every scenario, study and controller table.

Unknown keys are refused (``extra="forbid"``), values are frozen after
validation, and ``inf``/``nan`` are refused where a number is expected, so a
typo in a file is an error naming the key rather than a silently ignored option.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

__all__ = ["Strict"]


class Strict(BaseModel):
    """Base of every validated table (pydantic, ``extra="forbid"``, frozen, finite numbers)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
