"""Maps in the ROS map_server format: a YAML file naming an image (PGM P5/P2, or PNG).

```yaml
image: floor.pgm           # relative to this file
resolution: 0.05
origin: [-10.0, -10.0, 0.0]   # x, y, yaw of the lower-left pixel; yaw must be 0
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary              # optional: trinary (default), scale or raw
base: [1.0, 2.0]           # relink's own optional keys: map_server maps have no base or goal
goal: [8.0, 5.0]
name: floor                # optional, default the file's stem
```

As in ROS, a pixel's occupancy probability is `1 - shade` (`shade` if negate), shade = value / max
(colour channels averaged); in raw mode it is value / 100 with values above 100 unknown. A cell is
free only when its probability is below free_thresh: occupied (> occupied_thresh) and unknown cells
are both obstacles, since a robot must not plan through space nobody has seen. Image row 0 is the
top of the map, so rows are flipped to make grid row = y. Such maps have no doors (only obstacle events).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import Field, StrictStr

from protocol.grid import OccupancyGrid
from world_sim.worldfile import (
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
from world_sim.worldmap import WorldMap

Unit = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1)]


class MapServerSpec(StrictModel):
    image: Annotated[StrictStr, Field(min_length=1)]
    resolution: Pos
    origin: tuple[Num, Num, Num]
    negate: Literal[0, 1]  # true and false pass too (they equal 1 and 0)
    occupied_thresh: Unit
    free_thresh: Unit
    mode: Literal["trinary", "scale", "raw"] = "trinary"
    name: Annotated[StrictStr, Field(min_length=1)] | None = None
    base: Point | None = None
    goal: Point | None = None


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


def _point(doc: YamlDoc, which: str, given, spec_value):
    if given is not None:
        return tuple(float(v) for v in given)
    if spec_value is not None:
        return spec_value
    raise doc.error(
        (which,),
        f"missing key: a map_server map has no {which}; add `{which}: [x, y]` (metres) to the YAML "
        f"or give --{which} X Y",
    )


def load_map_server(
    path: str | os.PathLike,
    base: tuple[float, float] | None = None,
    goal: tuple[float, float] | None = None,
) -> WorldMap:
    """A WorldMap (no doors) from a map_server YAML; `base`/`goal` given here win over the YAML's."""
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
    pixels, maxval = _read_image(image_path, source)
    occupied = occupancy(pixels, maxval, bool(spec.negate), spec.free_thresh, spec.mode)
    walls = OccupancyGrid(occupied[::-1], spec.resolution, (spec.origin[0], spec.origin[1]))
    name = spec.name or Path(path).stem
    world = WorldMap(
        name, walls, (), _point(doc, "base", base, spec.base), _point(doc, "goal", goal, spec.goal)
    )
    for loc, problem in world_problems(world):
        raise doc.error(loc, problem)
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
