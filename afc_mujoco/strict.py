"""The one strict configuration base of every scenario, study and controller table.

Unknown keys are refused (``extra="forbid"``), values are frozen after
validation, and ``inf``/``nan`` are refused where a number is expected, so a
typo in a file is an error naming the key rather than a silently ignored option.
Nothing is converted between kinds: a boolean or a string where a number is
expected (``duration = true``, ``sprung_mass = "290"``) and anything but a
boolean where one is expected are refused (an integer is a number).
"""

from __future__ import annotations

import typing

from pydantic import BaseModel, ConfigDict, model_validator

__all__ = ["Strict", "WrongKind"]


class Strict(BaseModel):
    """Base of every validated table (pydantic, ``extra="forbid"``, frozen, finite numbers)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _same_kind(cls, data):
        # A value of the wrong kind becomes a WrongKind, which the field's own
        # validation then refuses at its key (pydantic would convert the value).
        if not isinstance(data, dict):
            return data
        out = data
        for name, field in cls.model_fields.items():
            key = field.alias or name
            if key in data:
                new = _marked(field.annotation, data[key])
                if new is not data[key]:
                    out = dict(out) if out is data else out
                    out[key] = new
        return out


class WrongKind:
    """Stands for a value of the wrong kind; ``message`` says what was expected."""

    def __init__(self, message: str):
        self.message = message

    def __repr__(self) -> str:
        return self.message


def _kinds(annotation) -> set[str]:
    """What a type annotation accepts: "number", "bool", "str", "other" (anything else)."""
    if annotation is bool:
        return {"bool"}
    if annotation in (int, float):
        return {"number"}
    if annotation is str:
        return {"str"}
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return {"bool" if isinstance(a, bool) else "str" if isinstance(a, str) else "number"
                if isinstance(a, (int, float)) else "other" for a in typing.get_args(annotation)}
    if origin is typing.Union or type(annotation).__name__ == "UnionType":
        return set().union(*(_kinds(a) for a in typing.get_args(annotation) if a is not type(None)))
    if origin is typing.Annotated:
        return _kinds(typing.get_args(annotation)[0])
    return {"other"}


def _marked(annotation, value):
    """``value``, or a :class:`WrongKind` where it (or an item of it) is of the wrong kind."""
    origin = typing.get_origin(annotation)
    if origin is typing.Union or type(annotation).__name__ == "UnionType":
        members = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(members) == 1:
            annotation, origin = members[0], typing.get_origin(members[0])
    if origin in (dict, list, tuple) and isinstance(value, (dict, list, tuple)):
        args = typing.get_args(annotation)
        if origin is dict and len(args) == 2:
            item = args[1]
        elif origin is list and len(args) == 1:
            item = args[0]
        elif origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            item = args[0]
        else:
            return value
        if isinstance(value, dict):
            new = {k: _marked(item, v) for k, v in value.items()}
            return value if all(new[k] is value[k] for k in value) else new
        new = [_marked(item, v) for v in value]
        return value if all(a is b for a, b in zip(new, value)) else new
    kinds = _kinds(annotation)
    if "other" in kinds:
        return value
    if isinstance(value, bool):
        if "bool" not in kinds:
            return WrongKind(f"expected a number, got {str(value).lower()} (a boolean)")
    elif isinstance(value, str):
        if "str" not in kinds:
            hint = " (write it without quotes)" if "number" in kinds else ""
            return WrongKind(f"expected {'a number' if 'number' in kinds else 'true or false'}, got the string "
                             f"{value[:40]!r}{hint}")
    elif isinstance(value, (int, float)) and "number" not in kinds and "bool" in kinds:
        return WrongKind(f"expected true or false, got {value!r}")
    return value
