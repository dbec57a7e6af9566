"""The doors of the parameter tables (:mod:`core.params`): command-line flags and HTTP
request models generated from the same declarations, so both take the same names and
defaults and refuse a bad value with the same message."""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from typing import Any, TypeVar

from pydantic import AliasChoices, BaseModel, ConfigDict, Field, create_model

from core.params import ParamTable, Spec

__all__ = ["add_options", "from_args", "request_model", "flag"]

T = TypeVar("T", bound=ParamTable)


def flag(name: str) -> str:
    """The command-line flag of a parameter: ``n_samples`` -> ``--n-samples``."""
    return "--" + name.replace("_", "-")


def _cli_type(spec: Spec) -> Any:
    # A parsed value stays text: the table reads it, so the message is the API's.
    return {"int": int, "float": float}.get(spec.kind, str)


def add_options(group: Any, table: type[ParamTable], *, skip: Iterable[str] = ()) -> None:
    """Add a flag per parameter of ``table`` offered on the command line to ``group`` (a
    parser or an argument group), and a hidden flag per older name."""
    skip = set(skip)
    for spec in table.specs():
        if "cli" not in spec.doors or spec.name in skip:
            continue
        help_text = spec.describe().replace("%", "%%")
        if spec.kind == "bool" and spec.default:  # on by default: the flag turns it off
            group.add_argument("--no-" + flag(spec.name)[2:], dest=spec.name,
                               action="store_false", help=help_text)
        elif spec.kind == "bool":
            group.add_argument(flag(spec.name), dest=spec.name, action="store_true",
                               help=help_text)
        else:
            kw: dict[str, Any] = {"dest": spec.name, "default": spec.default,
                                  "help": help_text}
            if spec.kind == "choice":
                # Checked by the table, not argparse, so the message is the API's.
                kw["metavar"] = "{" + ",".join(str(c) for c in spec.choices) + "}"
            else:
                kw["type"] = _cli_type(spec)
                kw["metavar"] = {"s": "SECONDS"}.get(spec.unit or "", None) or \
                {"int": "N", "float": "X"}.get(spec.kind) or \
                getattr(spec.parsed_type, "METAVAR", None)
            group.add_argument(flag(spec.name), **kw)
        for alias in spec.aliases:
            if spec.kind == "bool":
                action = group.add_argument(flag(alias), dest=spec.name, action="store_true",
                                            default=argparse.SUPPRESS, help=argparse.SUPPRESS)
            else:
                action = group.add_argument(flag(alias), dest=spec.name,
                                            type=_cli_type(spec), default=argparse.SUPPRESS,
                                            help=argparse.SUPPRESS)
            action.alias_of = flag(spec.name)  # an older spelling, kept for scripts


def from_args(table: type[T], args: argparse.Namespace) -> T:
    """The table from parsed arguments (every parameter of it the namespace holds)."""
    names = [s.name for s in table.specs() if hasattr(args, s.name)]
    out = table.from_options({n: getattr(args, n) for n in names})
    assert isinstance(out, table)
    return out


def _http_type(spec: Spec) -> Any:
    kind = spec.kind
    if kind == "names":
        base: Any = str | list[str]
    elif kind == "choice":  # checked by the table, so the message is the command line's
        base = str
    elif kind == "parsed":  # text or a number, read by the table's value type
        base = str | int | float
    else:
        base = {"bool": bool, "int": int, "float": float}.get(kind, str)
    return base | None


def request_model(table: type[ParamTable], name: str, doc: str,
                  **extra: Any) -> type[BaseModel]:
    """A pydantic request model of the parameters of ``table`` offered over HTTP: the same
    names (older ones accepted too), defaults and help as the command line. Unknown names
    are refused; values are checked by the table (:meth:`ParamTable.from_options`), so
    the message is the command line's. ``extra`` adds fields (pydantic's ``(type,
    default)`` or ``(type, Field(...))``)."""
    fields: dict[str, Any] = {}
    for spec in table.specs():
        if "http" not in spec.doors:
            continue
        default = list(spec.default) if isinstance(spec.default, tuple) else \
            str(spec.default) if spec.kind == "parsed" else spec.default
        extra_schema: dict[str, Any] = {}
        if spec.unit:
            extra_schema["unit"] = spec.unit
        if spec.kind == "choice":
            extra_schema["enum"] = list(spec.choices)
        fields[spec.name] = (_http_type(spec), Field(
            default=default, description=spec.describe(),
            validation_alias=AliasChoices(spec.name, *spec.aliases) if spec.aliases
            else None, json_schema_extra=extra_schema or None))
    fields.update(extra)
    model: type[BaseModel] = create_model(
        name, __config__=ConfigDict(extra="forbid", populate_by_name=True), __doc__=doc,
        **fields)
    return model
