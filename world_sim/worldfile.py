"""World files: a map as YAML, in metres.

```yaml
name: office
size: [100, 100]        # width, height; whole cells
resolution: 0.5
origin: [0, 0]          # optional: where the map's lower-left corner is
base: [5, 5]
goal: [80, 80]
agents: 7               # optional: the team the map is drawn for (a run's default --agents)
walls:                  # rectangles x, y, w, h
  - [0, 0, 100, 1]
doors:                  # a door is carved out of the walls it lies on, then fills that gap when closed
  - {name: d1, rect: [20, 10, 2, 1], open: true}
```

A door's long axis is the longer side of its cells (a tie counts as along x); its width is that side,
at least 4 cells. The door is *on a wall* when, with the doors carved out of the walls,
(a) the cells just beyond both ends of its long axis, across its whole thickness, are wall (so a
closed door seals the gap), and (b) the cells just beyond both long sides, along its whole span, are
free and inside the map (so the door goes through the whole wall and an open door is a passage).
A door thicker than its wall fails (a); a door thinner than its wall, or lying along one, fails (b).
Fire doors across a corridor are on a wall: the corridor's side walls are their ends.

Every problem raises `WorldFileError`, whose message is one line: file, line when known, the place
(a field path such as `doors[3] (d4).rect`) and the problem, so a user can fix the file from it alone.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, StrictStr, ValidationError

from protocol.grid import OccupancyGrid
from world_sim.worldmap import Door, WorldMap

MIN_DOOR_CELLS = 4
_TOL = 1e-6  # metres: how far a rectangle may poke out of the map through rounding


class WorldFileError(ValueError):
    """A world or map file that cannot be used; str() is one line: where, then what."""


# ---------------------------------------------------------------------------------------------- YAML


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _place(loc: tuple, data: Any) -> str:
    """Field path as a user reads it: `doors[3] (d4).rect[2]`."""
    out = ""
    node = data
    for i, part in enumerate(loc):
        if isinstance(part, int):
            out += f"[{part}]"
            node = node[part] if isinstance(node, list) and 0 <= part < len(node) else None
            if loc[:i] == ("doors",) and isinstance(node, dict) and isinstance(node.get("name"), str):
                out += f" ({node['name']})"
        else:
            out += f".{part}" if out else str(part)
            node = node.get(part) if isinstance(node, dict) else None
    return out


def _node_at(root: yaml.Node | None, loc: tuple) -> yaml.Node | None:
    """The deepest YAML node on the path `loc` (for its line number)."""
    node = root
    for part in loc:
        if isinstance(node, yaml.MappingNode):
            match = [v for k, v in node.value if isinstance(k, yaml.ScalarNode) and k.value == part]
            if not match:
                break
            node = match[-1]
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and 0 <= part < len(node.value):
            node = node.value[part]
        else:
            break
    return node


def _check_duplicate_keys(node: yaml.Node | None, source: str, loc: tuple = ()) -> None:
    """PyYAML keeps the last of two equal keys silently; a world file with both is a mistake."""
    if isinstance(node, yaml.MappingNode):
        seen = set()
        for k, v in node.value:
            key = k.value if isinstance(k, yaml.ScalarNode) else None
            if key is not None and key in seen:
                place = _place((*loc, key), None)
                raise WorldFileError(f"{source}:{k.start_mark.line + 1}: {place}: duplicate key")
            seen.add(key)
            _check_duplicate_keys(v, source, (*loc, key))
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            _check_duplicate_keys(v, source, (*loc, i))


@dataclass(frozen=True)
class YamlDoc:
    """A parsed YAML mapping that remembers where each value came from, to name it in errors."""

    source: str
    data: dict
    node: yaml.Node

    def error(self, loc: tuple, problem: str) -> WorldFileError:
        node = _node_at(self.node, loc)
        line = f":{node.start_mark.line + 1}" if node is not None and node is not self.node else ""
        place = _place(loc, self.data)
        where = f"{self.source}{line}: {place}: " if place else f"{self.source}{line}: "
        return WorldFileError(where + _one_line(problem))

    def validate(self, model: type[BaseModel]) -> BaseModel:
        """Validate against a pydantic model; the first error becomes a one-line WorldFileError."""
        try:
            return model.model_validate(self.data)
        except ValidationError as exc:
            errors = _merge_short_tuples(exc.errors())
            first = errors[0]
            problem = _pydantic_problem(first, model)
            if len(errors) > 1:
                problem += f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})"
            raise self.error(tuple(first["loc"]), problem) from None


def _merge_short_tuples(errors: list[dict]) -> list[dict]:
    """Pydantic reports a short fixed-length list as one `missing` per absent item; make it one error."""
    first = errors[0]
    loc = tuple(first["loc"])
    if first["type"] != "missing" or not loc or not isinstance(loc[-1], int):
        return errors
    parent = loc[:-1]
    same = [e for e in errors if e["type"] == "missing" and tuple(e["loc"][:-1]) == parent]
    short = {
        "type": "too_short",
        "loc": parent,
        "ctx": {"min_length": loc[-1] + len(same), "actual_length": loc[-1]},
    }
    return [short, *(e for e in errors if e not in same)]


def read_yaml(text: str, source: str) -> YamlDoc:
    """Parse YAML text whose top level must be a mapping; syntax errors name their line."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark is not None else ""
        what = exc.problem or exc.context or "invalid YAML"
        raise WorldFileError(f"{source}{line}: YAML syntax error: {_one_line(what)}") from None
    except yaml.YAMLError as exc:
        raise WorldFileError(f"{source}: YAML syntax error: {_one_line(exc)}") from None
    finally:
        loader.dispose()
    if node is None or data is None:
        raise WorldFileError(f"{source}: file is empty")
    if not isinstance(data, dict):
        kind = {list: "a list", str: "a string"}.get(type(data), type(data).__name__)
        raise WorldFileError(f"{source}:1: top level must be a mapping of keys, got {kind}")
    _check_duplicate_keys(node, source)
    return YamlDoc(source, data, node)


def read_text(path: str | os.PathLike) -> str:
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise WorldFileError(f"{os.fspath(path)}: cannot read file: {_one_line(exc)}") from None


_TYPE_WORDS = {
    "float_type": "a number",
    "finite_number": "a finite number",
    "int_type": "an integer",
    "bool_type": "true or false",
    "string_type": "a string",
    "list_type": "a list",
    "tuple_type": "a list",
    "model_type": "a mapping",
    "dict_type": "a mapping",
}


def _allowed_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """Keys the mapping at `loc` accepts, walking nested models and lists of them."""
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        ann = model.model_fields[part].annotation
        inner = getattr(ann, "__args__", None) or (ann,)
        models = [a for a in inner if isinstance(a, type) and issubclass(a, BaseModel)]
        if not models:
            return []
        model = models[0]
    return list(model.model_fields)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _pydantic_problem(err: dict, model: type[BaseModel]) -> str:
    kind = err["type"]
    if kind == "missing":
        return "missing key"
    if kind == "extra_forbidden":
        return f"unknown key (allowed: {', '.join(_allowed_keys(model, tuple(err['loc'])))})"
    if kind in _TYPE_WORDS:
        return f"expected {_TYPE_WORDS[kind]}, got {_short(err['input'])}"
    if kind in ("too_short", "too_long"):
        ctx = err.get("ctx", {})
        n = ctx.get("min_length", ctx.get("max_length"))
        return f"expected {n} values, got {ctx.get('actual_length')}"
    if kind == "literal_error":
        return f"expected {err['ctx']['expected']}, got {_short(err['input'])}"
    msg = err["msg"]
    return f"{msg[:1].lower()}{msg[1:]}, got {_short(err['input'])}"


# ------------------------------------------------------------------------------------ the file schema

Num = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Pos = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
Rect = tuple[Num, Num, Pos, Pos]
Point = tuple[Num, Num]


class StrictModel(BaseModel):
    """Unknown keys are errors: a misspelt key must not be silently ignored."""

    model_config = ConfigDict(extra="forbid")


class DoorSpec(StrictModel):
    name: Annotated[StrictStr, Field(min_length=1)]
    rect: Rect
    open: StrictBool


class WorldSpec(StrictModel):
    name: Annotated[StrictStr, Field(min_length=1)]
    size: tuple[Pos, Pos]
    resolution: Pos
    origin: Point = (0.0, 0.0)
    base: Point
    goal: Point
    agents: Annotated[StrictInt, Field(ge=1, le=500)] | None = None
    walls: list[Rect] = []
    doors: list[DoorSpec] = []


# --------------------------------------------------------------------------------------------- checks


def _fmt(v: float) -> str:
    return f"{v:g}"


def _fmt_rect(rect) -> str:
    return "[" + ", ".join(map(_fmt, rect)) + "]"


def _outside(rect: tuple[float, ...], origin: tuple[float, float], size: tuple[float, float]) -> bool:
    x, y, w, h = rect
    x0, y0 = origin
    return x < x0 - _TOL or y < y0 - _TOL or x + w > x0 + size[0] + _TOL or y + h > y0 + size[1] + _TOL


def _spec_problems(spec: WorldSpec) -> list[tuple[tuple, str]]:
    """What is wrong with the file's numbers before anything is drawn."""
    out: list[tuple[tuple, str]] = []
    for axis, extent in enumerate(spec.size):
        cells = extent / spec.resolution
        if abs(cells - round(cells)) > 1e-6 or round(cells) < 1:
            what = ("width", "height")[axis]
            problem = f"{what} {_fmt(extent)} m is not a whole number of {_fmt(spec.resolution)} m cells"
            out.append((("size", axis), problem))
    (x0, y0), (w, h) = spec.origin, spec.size
    bounds = f"map [{_fmt(x0)}, {_fmt(x0 + w)}] x [{_fmt(y0)}, {_fmt(y0 + h)}]"
    for i, rect in enumerate(spec.walls):
        if _outside(rect, spec.origin, spec.size):
            out.append((("walls", i), f"wall {_fmt_rect(rect)} is outside the {bounds}"))
    seen: dict[str, int] = {}
    for i, door in enumerate(spec.doors):
        if _outside(door.rect, spec.origin, spec.size):
            out.append((("doors", i), f"door {_fmt_rect(door.rect)} is outside the {bounds}"))
        if door.name in seen:
            out.append((("doors", i), f"duplicate door name (also doors[{seen[door.name]}])"))
        seen.setdefault(door.name, i)
    return out


def _door_problem(walls: OccupancyGrid, rows: np.ndarray, cols: np.ndarray) -> str | None:
    """Width and on-a-wall rule of the module docstring, on the cells of one door."""
    occ = walls.occupied
    if np.ptp(cols) < np.ptp(rows):  # the door runs along y: look at it transposed
        occ, rows, cols = occ.T, cols, rows
    r0, r1, c0, c1 = rows.min(), rows.max(), cols.min(), cols.max()
    span = c1 - c0 + 1
    if span < MIN_DOOR_CELLS:
        return (
            f"door is {span} cells ({_fmt(span * walls.resolution)} m) wide; "
            f"doors need at least {MIN_DOOR_CELLS} cells"
        )
    padded = np.pad(occ, 1, constant_values=True)  # outside the map counts as wall; indices shift by 1
    ends = padded[r0 + 1 : r1 + 2, [c0, c1 + 2]]
    sides = padded[[r0, r1 + 2], c0 + 1 : c1 + 2]
    if not ends.all():
        return (
            "door is not on a wall: the cells just beyond its ends are not all wall "
            "(in free space, or thicker than the wall?)"
        )
    if sides.any():
        return "door is not on a wall: it must go through the wall, but there is wall beyond its sides"
    return None


def _point_problem(world: WorldMap, which: str, closed: np.ndarray) -> str | None:
    x, y = getattr(world, which)
    row, col = world.walls.cell_of(x, y)
    at = f"{which} ({_fmt(x)}, {_fmt(y)})"
    if not world.walls.in_bounds(row, col):
        return f"{at} is outside the map"
    if world.walls.occupied[row, col]:
        return f"{at} is inside a wall"
    if closed[row, col] >= 0:
        return f"{at} is inside closed door {world.doors[closed[row, col]].name}"
    return None


def world_problems(world: WorldMap) -> list[tuple[tuple, str]]:
    """(place, problem) for every door and point that breaks the rules of the module docstring."""
    out: list[tuple[tuple, str]] = []
    owner = np.full(world.walls.shape, -1, dtype=np.int64)
    for i, door in enumerate(world.doors):  # overlaps first: they break the other rules in odd ways
        rows, cols = world.door_cells(door.name)
        hit = owner[rows, cols]
        if (hit >= 0).any():
            j = int(hit[hit >= 0][0])
            out.append((("doors", i), f"door overlaps doors[{j}] ({world.doors[j].name})"))
        owner[rows, cols] = np.where(hit >= 0, hit, i)
    for i, door in enumerate(world.doors):
        rows, cols = world.door_cells(door.name)
        problem = _door_problem(world.walls, rows, cols) if rows.size else "door is outside the map"
        if problem:
            out.append((("doors", i), problem))
    closed = np.full(world.walls.shape, -1, dtype=np.int64)
    for i, door in enumerate(world.doors):
        if not door.open:
            closed[world.door_cells(door.name)] = i
    for which in ("base", "goal"):
        problem = _point_problem(world, which, closed)
        if problem:
            out.append(((which,), problem))
    return out


def _build(spec: WorldSpec) -> WorldMap:
    shape = (round(spec.size[1] / spec.resolution), round(spec.size[0] / spec.resolution))
    empty = OccupancyGrid(np.zeros(shape, dtype=bool), spec.resolution, spec.origin)
    occ = np.zeros(shape, dtype=bool)
    for rect in spec.walls:
        occ[empty.rect_cells(*rect)] = True
    for door in spec.doors:
        occ[empty.rect_cells(*door.rect)] = False  # the gap the door fills
    doors = tuple(Door(d.name, d.rect, d.open) for d in spec.doors)
    return WorldMap(spec.name, empty.with_occupied(occ), doors, spec.base, spec.goal, spec.agents)


# ----------------------------------------------------------------------------------------- public API


def parse_world(text: str, source: str = "<string>") -> WorldMap:
    """A WorldMap from world-file text; `source` names the file in error messages."""
    doc = read_yaml(text, source)
    spec = doc.validate(WorldSpec)
    for loc, problem in _spec_problems(spec):
        raise doc.error(loc, problem)
    world = _build(spec)
    for loc, problem in world_problems(world):
        raise doc.error(loc, problem)
    return world


def load_world(path: str | os.PathLike) -> WorldMap:
    return parse_world(read_text(path), source=os.fspath(path))


def check_world(world: WorldMap, source: str = "<world>") -> WorldMap:
    """Raise the first rule a WorldMap built in code breaks (as a file would); return it unchanged."""
    for loc, problem in world_problems(world):
        place = _place(loc, None)
        if loc[0] == "doors":
            place += f" ({world.doors[loc[1]].name})"
        raise WorldFileError(f"{source}: {place}: {problem}")
    return world


def _num(v: float, digits: int | None = None) -> float | int:
    """Integral values as ints (`100`, not `100.0`); `digits` drops float noise from computed metres."""
    v = float(v) if digits is None else round(float(v), digits)
    return int(v) if v.is_integer() else v


def wall_rects(grid: OccupancyGrid) -> list[tuple[float, float, float, float]]:
    """Cover the occupied cells with rectangles (row runs merged downwards), in metres."""
    occ = grid.occupied
    ny, nx = occ.shape
    open_runs: dict[tuple[int, int], int] = {}
    cells: list[tuple[int, int, int, int]] = []  # r0, r1, c0, c1 inclusive
    for r in range(ny + 1):
        runs: set[tuple[int, int]] = set()
        if r < ny:
            edges = np.flatnonzero(np.diff(np.r_[0, occ[r].astype(np.int8), 0]))
            runs = {(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)}
        for run in [k for k in open_runs if k not in runs]:
            cells.append((open_runs.pop(run), r - 1, *run))
        for run in runs - open_runs.keys():
            open_runs[run] = r
    return [grid.cells_rect(*cell) for cell in sorted(cells)]


class _FlowList(list):
    """A list YAML writes inline: `[x, y, w, h]`."""


class _Dumper(yaml.SafeDumper):
    """SafeDumper that also writes `_FlowList` (a subclass, so the global SafeDumper stays untouched)."""


_Dumper.add_representer(
    _FlowList, lambda dumper, v: dumper.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True)
)


def _flow(values, digits: int | None = None) -> _FlowList:
    return _FlowList(_num(v, digits) for v in values)


def door_lines(doors) -> list[str]:
    """Doors as the lines of a world file's (or a sidecar's) `doors:` list, one flow mapping each."""
    out = []
    for d in doors:
        name = yaml.safe_dump(d.name, width=1000).removesuffix("\n").removesuffix("\n...")
        rect = ", ".join(str(_num(v, digits=10)) for v in d.rect)
        out.append(f"  - {{name: {name}, rect: [{rect}], open: {str(d.open).lower()}}}")
    return out


def dump_world(world: WorldMap) -> str:
    """World-file text for `world`; parse_world of it gives an equal WorldMap.

    The walls are written as rectangles recovered from the grid, not the original ones.
    """
    g = world.walls
    data = {
        "name": world.name,
        "size": _flow((g.width, g.height), digits=10),
        "resolution": _num(g.resolution),
        "origin": _flow(g.origin),
        "base": _flow(world.base),
        "goal": _flow(world.goal),
        **({} if world.agents is None else {"agents": world.agents}),
        "walls": [_flow(r, digits=10) for r in wall_rects(g)],
        "doors": [{"name": d.name, "rect": _flow(d.rect), "open": d.open} for d in world.doors],
    }
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False, width=200)
