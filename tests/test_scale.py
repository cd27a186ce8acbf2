"""`relink bench scale`: the generated offices are one building, the ranges make the team
needed, and a small study through the CLI writes its CSV and figure."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from procs import relink

from agent.fields import distance_field
from deploy.scale import range_for
from world_sim.maps import TILED, load_map


@pytest.mark.parametrize("name", sorted(TILED))
def test_a_tiled_office_is_k_offices_joined_into_one_building(name):
    k = TILED[name]
    office, big = load_map("office"), load_map(name)
    assert big.walls.shape == (k * office.walls.shape[0], k * office.walls.shape[1])
    joins = [d for d in big.doors if d.name.startswith("join_")]
    assert len(big.doors) == k * k * len(office.doors) + len(joins) and len(joins) == 4 * k * (k - 1)
    # every office of it is reached from the base: the corridors are joined
    field = distance_field(big.prior, big.base)
    for i in range(k):
        for j in range(k):
            x, y = office.goal
            assert np.isfinite(field[big.prior.cell_of(x + 100 * i, y + 100 * j)])


def test_the_range_of_a_pair_is_the_shortest_that_needs_the_team():
    c, relays = range_for("office", 7)
    assert relays <= 6 and c <= 30.0
    assert range_for("office", 15)[0] < c  # more agents, shorter range
    assert range_for("office-4x4", 7) is None  # two dozen corners: 7 agents can never do it


@pytest.mark.e2e
def test_bench_scale_writes_the_csv_and_the_figure(tmp_path):
    p = relink(
        "bench", "scale", "--maps", "office", "--agents", "7", "--time-limit", "1", "--no-distributed",
        "--out", str(tmp_path),
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader((tmp_path / "scale.csv").open()))
    assert len(rows) == 1 and rows[0]["mode"] == "inprocess" and rows[0]["agents"] == "7"
    assert int(rows[0]["ticks"]) == 5 and float(rows[0]["ticks_per_s"]) > 0
    assert float(rows[0]["alg1_cold_ms"]) > float(rows[0]["field_ms"]) > 0
    assert (tmp_path / "scale.png").stat().st_size > 10_000
    assert "office" in p.stdout


@pytest.mark.e2e
@pytest.mark.parametrize(
    "args, says",
    [(["--maps", "mall"], "--maps mall: not a built-in map"), (["--agents", "1"], "at least 2 agents")],
)
def test_bench_scale_bad_input_gets_one_line(args, says, tmp_path):
    p = relink("bench", "scale", "--out", str(tmp_path), *args)
    assert p.returncode == 2 and says in p.stderr and "Traceback" not in p.stderr
