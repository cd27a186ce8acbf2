"""The message tables of PROTOCOL.md, generated from the pydantic models so the document
cannot drift from the wire: `python -m deploy.protocol_doc` rewrites the part between the
markers; a test fails when it is stale."""

from __future__ import annotations

import sys
import types
import typing
from pathlib import Path

from annotated_types import Ge, Gt, Le
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from protocol.messages import MESSAGE_TYPES
from protocol.results import ChainLink, FaultRecord, Groups, TrialResult

BEGIN, END = "<!-- messages:begin -->", "<!-- messages:end -->"
DOC = Path(__file__).resolve().parents[1] / "PROTOCOL.md"


def _type_name(tp) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Annotated:
        base, *meta = args
        bounds = [_bound(m) for m in meta if _bound(m)]
        return _type_name(base) + (" " + " ".join(bounds) if bounds else "")
    if origin is typing.Literal:
        return "one of " + ", ".join(f"`{a}`" for a in args)
    if origin in (typing.Union, types.UnionType):
        parts = [a for a in args if a is not type(None)]
        name = " or ".join(_type_name(a) for a in parts)
        return name + " or nil" if len(parts) < len(args) else name
    if origin is not None:
        inner = ", ".join(_type_name(a) for a in args)
        return f"{origin.__name__}[{inner}]"
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return getattr(tp, "TYPE", "") or tp.__name__
    return getattr(tp, "__name__", str(tp))


def _bound(meta) -> str:
    if hasattr(meta, "metadata"):  # a pydantic Field(...) inside Annotated
        return " ".join(b for b in (_bound(m) for m in meta.metadata) if b)
    if isinstance(meta, Ge):
        return f"≥ {meta.ge}"
    if isinstance(meta, Gt):
        return f"> {meta.gt}"
    if isinstance(meta, Le):
        return f"≤ {meta.le}"
    return ""


def _row(name: str, info) -> str:
    notes = []
    if info.default is not PydanticUndefined:
        notes.append(f"default `{info.default!r}`")
    notes += [b for b in (_bound(m) for m in info.metadata) if b]
    tp = _type_name(info.annotation)
    if "`" not in tp:
        tp = f"`{tp}`"
    return f"| `{name}` | {tp} | {' '.join(notes)} |"


def _table(title: str, cls: type[BaseModel]) -> list[str]:
    doc = " ".join((cls.__doc__ or "").split())
    out = [title, "", doc, ""] if doc else [title, ""]
    out += ["| field | type | notes |", "|---|---|---|"]
    out += [_row(name, info) for name, info in cls.model_fields.items()]
    return [*out, ""]


def tables() -> str:
    out = []
    for tag, cls in MESSAGE_TYPES.items():
        out += _table(f"### `{tag}` — {cls.__name__}", cls)
    out += ["### Shapes inside `end`", ""]
    for cls in (TrialResult, Groups, ChainLink, FaultRecord):
        out += _table(f"#### {cls.__name__}", cls)
    return "\n".join(out)


def render(text: str) -> str:
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n\n{tables()}\n{END}{tail}"


def main() -> int:
    DOC.write_text(render(DOC.read_text()))
    print(f"wrote {DOC}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
