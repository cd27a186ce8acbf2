"""One entry point for every map a run can name: a built-in, a world file or a map_server map.

The built-ins are world files shipped as package data in `world_sim/maps/` (a data directory
without `__init__.py`, so this module, not it, is `world_sim.maps`).
"""

from __future__ import annotations

import dataclasses
import os
from functools import cache
from importlib import resources
from pathlib import Path

import yaml

from world_sim.mapserver import load_map_server
from world_sim.worldfile import WorldFileError, check_world, parse_world, read_text
from world_sim.worldmap import WorldMap

# k x k offices side by side (a building's wings): the maps of a scaling study
TILED: dict[str, int] = {"office-2x2": 2, "office-4x4": 4}
# the team a tiled office is drawn for: Alg. 1's chain on its prior map (13 robots on 2 x 2, 27 on
# 4 x 4 at 30 m) and two or three more, as the office's own 7 is its 6 and one more
TILED_AGENTS: dict[str, int] = {"office-2x2": 15, "office-4x4": 30}
SUITE: tuple[str, ...] = ("office", "wing", "warehouse", "tunnels", "rooms", "office-2x2")  # topologies
BUILTIN_MAPS: tuple[str, ...] = tuple(dict.fromkeys((*SUITE, *TILED)))
TILE = 100.0  # m: the office's side
# openings (x, y, w, h) through the double wall between two offices side by side, where a
# corridor meets it: the south and north corridors across, the west and east ones up
_EAST_OPENINGS = ((TILE - 1, 21.0, 2.0, 4.0), (TILE - 1, 71.0, 2.0, 4.0))
_NORTH_OPENINGS = ((21.0, TILE - 1, 4.0, 2.0), (76.0, TILE - 1, 4.0, 2.0))


def builtin_text(name: str) -> str:
    """The world-file text of a built-in map."""
    if name not in BUILTIN_MAPS:
        raise WorldFileError(f"unknown map {name!r}: built-in maps are {', '.join(BUILTIN_MAPS)}")
    if name in TILED:
        return tiled_office_text(TILED[name])
    return (resources.files("world_sim") / "maps" / f"{name}.yaml").read_text(encoding="utf-8")


def tiled_office_text(k: int) -> str:
    """World-file text of k x k offices: every wall and door of the office repeated, the
    corridors of neighbouring offices joined by open doorways through their walls (so they
    can close too), the base in the first office and the goal in the last."""
    office = yaml.safe_load(builtin_text("office"))
    walls, doors = [], []
    for i in range(k):
        for j in range(k):
            dx, dy = i * TILE, j * TILE
            walls += [[x + dx, y + dy, w, h] for x, y, w, h in office["walls"]]
            for d in office["doors"]:
                x, y, w, h = d["rect"]
                doors.append(
                    {"name": f"{d['name']}_{i}{j}", "rect": [x + dx, y + dy, w, h], "open": d["open"]}
                )
            joins = [("e", o) for o in _EAST_OPENINGS if i + 1 < k] + [
                ("n", o) for o in _NORTH_OPENINGS if j + 1 < k
            ]
            for n, (side, (x, y, w, h)) in enumerate(joins):
                doors.append({"name": f"join_{side}{n}_{i}{j}", "rect": [x + dx, y + dy, w, h], "open": True})
    far = (k - 1) * TILE
    spec = {
        "name": f"office-{k}x{k}",
        "size": [k * TILE, k * TILE],
        "resolution": office["resolution"],
        "origin": [0, 0],
        "base": office["base"],
        "goal": [office["goal"][0] + far, office["goal"][1] + far],
        "agents": TILED_AGENTS[f"office-{k}x{k}"],
        "walls": walls,
        "doors": doors,
    }
    return (
        f"# relink generated map: {k} x {k} copies of the office floor, corridors joined, for a team "
        f"of {spec['agents']}.\n" + yaml.safe_dump(spec, default_flow_style=None, sort_keys=False)
    )


@cache
def _builtin(name: str) -> WorldMap:
    # WorldMap is immutable (read-only arrays), so every caller can share one parsed copy.
    return parse_world(builtin_text(name), source=f"world_sim/maps/{name}.yaml")


def description(name_or_path: str | os.PathLike) -> str:
    """What a map is: the first paragraph of its file's header comment, on one line ("" for
    a file without one)."""
    text = os.fspath(name_or_path)
    lines = []
    for line in (builtin_text(text) if text in BUILTIN_MAPS else read_text(Path(text))).splitlines():
        text = line.removeprefix("#").strip()
        if not line.startswith("#") or not text:
            break
        lines.append(text)
    first = " ".join(lines)
    for tag in ("relink built-in map:", "relink generated map:"):
        first = first.removeprefix(tag).strip()
    return first


def _is_map_server(path: Path) -> bool:
    """A map_server YAML names its image; a file that does not parse is left to the world-file loader."""
    try:
        data = yaml.safe_load(read_text(path))
    except yaml.YAMLError:
        return False
    return isinstance(data, dict) and "image" in data


def _with_points(world: WorldMap, base, goal, source: str) -> WorldMap:
    if base is None and goal is None:
        return world
    moved = dataclasses.replace(
        world,
        base=world.base if base is None else tuple(base),
        goal=world.goal if goal is None else tuple(goal),
    )
    return check_world(moved, source)


def load_map(
    name_or_path: str | os.PathLike,
    base: tuple[float, float] | None = None,
    goal: tuple[float, float] | None = None,
) -> WorldMap:
    """A built-in name, a map_server YAML (it has an `image:` key) or a world file.

    `base` and `goal`, when given, replace the map's own (map_server maps need them unless their
    YAML has `base:`/`goal:`); they must be in free space.
    """
    text = os.fspath(name_or_path)
    if text in BUILTIN_MAPS:
        return _with_points(_builtin(text), base, goal, f"map {text}")
    path = Path(text)
    if not path.is_file():
        if path.suffix or os.sep in text or "/" in text:
            raise WorldFileError(f"{text}: no such map file")
        raise WorldFileError(
            f"unknown map {text!r}: not a built-in map ({', '.join(BUILTIN_MAPS)}) and not a file"
        )
    if _is_map_server(path):
        return load_map_server(path, base, goal)
    return _with_points(parse_world(read_text(path), source=text), base, goal, text)
