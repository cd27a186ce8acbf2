"""World files, map_server maps and the built-in office map."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy import ndimage

from world_sim.maps import BUILTIN_MAPS, builtin_text, load_map
from world_sim.mapserver import decode_pgm, load_map_server, save_map_server, write_pgm
from world_sim.worldfile import WorldFileError, check_world, dump_world, load_world, parse_world, wall_rects
from world_sim.worldmap import Door, WorldMap

# A 20 m x 10 m box with a 1 m wall at x 10-11 and an open 2 m door in it (4 cells, 2 cells thick).
SMALL = {
    "name": "small",
    "size": [20, 10],
    "resolution": 0.5,
    "base": [3, 5],
    "goal": [16, 5],
    "walls": [[0, 0, 20, 1], [0, 9, 20, 1], [0, 0, 1, 10], [19, 0, 1, 10], [10, 0, 1, 10]],
    "doors": [{"name": "d1", "rect": [10, 4, 1, 2], "open": True}],
}


def small(**changes) -> dict:
    data = yaml.safe_load(yaml.safe_dump(SMALL))
    data.update(changes)
    return {k: v for k, v in data.items() if v is not None}


def text_of(data: dict) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def error_of(text: str, source: str = "bad.yaml") -> str:
    with pytest.raises(WorldFileError) as info:
        parse_world(text, source)
    message = str(info.value)
    assert "\n" not in message, message
    assert message.startswith(source), message
    return message


# --------------------------------------------------------------------------------- malformed files

DOOR = {"name": "d1", "rect": [10, 4, 1, 2], "open": True}


def door(**changes) -> dict:
    return {**DOOR, **changes}


MALFORMED = {
    "yaml syntax": ("name: x\nsize: [20, 10\nresolution: 0.5\n", ["bad.yaml:", "YAML syntax error"]),
    "tab indent": ("name: x\n\tsize: 1\n", ["bad.yaml:2: YAML syntax error"]),
    "empty": ("", ["bad.yaml: file is empty"]),
    "only comments": ("# nothing here\n\n", ["file is empty"]),
    "top level list": ("- 1\n- 2\n", ["top level must be a mapping", "list"]),
    "top level scalar": ("hello\n", ["top level must be a mapping", "string"]),
    "duplicate key": ("name: a\nname: b\n", ["bad.yaml:2: name: duplicate key"]),
    "unknown key": (text_of(small(colour="red")), ["colour: unknown key", "allowed: name, size"]),
    "unknown door key": (
        text_of(small(doors=[door(locked=True)])),
        ["doors[0] (d1).locked: unknown key", "allowed: name, rect, open"],
    ),
    "missing key": (text_of(small(goal=None)), ["bad.yaml: goal: missing key"]),
    "missing door key": (
        text_of(small(doors=[{"name": "d1", "rect": [10, 4, 1, 2]}])),
        ["doors[0] (d1).open: missing"],
    ),
    "wrong type": (text_of(small(resolution="fast")), ["resolution: expected a number, got 'fast'"]),
    "wrong type bool": (
        text_of(small(doors=[door(open="maybe")])),
        ["doors[0] (d1).open: expected true or false"],
    ),
    "wrong type list": (text_of(small(walls=5)), ["walls: expected a list, got 5"]),
    "wrong type door": (text_of(small(doors=["d1"])), ["doors[0]: expected a mapping, got 'd1'"]),
    "wrong length": (text_of(small(walls=[[1, 2, 3]])), ["walls[0]: expected 4 values, got 3"]),
    "string number": (text_of(small(size=["20", 10])), ["size[0]: expected a number, got '20'"]),
    "zero resolution": (text_of(small(resolution=0)), ["resolution:", "greater than 0"]),
    "negative resolution": (text_of(small(resolution=-0.5)), ["resolution:", "greater than 0"]),
    "negative wall size": (text_of(small(walls=[[1, 1, -2, 1]])), ["walls[0][2]:", "greater than 0"]),
    "not whole cells": (
        text_of(small(size=[20.3, 10])),
        ["size[0]: width 20.3 m is not a whole number of 0.5 m cells"],
    ),
    "wall outside": (
        text_of(small(walls=[*SMALL["walls"], [18, 5, 4, 1]])),
        ["walls[5]:", "outside the map"],
    ),
    "wall outside origin": (text_of(small(origin=[5, 0])), ["walls[0]:", "outside the map [5, 25]"]),
    "door outside": (
        text_of(small(doors=[door(rect=[10, 9, 1, 2])])),
        ["doors[0] (d1): door", "outside the map"],
    ),
    "base outside": (text_of(small(base=[25, 5])), ["base: base (25, 5) is outside the map"]),
    "goal outside": (text_of(small(goal=[5, -1])), ["goal: goal (5, -1) is outside the map"]),
    "base in wall": (text_of(small(base=[10.5, 2])), ["base: base (10.5, 2) is inside a wall"]),
    "goal in wall": (text_of(small(goal=[0.5, 5])), ["goal: goal (0.5, 5) is inside a wall"]),
    "goal in closed door": (
        text_of(small(goal=[10.5, 5], doors=[door(open=False)])),
        ["goal: goal (10.5, 5) is inside closed door d1"],
    ),
    "duplicate door": (
        text_of(small(walls=[*SMALL["walls"], [15, 0, 1, 10]], doors=[door(), door(rect=[15, 4, 1, 2])])),
        ["doors[1] (d1): duplicate door name (also doors[0])"],
    ),
    "overlapping doors": (
        text_of(small(doors=[door(rect=[10, 2, 1, 3]), door(name="d2", rect=[10, 4, 1, 3])])),
        ["doors[1] (d2): door overlaps doors[0] (d1)"],
    ),
    "narrow door": (
        text_of(small(doors=[door(rect=[10, 4, 1, 1.5])])),
        ["doors[0] (d1): door is 3 cells (1.5 m) wide; doors need at least 4 cells"],
    ),
    "door in free space": (
        text_of(small(doors=[door(rect=[4, 4, 1, 2])])),
        ["doors[0] (d1): door is not on a wall", "ends"],
    ),
    "door thicker than wall": (
        text_of(small(doors=[door(rect=[9.5, 4, 2, 2])])),
        ["doors[0] (d1): door is not on a wall", "ends"],
    ),
    "door thinner than wall": (
        text_of(small(doors=[door(rect=[10, 4, 0.5, 2])])),
        ["doors[0] (d1): door is not on a wall", "sides"],
    ),
    "door along a wall": (
        text_of(small(doors=[door(rect=[0, 3, 1, 2])])),
        ["doors[0] (d1): door is not on a wall", "sides"],
    ),
}


@pytest.mark.parametrize("text, expected", MALFORMED.values(), ids=MALFORMED.keys())
def test_malformed_world_file_names_place_and_problem(text, expected):
    message = error_of(text)
    for part in expected:
        assert part in message, message


def test_errors_carry_the_line_of_the_bad_value():
    text = text_of(small(doors=[door(rect=[4, 4, 1, 2])]))
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "- name: d1" in s)
    assert error_of(text).startswith(f"bad.yaml:{line}: doors[0] (d1):")
    line = next(i for i, s in enumerate(text.splitlines(), 1) if s.startswith("resolution"))
    assert error_of(text.replace("resolution: 0.5", "resolution: -1")).startswith(
        f"bad.yaml:{line}: resolution:"
    )


def test_several_pydantic_errors_report_the_first_and_count_the_rest():
    message = error_of(text_of(small(resolution="x", goal=None)))
    assert "resolution: expected a number" in message and "(and 1 more problem)" in message


def test_load_world_names_the_path(tmp_path):
    path = tmp_path / "office.yaml"
    path.write_text(text_of(small(doors=[door(rect=[4, 4, 1, 2])])))
    with pytest.raises(WorldFileError, match=r"office\.yaml:\d+: doors\[0\] \(d1\): door is not on a wall"):
        load_world(path)
    with pytest.raises(WorldFileError, match="missing.yaml: cannot read file"):
        load_world(tmp_path / "missing.yaml")


def test_world_file_error_is_a_value_error():
    assert issubclass(WorldFileError, ValueError)


# ------------------------------------------------------------------------------------- good files


def test_small_world_parses_and_carves_the_door():
    w = parse_world(text_of(small()))
    assert w.walls.shape == (20, 40) and w.walls.resolution == 0.5
    rows, cols = w.door_cells("d1")
    assert sorted(set(rows.tolist())) == [8, 9, 10, 11] and sorted(set(cols.tolist())) == [20, 21]
    assert not w.walls.occupied[rows, cols].any()  # walls hold every door open
    assert not w.prior.occupied[rows, cols].any()  # d1 starts open
    assert w.grid({"d1": False}).occupied[rows, cols].all()
    assert w.base == (3.0, 5.0) and w.goal == (16.0, 5.0)


def test_a_world_file_may_name_the_team_it_is_drawn_for():
    """`agents:` is a run's default team; it survives a dump, and a bad one is named."""
    assert parse_world(text_of(small())).agents is None
    w = parse_world(text_of(small(agents=12)))
    assert w.agents == 12 and parse_world(dump_world(w)).agents == 12
    for bad in (0, 2.5, "many"):
        assert "agents" in error_of(text_of(small(agents=bad)))


def test_fire_door_across_a_corridor_is_on_a_wall():
    walls = [[0, 0, 20, 1], [0, 4, 20, 1], [0, 0, 1, 5], [19, 0, 1, 5]]
    data = small(size=[20, 5], base=[3, 2.5], goal=[16, 2.5], walls=walls, doors=[door(rect=[10, 1, 1, 3])])
    w = parse_world(text_of(data))
    lab, _ = ndimage.label(~w.grid({"d1": False}).occupied)
    assert lab[w.prior.cell_of(*w.base)] != lab[w.prior.cell_of(*w.goal)]


def test_worldmap_doors_and_grids():
    w = parse_world(text_of(small(doors=[door(open=False)])))
    assert w.door("d1") == Door("d1", (10.0, 4.0, 1.0, 2.0), False)
    assert w.prior.occupied[w.door_cells("d1")].all()
    assert w.prior.digest == w.grid().digest == w.grid({}).digest
    assert not w.grid({"d1": True}).occupied[w.door_cells("d1")].any()
    with pytest.raises(KeyError, match="no door 'nope'"):
        w.door("nope")
    with pytest.raises(KeyError, match="no door 'nope'"):
        w.grid({"nope": True})


@pytest.mark.parametrize(
    "data",
    [
        small(),
        small(origin=[-3.5, 2], walls=[[-3.5, 2, 20, 1]], doors=[], base=[0.123456789123, 6], goal=[10, 8]),
    ],
    ids=["small", "origin"],
)
def test_dump_parse_round_trip(data):
    w = parse_world(text_of(data))
    again = parse_world(dump_world(w))
    assert again == w
    assert np.array_equal(again.walls.occupied, w.walls.occupied)
    assert again.walls.origin == w.walls.origin


def test_round_trip_of_a_fine_grid():
    occ = np.zeros((30, 50), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[5:9, 17:19] = True
    from protocol.grid import OccupancyGrid

    w = WorldMap("fine", OccupancyGrid(occ, 0.1, (0.3, -0.7)), (), (1.0, 1.0), (3.0, 1.5))
    assert parse_world(dump_world(w)) == w
    cells = sum(round(wd / 0.1) * round(h / 0.1) for _, _, wd, h in wall_rects(w.walls))
    assert cells == occ.sum()  # the rectangles cover every wall cell exactly once


def test_check_world_applies_the_file_rules_to_maps_built_in_code():
    w = parse_world(text_of(small()))
    assert check_world(w) is w
    bad = WorldMap(w.name, w.walls, (Door("d9", (4, 4, 1, 2), True),), w.base, w.goal)
    with pytest.raises(WorldFileError, match=r"^<world>: doors\[0\] \(d9\): door is not on a wall"):
        check_world(bad)


# --------------------------------------------------------------------------------------- the office


@pytest.fixture(scope="module")
def office() -> WorldMap:
    return load_map("office")


def test_office_is_a_builtin_world_file(office):
    assert "office" in BUILTIN_MAPS
    assert parse_world(builtin_text("office")) == office
    assert office.walls.width == office.walls.height == 100 and office.walls.resolution == 0.5
    assert office.base == (5.0, 5.0) and office.goal == (80.0, 80.0)


def test_office_doors(office):
    assert len(office.doors) >= 20
    assert 8 <= sum(not d.open for d in office.doors) <= 10
    for d in office.doors:
        assert 2 <= max(d.rect[2:]) <= 4, d


def test_office_has_at_least_12_rooms(office):
    closed = office.grid({name: False for name in office.door_names})
    lab, n = ndimage.label(~closed.occupied)
    # rooms are the rectangular regions; corridor pieces bend around corners
    rooms = [s for s in ndimage.find_objects(lab) if (lab[s] > 0).all()]
    assert len(rooms) >= 12 and n > len(rooms)


def test_office_walls_are_at_least_two_cells_thick(office):
    block = np.ones((2, 2), dtype=bool)
    for occ in (office.walls.occupied, office.grid({n: False for n in office.door_names}).occupied):
        # every wall cell lies in some 2 x 2 block of wall
        assert np.array_equal(ndimage.binary_opening(occ, block, border_value=1), occ)


def test_office_base_and_goal_free_and_connected_on_the_prior(office):
    prior = office.prior
    assert prior.is_free(*office.base) and prior.is_free(*office.goal)
    lab, _ = ndimage.label(~prior.occupied)
    assert lab[prior.cell_of(*office.base)] == lab[prior.cell_of(*office.goal)]


def test_office_round_trips(office):
    assert parse_world(dump_world(office)) == office


# ------------------------------------------------------------------------------------------ load_map


def test_load_map_unknown_name_lists_builtins():
    with pytest.raises(WorldFileError, match=r"unknown map 'offce'.*\(office, wing, .*, office-4x4\)"):
        load_map("offce")
    with pytest.raises(WorldFileError, match="no such map file"):
        load_map("nowhere/floor.yaml")


def test_load_map_world_file_and_overrides(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(text_of(small()))
    assert load_map(path) == parse_world(text_of(small()))
    assert load_map(str(path), goal=(17, 2)).goal == (17.0, 2.0)
    with pytest.raises(WorldFileError, match="base: base .* inside a wall"):
        load_map(path, base=(10.5, 2))
    assert load_map("office", base=(10, 10)).base == (10.0, 10.0)
    assert load_map("office").base == (5.0, 5.0)  # the cached built-in is untouched


# ------------------------------------------------------------------------------------- map_server


def map_yaml(tmp_path, image="m.pgm", **changes):
    meta = {
        "image": image,
        "resolution": 1.0,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "base": [1.5, 1.5],
        "goal": [8.5, 1.5],
        **changes,
    }
    path = tmp_path / "m.yaml"
    path.write_text(text_of({k: v for k, v in meta.items() if v is not None}))
    return path


def top_wall_image(width=10, height=8) -> np.ndarray:
    img = np.full((height, width), 254, dtype=np.uint8)
    img[0, :] = 0  # image row 0 is the top of the map
    return img


@pytest.mark.parametrize("binary", [True, False], ids=["P5", "P2"])
def test_map_server_orientation(tmp_path, binary):
    write_pgm(tmp_path / "m.pgm", top_wall_image(), binary=binary)
    w = load_map_server(map_yaml(tmp_path))
    assert w.walls.shape == (8, 10) and w.doors == ()
    assert w.walls.occupied[7].all() and not w.walls.occupied[:7].any()  # the top wall is at high y
    assert not w.walls.is_free(5, 7.5) and w.walls.is_free(5, 0.5)
    assert w.name == "m" and w.base == (1.5, 1.5)


def test_pgm_reader_handles_comments_and_16_bit():
    data = b"P2\n# a comment\n3 2\n# another\n65535\n0 1 2\n65535 4 5\n"
    pixels, maxval = decode_pgm(data)
    assert maxval == 65535 and pixels.tolist() == [[0, 1, 2], [65535, 4, 5]]
    with pytest.raises(WorldFileError, match="not a PGM image"):
        decode_pgm(b"P6\n1 1\n255\n\x00\x00\x00")
    with pytest.raises(WorldFileError, match="truncated"):
        decode_pgm(b"P5\n4 4\n255\n\x00")


def test_map_server_thresholds_and_negate(tmp_path):
    # shades: black, dark grey (p = 0.8), mid grey (p ~ 0.45: unknown), light grey (p ~ 0.14), white
    img = np.array([[0, 51, 140, 220, 255]], dtype=np.uint8).repeat(2, axis=0)
    write_pgm(tmp_path / "m.pgm", img)
    w = load_map_server(map_yaml(tmp_path, base=[3.5, 0.5], goal=[4.5, 1.5]))
    assert w.walls.occupied[0].tolist() == [True, True, True, False, False]
    neg = load_map_server(map_yaml(tmp_path, negate=1, base=[0.5, 0.5], goal=[0.5, 1.5]))
    assert neg.walls.occupied[0].tolist() == [False, True, True, True, True]
    loose = load_map_server(map_yaml(tmp_path, free_thresh=0.5, base=[3.5, 0.5], goal=[4.5, 1.5]))
    assert loose.walls.occupied[0].tolist() == [True, True, False, False, False]


def test_map_server_raw_mode(tmp_path):
    img = np.array([[0, 10, 100, 255]], dtype=np.uint8)
    write_pgm(tmp_path / "m.pgm", img)
    w = load_map_server(map_yaml(tmp_path, mode="raw", base=[0.5, 0.5], goal=[0.5, 0.5]))
    assert w.walls.occupied[0].tolist() == [False, False, True, True]


def test_map_server_png(tmp_path):
    import matplotlib.pyplot as plt

    plt.imsave(tmp_path / "m.png", top_wall_image(), cmap="gray", vmin=0, vmax=255)
    w = load_map_server(map_yaml(tmp_path, image="m.png"))
    assert w.walls.occupied[7].all() and not w.walls.occupied[:7].any()


def test_map_server_base_and_goal(tmp_path):
    write_pgm(tmp_path / "m.pgm", top_wall_image())
    path = map_yaml(tmp_path, base=None, goal=None)
    with pytest.raises(WorldFileError, match=r"m\.yaml: base: missing key: a map_server map has no base"):
        load_map_server(path)
    w = load_map_server(path, base=(2, 2), goal=(3, 3))
    assert (w.base, w.goal) == ((2.0, 2.0), (3.0, 3.0))
    with pytest.raises(WorldFileError, match=r"m\.yaml:\d+: goal: goal \(5, 7\.5\) is inside a wall"):
        load_map_server(map_yaml(tmp_path, goal=[5, 7.5]))
    assert load_map(map_yaml(tmp_path), base=(4, 4)).base == (4.0, 4.0)


@pytest.mark.parametrize(
    "changes, expected",
    [
        ({"origin": [0, 0, 0.5]}, "origin[2]: rotated maps are not supported"),
        ({"free_thresh": 0.9}, "free_thresh: free_thresh 0.9 is above occupied_thresh 0.65"),
        ({"image": "nope.pgm"}, "image: no such image file"),
        ({"negate": 2}, "negate: expected 0 or 1"),
        ({"mode": "fancy"}, "mode: expected 'trinary', 'scale' or 'raw'"),
        ({"resolution": None}, "resolution: missing key"),
        ({"colour": 1}, "colour: unknown key"),
        ({"occupied_thresh": 1.5}, "occupied_thresh: input should be less than or equal to 1"),
    ],
)
def test_map_server_errors(tmp_path, changes, expected):
    write_pgm(tmp_path / "m.pgm", top_wall_image())
    with pytest.raises(WorldFileError) as info:
        load_map_server(map_yaml(tmp_path, **changes))
    assert expected in str(info.value) and "\n" not in str(info.value)
    assert str(info.value).startswith(str(tmp_path / "m.yaml"))


def test_save_map_server_round_trip(tmp_path, office):
    save_map_server(office, tmp_path / "office.yaml")
    w = load_map(tmp_path / "office.yaml")
    assert np.array_equal(w.walls.occupied, office.prior.occupied)
    assert (w.base, w.goal, w.walls.resolution) == (office.base, office.goal, 0.5)
