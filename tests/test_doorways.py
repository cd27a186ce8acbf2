"""Doorways found in map_server images, and the sidecar that declares and closes doors."""

import numpy as np
import pytest
import yaml

from protocol.grid import OccupancyGrid
from world_sim.doorways import DoorwayRules, find_doorways
from world_sim.maps import load_map
from world_sim.mapserver import load_map_server, save_map_server, sidecar_of
from world_sim.worldfile import WorldFileError, door_lines, world_problems

RES = 0.5


@pytest.fixture(scope="module")
def office():
    return load_map("office")


def two_rooms() -> np.ndarray:
    """20 m x 10 m at 0.5 m, walled round, a 1 m wall at x 10-11 with a 3 m gap at y 4-7."""
    occ = np.zeros((20, 40), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 20:22] = True
    occ[8:14, 20:22] = False
    return occ


def grid(occ: np.ndarray, res: float = RES) -> OccupancyGrid:
    return OccupancyGrid(occ, res, (0.0, 0.0))


def test_a_gap_through_a_wall_between_two_rooms_is_a_doorway():
    assert find_doorways(grid(two_rooms())) == [(10.0, 4.0, 1.0, 3.0)]


def test_a_gap_wider_than_max_width_or_a_wall_thicker_than_max_depth_is_not():
    assert find_doorways(grid(two_rooms()), DoorwayRules(max_width=2.5)) == []
    assert find_doorways(grid(two_rooms()), DoorwayRules(max_depth=0.5)) == []


def test_a_gap_beside_a_pillar_is_not_a_doorway():
    """A 1 m pillar 3 m from a wall: the gap between them is as narrow and as shallow as a door,
    but a robot goes round the pillar, so closing the gap separates nothing."""
    occ = np.zeros((30, 30), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[7:9, 14:16] = True  # pillar at x 7-8, y 3.5-4.5; the south wall is 3 m below it
    assert find_doorways(grid(occ)) == []


def test_a_corridor_is_not_a_doorway_and_a_niche_is_not_either():
    occ = np.ones((20, 60), dtype=bool)
    occ[8:14, 1:-1] = False  # a 3 m corridor 29 m long
    occ[2:8, 30:32] = False  # a 1 m deep, 1 m wide niche off it (a dead end)
    assert find_doorways(grid(occ)) == []


def test_doorways_do_not_depend_on_the_resolution():
    """The same floor drawn at 0.1 m: the same rectangles."""
    fine = np.kron(two_rooms(), np.ones((5, 5), dtype=bool))
    assert find_doorways(grid(fine, 0.1)) == [(10.0, 4.0, 1.0, 3.0)]


def test_the_office_floor_as_a_map_server_image_gives_its_open_doors(tmp_path, office):
    """Every open door of the office that is a gap through a wall is found, where it is drawn, and
    nothing else; fire doors across a corridor look like the corridor and are not. The doors that
    start closed are wall in the image."""
    save_map_server(office, tmp_path / "office.yaml")
    w = load_map_server(tmp_path / "office.yaml")
    in_walls = {d.rect for d in office.doors if d.open and not d.name.startswith("f_")}
    assert {d.rect for d in w.doors} == in_walls and len(in_walls) == 27
    assert all(d.open for d in w.doors) and [d.name for d in w.doors][:2] == ["doorway-1", "doorway-2"]
    assert world_problems(w) == []


@pytest.mark.parametrize("name", ["wing", "rooms", "warehouse"])
def test_suite_maps_as_map_server_images_give_their_open_doors(tmp_path, name):
    """On the warehouse, the ends of the racks are gaps a wall and a rack make, one rack wide:
    found as doorways too (a shutter could close each); every open door is found on each map."""
    world = load_map(name)
    save_map_server(world, tmp_path / "m.yaml")
    found = {d.rect for d in load_map_server(tmp_path / "m.yaml").doors}
    in_walls = {d.rect for d in world.doors if d.open and not d.name.startswith("f_")}
    assert in_walls <= found
    extra = found - in_walls
    assert (
        not extra
        if name != "warehouse"
        else {(x, y) for x, y, _, _ in extra} == {(x, 68.0) for x in range(40, 105, 8)}
    )


def sidecar(path, **keys):
    sidecar_of(path).write_text(yaml.safe_dump(keys, sort_keys=False))


def test_a_sidecar_closes_found_doorways_and_declares_doors(tmp_path, office):
    """A fire door across the south corridor is declared; two found doorways start closed, so
    the map's trials can open doors as well as close them."""
    path = tmp_path / "office.yaml"
    save_map_server(office, path)
    fire_door = {"name": "f_s", "rect": [45, 21, 1, 4], "open": True}
    sidecar(path, closed=["doorway-1", "doorway-4"], doors=[fire_door])
    w = load_map_server(path)
    states = {d.name: d.open for d in w.doors}
    assert states["f_s"] and not states["doorway-1"] and not states["doorway-4"] and len(w.doors) == 28
    assert w.prior.occupied[w.walls.rect_cells(40, 8, 1, 3)].all()  # doorway-1 is shut on the prior
    assert not w.walls.occupied[w.walls.rect_cells(40, 8, 1, 3)].any()  # and a gap in the walls


def test_a_declared_door_over_a_wall_is_carved_out_and_replaces_the_doorway_it_overlaps(tmp_path, office):
    path = tmp_path / "office.yaml"
    save_map_server(office, path)
    d_s2 = {"name": "d_s2", "rect": [50, 20, 3, 1], "open": False}  # closed on the prior: wall in the image
    bigger = {"name": "wide", "rect": [39.5, 8, 2, 3], "open": True}  # a wider take on doorway-1
    with pytest.raises(WorldFileError, match="wide.*not on a wall"):
        sidecar(path, doors=[d_s2, bigger])
        load_map_server(path)
    sidecar(path, doors=[d_s2])
    w = load_map_server(path)
    assert not w.walls.occupied[w.walls.rect_cells(50, 20, 3, 1)].any() and len(w.doors) == 28
    assert {d.name: d.open for d in w.doors}["d_s2"] is False


@pytest.mark.parametrize(
    "keys, expected",
    [
        ({"closed": ["doorway-99"]}, "closed[0]: 'doorway-99' is not a doorway found in this map's image"),
        ({"doors": [{"name": "doorway-3", "rect": [1, 1, 1, 1], "open": True}]}, "names doorway-N are those"),
        ({"base": [1, 1]}, "base: `base` is also set in"),
        ({"doorways": {"max_wdth": 3}}, "doorways.max_wdth: unknown key"),
        ({"door": []}, "door: unknown key"),
    ],
)
def test_sidecar_errors_name_the_sidecar_and_the_key(tmp_path, office, keys, expected):
    path = tmp_path / "office.yaml"
    save_map_server(office, path)
    sidecar(path, **keys)
    with pytest.raises(WorldFileError) as info:
        load_map_server(path)
    message = str(info.value)
    assert message.startswith(str(sidecar_of(path))) and expected in message and "\n" not in message


def test_doorways_false_finds_none_and_rules_change_what_is_found(tmp_path, office):
    path = tmp_path / "office.yaml"
    save_map_server(office, path)
    sidecar(path, doorways=False)
    assert load_map_server(path).doors == ()
    sidecar(path, doorways={"max_width": 3.0})  # the 4 m doors are no longer doorways
    widths = {max(d.rect[2:]) for d in load_map_server(path).doors}
    assert widths == {3.0}


def test_listed_doors_pasted_into_a_sidecar_give_the_same_map(tmp_path, office):
    """`relink maps M.yaml --doors` prints door_lines: with detection off, they declare the same doors."""
    path = tmp_path / "office.yaml"
    save_map_server(office, path)
    sidecar(path, closed=["doorway-2"])
    found = load_map_server(path)
    text = "doorways: false\ndoors:\n" + "\n".join(door_lines(found.doors)).replace("doorway-", "door-")
    sidecar_of(path).write_text(text)
    declared = load_map_server(path)
    assert [(d.rect, d.open) for d in declared.doors] == [(d.rect, d.open) for d in found.doors]
    assert np.array_equal(declared.prior.occupied, found.prior.occupied)
