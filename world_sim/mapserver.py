"""Maps in the ROS map_server format: a YAML file naming an image (PGM P5/P2, or PNG).

```yaml
image: floor.pgm           # relative to this file
resolution: 0.05
origin: [-10.0, -10.0, 0.0]   # x, y, yaw of the lower-left pixel; yaw must be 0
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary              # optional: trinary (default), scale or raw
```

relink's own keys, all optional, may follow in the same file or stand in a sidecar file beside it,
`floor.relink.yaml`, so that the map_server file stays as ROS tools wrote it (a key may not be in
both):

```yaml
name: floor                # default the map file's stem
base: [1.0, 2.0]           # map_server maps have no base or goal; or --base / --goal
goal: [8.0, 5.0]
doors:                     # declared doors, as in a world file (a fire door across a corridor)
  - {name: fire-1, rect: [12.0, 3.0, 0.2, 2.0], open: true}
closed: [doorway-3]        # found doorways that start closed (the image shows them open)
doorways: {max_width: 2.0} # the rules of world_sim.doorways; `doorways: false` finds none
```

As in ROS, a pixel's occupancy probability is `1 - shade` (`shade` if negate), shade = value / max
(colour channels averaged); in raw mode it is value / 100 with values above 100 unknown. A cell is
free only when its probability is below free_thresh: occupied (> occupied_thresh) and unknown cells
are both obstacles, since a robot must not plan through space nobody has seen. Image row 0 is the
top of the map, so rows are flipped to make grid row = y.

Doorways are found in the image (`world_sim.doorways`), named doorway-1, doorway-2, ... south to
north, west to east, and open at the start unless `closed:` names them; a declared door replaces
the doorways it overlaps. `relink maps FLOOR.yaml --doors` prints them in the sidecar's form.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import Field, StrictBool, StrictStr, model_validator

from protocol.grid import OccupancyGrid
from world_sim.doorways import DoorwayRules, find_doorways
from world_sim.worldfile import (
    DoorSpec,
    Num,
    Point,
    Pos,
    StrictModel,
    WorldFileError,
    YamlDoc,
    read_text,
    read_yaml,
    world_problems,
)
from world_sim.worldmap import Door, WorldMap

Unit = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1)]


class DoorwaySpec(StrictModel):
    find: StrictBool = True
    min_width: Pos = DoorwayRules.min_width
    max_width: Pos = DoorwayRules.max_width
    max_depth: Pos = DoorwayRules.max_depth
    reach: Pos = DoorwayRules.reach

    @model_validator(mode="before")
    @classmethod
    def _false_finds_none(cls, data):
        return {"find": False} if data is False else data


class RelinkKeys(StrictModel):
    """What relink adds to a map_server map: in its YAML or in the sidecar beside it."""

    name: Annotated[StrictStr, Field(min_length=1)] | None = None
    base: Point | None = None
    goal: Point | None = None
    doors: list[DoorSpec] = []
    closed: list[StrictStr] = []
    doorways: DoorwaySpec = DoorwaySpec()


class MapServerSpec(RelinkKeys):
    image: Annotated[StrictStr, Field(min_length=1)]
    resolution: Pos
    origin: tuple[Num, Num, Num]
    negate: Literal[0, 1]  # true and false pass too (they equal 1 and 0)
    occupied_thresh: Unit
    free_thresh: Unit
    mode: Literal["trinary", "scale", "raw"] = "trinary"


FOUND = "doorway-"  # the names of doorways found in the image


# ----------------------------------------------------------------------------------------------- PGM


def _pgm_header(data: bytes, source: str) -> tuple[bytes, list[int], int]:
    """Magic, [width, height, maxval] and the offset of the pixel data; comments skipped."""
    tokens: list[bytes] = []
    i = 0
    while len(tokens) < 4:
        while i < len(data) and data[i : i + 1].isspace():
            i += 1
        if data[i : i + 1] == b"#":
            while i < len(data) and data[i : i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        start = i
        while i < len(data) and not data[i : i + 1].isspace() and data[i : i + 1] != b"#":
            i += 1
        if start == i:
            raise WorldFileError(f"{source}: truncated PGM header")
        tokens.append(data[start:i])
    magic = tokens[0]
    if magic not in (b"P5", b"P2"):
        raise WorldFileError(f"{source}: not a PGM image (magic {magic[:2]!r}; P5 and P2 are supported)")
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise WorldFileError(f"{source}: bad PGM header {b' '.join(tokens)!r}") from None
    if width < 1 or height < 1 or not 0 < maxval < 65536:
        raise WorldFileError(f"{source}: bad PGM size {width}x{height} or maxval {maxval}")
    return magic, [width, height, maxval], i + 1  # one whitespace byte ends the header


def decode_pgm(data: bytes, source: str = "<pgm>") -> tuple[np.ndarray, int]:
    """Pixel values (row 0 = top, as in the file) and maxval of a P5 or P2 image."""
    magic, (width, height, maxval), start = _pgm_header(data, source)
    n = width * height
    if magic == b"P5":
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        raw = data[start : start + n * dtype.itemsize]
        if len(raw) < n * dtype.itemsize:
            raise WorldFileError(
                f"{source}: PGM data is truncated ({len(raw)} of {n * dtype.itemsize} bytes)"
            )
        pixels = np.frombuffer(raw, dtype=dtype).astype(np.uint16)
    else:
        text = b"\n".join(line.split(b"#")[0] for line in data[start - 1 :].splitlines())
        try:
            pixels = np.array([int(t) for t in text.split()[:n]], dtype=np.int64)
        except ValueError:
            raise WorldFileError(f"{source}: PGM data is not a list of numbers") from None
        if pixels.size < n:
            raise WorldFileError(f"{source}: PGM data is truncated ({pixels.size} of {n} values)")
        if pixels.max(initial=0) > maxval:
            raise WorldFileError(f"{source}: PGM value above maxval {maxval}")
        pixels = pixels.astype(np.uint16)
    return pixels.reshape(height, width), maxval


def read_pgm(path: str | os.PathLike) -> tuple[np.ndarray, int]:
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise WorldFileError(f"{os.fspath(path)}: cannot read image: {exc.strerror}") from None
    return decode_pgm(data, os.fspath(path))


def write_pgm(path: str | os.PathLike, image: np.ndarray, maxval: int = 255, binary: bool = True) -> None:
    """Write a grey image (row 0 = top) as PGM: P5 (binary) or P2 (plain text)."""
    image = np.asarray(image)
    if image.ndim != 2 or image.size == 0:
        raise ValueError("a PGM image must be a non-empty 2-D array")
    if not 0 < maxval < 65536 or image.min() < 0 or image.max() > maxval:
        raise ValueError(f"PGM values must lie in [0, {maxval}] with 0 < maxval < 65536")
    height, width = image.shape
    if binary:
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        body = image.astype(dtype).tobytes()
        data = f"P5\n{width} {height}\n{maxval}\n".encode() + body
    else:
        rows = "\n".join(" ".join(str(int(v)) for v in row) for row in image)
        data = f"P2\n{width} {height}\n{maxval}\n{rows}\n".encode()
    Path(path).write_bytes(data)


# ------------------------------------------------------------------------------------------ the map


def _read_image(path: Path, source: str) -> tuple[np.ndarray, float]:
    """Pixel values as floats (row 0 = top) and the value that means white."""
    if path.suffix.lower() in (".pgm", ".pnm"):
        pixels, maxval = read_pgm(path)
        return pixels.astype(float), float(maxval)
    try:
        import matplotlib.image as mpimg

        raw = np.asarray(mpimg.imread(path))
    except (OSError, ValueError, SyntaxError) as exc:
        raise WorldFileError(
            f"{source}: image: cannot read {os.fspath(path)}: {' '.join(str(exc).split())}"
        ) from None
    # matplotlib gives PNGs as floats in [0, 1], other formats as integers
    maxval = float(np.iinfo(raw.dtype).max) if np.issubdtype(raw.dtype, np.integer) else 1.0
    img = raw.astype(float)
    if img.ndim == 3:
        img = img[..., :3].mean(axis=2)  # colour: average the channels (alpha ignored), as ROS does
    return img, maxval


def occupancy(pixels: np.ndarray, maxval: float, negate: bool, free_thresh: float, mode: str) -> np.ndarray:
    """Occupied cells (row 0 = top, like the image) by the map_server rules of the module docstring.

    Occupied (p > occupied_thresh) and unknown cells are both obstacles, so only free_thresh decides.
    """
    if mode == "raw":
        value = np.rint(pixels * (255.0 / maxval))
        return ~((value <= 100) & (value / 100.0 < free_thresh))
    shade = pixels / maxval
    p = shade if negate else 1.0 - shade
    return ~(p < free_thresh)


def sidecar_of(path: str | os.PathLike) -> Path:
    path = Path(path)
    return path.with_name(path.stem + ".relink.yaml")


def _relink_keys(doc: YamlDoc, spec: MapServerSpec, path: Path) -> dict[str, tuple[YamlDoc, object]]:
    """Each relink key that is set, with the document it is set in (for its errors)."""
    keys = {k: (doc, getattr(spec, k)) for k in RelinkKeys.model_fields if doc.data.get(k) is not None}
    side = sidecar_of(path)
    if side.is_file():
        side_doc = read_yaml(read_text(side), os.fspath(side))
        side_spec = side_doc.validate(RelinkKeys)
        for k in RelinkKeys.model_fields:
            if side_doc.data.get(k) is not None:
                if k in keys:
                    raise side_doc.error((k,), f"`{k}` is also set in {doc.source}; keep one")
                keys[k] = (side_doc, getattr(side_spec, k))
    return keys


def _point(keys: dict, doc: YamlDoc, which: str, given) -> tuple[float, float]:
    if given is not None:
        return tuple(float(v) for v in given)
    if which in keys:
        return keys[which][1]
    raise doc.error(
        (which,),
        f"missing key: a map_server map has no {which}; add `{which}: [x, y]` (metres) to the YAML "
        f"or its sidecar {sidecar_of(doc.source).name}, or give --{which} X Y",
    )


def _doors(walls: OccupancyGrid, keys: dict, source: str) -> tuple[OccupancyGrid, list[Door], int]:
    """The walls with the declared doors carved out, the declared doors and then the doorways
    found, and how many were declared."""
    doc, declared = keys.get("doors", (None, []))
    occ = walls.occupied.copy()
    seen: dict[str, int] = {}
    for i, d in enumerate(declared):
        if d.name.startswith(FOUND):
            raise doc.error(("doors", i, "name"), f"names {FOUND}N are those of the doorways found")
        if d.name in seen:
            raise doc.error(("doors", i), f"duplicate door name (also doors[{seen[d.name]}])")
        seen[d.name] = i
        rows, cols = walls.rect_cells(*d.rect)
        if not rows.size:
            raise doc.error(("doors", i), "door is outside the map")
        occ[rows, cols] = False  # the gap the door fills
    walls = walls.with_occupied(occ)
    doors = [Door(d.name, d.rect, d.open) for d in declared]
    rules = keys.get("doorways", (None, DoorwaySpec()))[1]
    found = find_doorways(walls, DoorwayRules(**rules.model_dump(exclude={"find"}))) if rules.find else []
    taken = np.zeros(walls.shape, dtype=bool)
    for d in declared:
        taken[walls.rect_cells(*d.rect)] = True
    names = {}
    for i, rect in enumerate(found, start=1):
        if not taken[walls.rect_cells(*rect)].any():
            names[f"{FOUND}{i}"] = rect
    closed_doc, closed = keys.get("closed", (None, []))
    for i, name in enumerate(closed):
        if name not in names:
            raise closed_doc.error(
                ("closed", i),
                f"{name!r} is not a doorway found in this map's image ({len(names)} found: "
                f"`relink maps {source} --doors` lists them)",
            )
    doors += [Door(n, rect, n not in closed) for n, rect in names.items()]
    return walls, doors, len(declared)


def load_map_server(
    path: str | os.PathLike,
    base: tuple[float, float] | None = None,
    goal: tuple[float, float] | None = None,
) -> WorldMap:
    """A WorldMap from a map_server YAML (and its sidecar); `base`/`goal` given here win over
    the files'."""
    source = os.fspath(path)
    doc = read_yaml(read_text(path), source)
    spec = doc.validate(MapServerSpec)
    if spec.origin[2] != 0:
        raise doc.error(("origin", 2), f"rotated maps are not supported (yaw {spec.origin[2]:g}, must be 0)")
    if spec.free_thresh > spec.occupied_thresh:
        raise doc.error(
            ("free_thresh",),
            f"free_thresh {spec.free_thresh:g} is above occupied_thresh {spec.occupied_thresh:g}",
        )
    image_path = Path(path).parent / spec.image
    if not image_path.is_file():
        raise doc.error(("image",), f"no such image file: {os.fspath(image_path)}")
    keys = _relink_keys(doc, spec, Path(path))
    pixels, maxval = _read_image(image_path, source)
    occupied = occupancy(pixels, maxval, bool(spec.negate), spec.free_thresh, spec.mode)
    image = OccupancyGrid(occupied[::-1], spec.resolution, (spec.origin[0], spec.origin[1]))
    walls, doors, declared = _doors(image, keys, source)
    name = keys["name"][1] if "name" in keys else Path(path).stem
    world = WorldMap(name, walls, doors, _point(keys, doc, "base", base), _point(keys, doc, "goal", goal))
    for loc, problem in world_problems(world):
        if loc[0] == "doors" and loc[1] >= declared:  # a found doorway: only base or goal in it
            raise doc.error((), f"{world.doors[loc[1]].name} (found in the image): {problem}")
        raise (keys["doors"][0] if loc[0] == "doors" else keys.get(loc[0], (doc,))[0]).error(loc, problem)
    return world


def save_map_server(world: WorldMap, path: str | os.PathLike, door_open=None) -> Path:
    """Write `world.grid(door_open)` as map_server YAML + PGM (beside it); doors become plain cells."""
    return save_grid(world.grid(door_open), world.name, world.base, world.goal, path)


def save_grid(grid: OccupancyGrid, name: str, base, goal, path: str | os.PathLike) -> Path:
    """Write a grid as map_server YAML + PGM (beside it), with relink's `base:` and `goal:` keys
    (a ROS map_server ignores them); returns the PGM's path."""
    path = Path(path)
    image = np.where(grid.occupied[::-1], 0, 254).astype(np.uint8)  # ROS map_saver's shades
    pgm = path.with_suffix(".pgm")
    write_pgm(pgm, image)
    meta = {
        "image": pgm.name,
        "resolution": grid.resolution,
        "origin": [grid.origin[0], grid.origin[1], 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "mode": "trinary",
        "name": name,
        "base": [float(v) for v in base],
        "goal": [float(v) for v in goal],
    }
    path.write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None))
    return pgm
