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

BUILTIN_MAPS: tuple[str, ...] = ("office",)


def builtin_text(name: str) -> str:
    """The world-file text of a built-in map."""
    if name not in BUILTIN_MAPS:
        raise WorldFileError(f"unknown map {name!r}: built-in maps are {', '.join(BUILTIN_MAPS)}")
    return (resources.files("world_sim") / "maps" / f"{name}.yaml").read_text(encoding="utf-8")


@cache
def _builtin(name: str) -> WorldMap:
    # WorldMap is immutable (read-only arrays), so every caller can share one parsed copy.
    return parse_world(builtin_text(name), source=f"world_sim/maps/{name}.yaml")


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
