"""`relink bench perf`: its timers put back what they wrap, its split scenes have the groups
asked for, and the CLI prints every figure (short trials; the distributed run once, briefly)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from procs import relink

from deploy import perf
from deploy.inproc import trial_world
from deploy.trials import generate
from protocol.comms import comm_graph, components
from protocol.config import RunConfig
from world_sim.scenario import mission_of


class Thing:
    def work(self, x):
        return 2 * x


def test_timed_records_each_call_and_puts_the_original_back():
    original = Thing.work
    sink: list = []
    with perf.timed(Thing, "work", sink, label=lambda self: "lbl"):
        assert Thing().work(3) == 6
        assert Thing().work(4) == 8
    assert Thing.work is original
    assert [lbl for lbl, _ in sink] == ["lbl", "lbl"] and all(dt >= 0 for _, dt in sink)


def test_stats_ms_is_median_and_p90_in_ms():
    s = perf.stats_ms([0.001 * i for i in range(1, 11)])
    assert s["n"] == 10 and s["median_ms"] == pytest.approx(5.5) and s["p90_ms"] == pytest.approx(9.1)
    assert perf.stats_ms([]) == {"median_ms": None, "p90_ms": None, "n": 0}


@pytest.mark.parametrize("n_groups", [2, 3, 5])
def test_split_team_leaves_agent_0_alone_and_the_others_in_the_groups_asked_for(n_groups):
    config = RunConfig(strategy="pred", seed=8)
    mission = mission_of(generate(trial_world(config), config), config)
    start = perf.split_team(mission, n_groups, np.random.default_rng(1))
    adj = comm_graph(mission.prior, dict(enumerate(start)), mission.team.c_range)
    assert adj[0] == set()
    assert len(components({i: adj[i] for i in range(1, len(start))})) == n_groups - 1


@pytest.mark.e2e
def test_bench_perf_json_has_every_figure():
    args = ("--json", "--repeats", "1", "--time-limit", "3", "--fields", "fast")
    p = relink("bench", "perf", *args, timeout=300)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["fields"] == "fast"
    k, i, d = out["kernels"], out["inprocess"], out["distributed"]
    for s in (k["distance_field"], k["alg1_cold"], k["alg1_warm"], i["world_lidar_per_tick"]):
        assert s["median_ms"] > 0
    assert set(out["pred_step"]) == {"2", "3", "5"}
    assert all(s["cold"]["median_ms"] > s["warm"]["median_ms"] > 0 for s in out["pred_step"].values())
    ticks = round(3 / RunConfig().dt)
    assert i["ticks_per_s"]["full"]["ticks"] == i["ticks_per_s"]["pred"]["ticks"] == ticks
    assert i["radio_payload_per_agent_tick"]["bytes_mean"] > 0
    assert sum(s["n"] for s in i["pred_step_by_groups"].values()) > 0  # some step was timed
    assert d["ticks"] > 1 and d["ticks_per_s"] > 0
    assert d["tick_interval"]["n"] == d["ticks"] - 1 and d["first_tick_interval_ms"] > 0
    assert all(d["bus_bytes_per_agent_tick"][kind] > 0 for kind in ("tx", "rx", "obs"))
    assert set(d["peak_rss_mb"]) == {"router", "world", "radio", "base", "agent", "forkserver"}
    assert 0 < d["end_to_end_s"] < 300  # a whole `relink run` of the same trial
    for name in ("distance_field", "alg1_cold"):
        assert all(k[name][b]["median_ms"] > 0 for b in ("skfmm", "fast"))
    assert k["distance_field"]["scikit-fmm"]["median_ms"] > 0  # the library the port is held to
    assert "scikit-fmm itself: distance field" in perf.table_text(out)
    # the table gives a cold figure in fields as well: the VM's speed varies by the hour
    fields = k["alg1_cold"]["median_ms"] / k["distance_field"]["median_ms"]
    assert f"({fields:.1f} fields)" in perf.table_text(out)


@pytest.mark.e2e
@pytest.mark.parametrize(
    "args, says", [(["--repeats", "0"], "--repeats 0"), (["--time-limit", "-1"], "--time-limit -1")]
)
def test_bench_perf_bad_input_gets_one_line(args, says):
    p = relink("bench", "perf", *args)
    assert p.returncode == 2 and says in p.stderr and "Traceback" not in p.stderr


def test_the_in_process_rate_counts_from_tick_0_to_the_last_as_the_distributed_one_does(monkeypatch):
    """The scenario, the deployment plans and the judgement of solvability are not ticks: a
    judgement that takes a second makes the trial's wall time longer, not its rate lower."""
    import deploy.inproc as inproc

    config = RunConfig(seed=8, strategy="full", time_limit=1.0)
    ks: list[int] = []
    inproc.run_trial(config, progress=lambda k, _total: ks.append(k))
    judge = inproc.solvable
    monkeypatch.setattr(inproc, "solvable", lambda *a: (time.sleep(1.0), judge(*a))[1])
    result, per_s = perf.loop_rate(config)
    assert ks == list(range(result.ticks + 1)) and result.ticks == 5
    assert result.wall_s > 1.0 and per_s > 2 * result.ticks / result.wall_s
