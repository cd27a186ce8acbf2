"""`relink bench paper`: the aggregation on hand-made rows, the runner's skip and error paths, one small
real run through the CLI, and its one-line errors."""

from __future__ import annotations

import csv
import json
import signal
import time
from pathlib import Path

import pytest
from procs import relink, start

from deploy.bench import (
    COLUMNS,
    BenchInputError,
    end_time,
    error_row,
    paired_ratio,
    parse_strategies,
    run_bench,
    run_one,
    stats,
    summarize,
    write_csv,
)
from protocol.config import RunConfig

DT = 0.2
ALL = ["full", "search", "pred"]


def row(
    seed, strategy, status="success", solvable=True, t=None, rec=None, dist=100.0, g=(2, 3, 1), ticks=None
):
    if ticks is None:
        ticks = int(round(t / DT)) if t is not None else 1
    return {
        "seed": seed, "strategy": strategy, "solvable": solvable, "status": status,
        "mission_time_s": t, "reconnection_time_s": rec, "distance_m": dist,
        "groups_initial": g[0], "groups_max": g[1], "groups_final": g[2], "ticks": ticks, "wall_s": 1.0,
    }  # fmt: skip


def test_ratios_to_full_are_taken_on_the_same_seeds_only():
    rows = [
        row(1, "full", t=10.0, dist=100.0),
        row(2, "full", t=20.0, dist=200.0),
        row(3, "full", t=30.0, dist=300.0),
        row(1, "pred", status="timeout", t=None, dist=900.0, ticks=3000),  # no mission time: no time pair
        row(2, "pred", t=40.0, dist=400.0),
        row(3, "pred", t=30.0, dist=300.0),
        row(4, "pred", t=99.0, dist=999.0),  # Full errored here: no pair at all
        error_row(4, "full", solvable=None),
    ]
    s = summarize(rows, ["full", "pred"], DT)
    pred = s["solvable"]["strategies"]["pred"]
    assert pred["ratio_to_full"]["mission_time"] == pytest.approx(70.0 / 50.0)
    assert pred["ratio_to_full"]["mission_time_pairs"] == 2
    assert pred["ratio_to_full"]["distance"] == pytest.approx((900 + 400 + 300) / 600)
    assert pred["ratio_to_full"]["distance_pairs"] == 3
    # the summary's own means are over every run of the strategy, not just the pairs
    assert pred["mission_time_s"] == {"n": 3, "min": 30.0, "mean": pytest.approx(169 / 3), "max": 99.0}
    assert pred["status"] == {"success": 3, "infeasible": 0, "timeout": 1, "error": 0}
    full = s["solvable"]["strategies"]["full"]
    assert full["ratio_to_full"]["mission_time"] == 1.0 and full["n"] == 4
    assert full["status"]["error"] == 1 and full["distance_m"]["n"] == 3  # the error row has no values
    assert pred["paper"]["ratio_time"] == 1.53 and pred["paper"]["ratio_distance"] == 1.57
    assert s["scenarios"] == {"total": 4, "solvable": 4, "unsolvable": 0, "unknown": 0}  # seed 4 borrowed


def test_nulls_are_left_out_and_missing_data_is_null():
    assert stats([None, None]) == {"n": 0, "min": None, "mean": None, "max": None}
    assert stats([None, 2, 4]) == {"n": 2, "min": 2.0, "mean": 3.0, "max": 4.0}
    assert paired_ratio({1: None, 2: 5.0}, {1: 1.0, 3: 2.0}) == (None, 0)
    assert paired_ratio({1: 3.0}, {1: 0.0}) == (None, 1)  # Full at 0 (ended at t = 0): no ratio
    rows = [
        row(1, "full", t=10.0, rec=None),
        row(1, "search", t=30.0, rec=12.0),
        row(2, "search", t=20.0, rec=None),
    ]
    s = summarize(rows, ALL, DT)
    st = s["solvable"]["strategies"]
    assert st["full"]["reconnection_time_s"]["n"] == 0 and st["full"]["reconnection_time_s"]["mean"] is None
    assert st["search"]["reconnection_time_s"] == {"n": 1, "min": 12.0, "mean": 12.0, "max": 12.0}
    assert "pred" not in st  # a strategy with no rows is absent, not zero
    assert s["unsolvable"]["strategies"] == {}
    assert s["solvable"]["groups_initial"]["n"] == 2  # one value per scenario, not per run


def test_unsolvable_time_is_the_end_of_the_run():
    assert end_time(row(0, "full", status="infeasible", solvable=False, ticks=1), DT) == 0.0
    assert end_time(row(0, "pred", status="infeasible", solvable=False, ticks=301), DT) == 60.0
    assert end_time(row(0, "pred", status="timeout", solvable=False, ticks=3000), DT) == 600.0
    assert end_time(error_row(0, "pred", False), DT) is None
    rows = [
        row(5, "full", status="infeasible", solvable=False, dist=0.0, g=(3, 3, 3), ticks=1),
        row(5, "pred", status="infeasible", solvable=False, dist=250.0, g=(3, 3, 1), ticks=301),
        row(6, "full", status="infeasible", solvable=False, dist=0.0, g=(2, 2, 2), ticks=1),
        row(6, "pred", status="timeout", solvable=False, dist=800.0, g=(2, 4, 2), ticks=3000),
        row(7, "pred", status="infeasible", solvable=None, dist=10.0, ticks=11),  # borrows "unsolvable"
        error_row(7, "full", False),
    ]
    s = summarize(rows, ["full", "pred"], DT)
    assert s["scenarios"]["unsolvable"] == 3 and s["solvable"]["strategies"] == {}
    pred = s["unsolvable"]["strategies"]["pred"]
    assert pred["end_time_s"] == {"n": 3, "min": 2.0, "mean": pytest.approx(662 / 3), "max": 600.0}
    assert pred["mission_time_s"]["n"] == 0
    assert pred["groups_final"]["mean"] == pytest.approx(4 / 3)
    assert pred["status"] == {"success": 0, "infeasible": 2, "timeout": 1, "error": 0}
    assert pred["ratio_to_full"]["end_time"] is None  # Full ends these at t = 0
    assert pred["paper"] == {"groups_final_mean": 1.35, "end_time_mean": 60.99}
    assert s["unsolvable"]["strategies"]["full"]["end_time_s"]["max"] == 0.0


def test_strategies_option_and_csv(tmp_path):
    assert parse_strategies("pred, full,pred") == ["full", "pred"]
    with pytest.raises(BenchInputError, match="unknown strategy 'fast'"):
        parse_strategies("full,fast")
    path = tmp_path / "r.csv"
    write_csv([row(2, "pred", t=4.0), error_row(2, "full", True), row(1, "search", solvable=False)], path)
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(COLUMNS)
    assert lines[1].startswith("1,search,false,success,,,100.0,")
    assert lines[2] == "2,full,true,error,,,,,,,,"
    assert lines[3].startswith("2,pred,true,success,4.0,,")


def fake_worker(config: RunConfig):
    """Stands in for run_one in the spawned workers: pred is not built, search fails on seed 1."""
    if config.strategy == "pred":
        return "not-built", None, "strategy 'pred' is not built yet (built: full)"
    if config.strategy == "search" and config.seed == 1:
        return "error", error_row(config.seed, config.strategy, True), "ValueError: boom"
    return "ok", row(config.seed, config.strategy, t=10.0), ""


def test_runner_skips_a_strategy_not_built_once_and_keeps_error_rows():
    notes: list[str] = []
    rows, skipped = run_bench(RunConfig(), [0, 1, 2], ALL, jobs=1, note=notes.append, worker=fake_worker)
    assert skipped == ["pred"]
    assert [(r["seed"], r["strategy"], r["status"]) for r in rows] == [
        (0, "full", "success"), (0, "search", "success"), (1, "full", "success"),
        (1, "search", "error"), (2, "full", "success"), (2, "search", "success"),
    ]  # fmt: skip
    assert notes.count("relink: note: strategy pred is not built yet; skipped") == 1
    assert [n for n in notes if "failed" in n] == [
        "relink: warning: seed 1 strategy search failed: ValueError: boom"
    ]


def test_run_one_turns_exceptions_into_values(monkeypatch):
    import deploy.inproc

    def not_built(config, **_):
        raise NotImplementedError("strategy 'pred' is not built yet (built: full)")

    monkeypatch.setattr(deploy.inproc, "run_trial", not_built)
    assert run_one(RunConfig(seed=0, strategy="pred"))[0] == "not-built"

    def broken(config, **_):
        raise RuntimeError("lost\nsecond line")

    monkeypatch.setattr(deploy.inproc, "run_trial", broken)
    kind, r, why = run_one(RunConfig(seed=95, strategy="full"))
    assert kind == "error" and why == "RuntimeError: lost"
    assert r["status"] == "error" and r["solvable"] is False  # seed 95 has no chain on the true map


@pytest.mark.e2e
def test_a_small_real_run_writes_csv_summary_and_figures(tmp_path):
    out = tmp_path / "bench"
    p = relink(
        "bench",
        "paper",
        "--trials",
        "2",
        "--seed",
        "8",
        "--strategies",
        "full",
        "--jobs",
        "1",
        "--out",
        str(out),
    )
    assert p.returncode == 0, p.stderr
    with (out / "results.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == list(COLUMNS)
    assert [(r[0], r[1], r[3]) for r in rows[1:]] == [("8", "full", "success"), ("9", "full", "success")]
    assert all(r[2] == "true" and float(r[4]) > 0 and int(r[10]) > 0 for r in rows[1:])
    s = json.loads((out / "summary.json").read_text())
    assert {
        "seeds",
        "strategies",
        "dt",
        "scenarios",
        "solvable",
        "unsolvable",
        "paper",
        "skipped",
        "run",
    } <= set(s)
    assert s["seeds"] == [8, 9] and s["strategies"] == ["full"] and s["skipped"] == []
    full = s["solvable"]["strategies"]["full"]
    assert full["n"] == 2 and full["status"]["success"] == 2 and full["ratio_to_full"]["mission_time"] == 1.0
    assert set(full) >= {
        "mission_time_s",
        "reconnection_time_s",
        "distance_m",
        "groups_initial",
        "groups_max",
    }
    for name in ("fig4_solvable.png", "fig5_unsolvable.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "solvable scenarios: 2 of 2" in p.stdout and "trials/min" in p.stdout
    assert "Traceback" not in p.stderr


@pytest.mark.e2e
@pytest.mark.parametrize(
    "args, says",
    [
        (["--trials", "0"], "--trials 0"),
        (["--seed", "-1"], "--seed -1"),
        (["--strategies", "full,fast"], "unknown strategy 'fast'"),
        (["--jobs", "0"], "--jobs 0"),
        (["--out", "FILE"], "is a file"),
    ],
)
def test_bad_input_gets_one_line_and_exit_status_2(tmp_path, args, says):
    a_file = tmp_path / "taken"
    a_file.write_text("x")
    args = [str(a_file) if a == "FILE" else a for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    p = relink("bench", "paper", *args)
    assert p.returncode == 2
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and says in err[0] and err[0].startswith("relink: error:"), p.stderr
    assert not (tmp_path / "out").exists()


def test_the_suite_pools_every_maps_trials_and_keeps_their_seeds_apart(monkeypatch, tmp_path):
    import deploy.bench

    per_map = {
        "wing": [row(0, "full", t=10.0, dist=100.0), row(0, "pred", t=20.0, dist=150.0)],
        "rooms": [row(0, "full", t=30.0, dist=300.0), row(0, "pred", t=30.0, dist=300.0),
                  row(1, "full", status="infeasible", solvable=False),
                  row(1, "pred", status="infeasible", solvable=False)],
    }  # fmt: skip

    def fake_bench(config, seeds, names, jobs, progress=None, note=None):
        return per_map[config.map], []

    monkeypatch.setattr(deploy.bench, "run_bench", fake_bench)
    configs = {m: RunConfig(map=m, strategy="full") for m in per_map}
    suite = deploy.bench.bench_maps(configs, 2, 0, tmp_path, jobs=1, strategies="full,pred")
    pred = suite["suite"]["solvable"]["strategies"]["pred"]
    # pooled: (20 + 30) / (10 + 30), not the mean of the maps' ratios (2.0 and 1.0)
    assert pred["ratio_to_full"]["mission_time"] == pytest.approx(50.0 / 40.0)
    assert suite["suite"]["scenarios"] == {"total": 3, "solvable": 2, "unsolvable": 1, "unknown": 0}
    assert suite["per_map"]["wing"]["solvable"]["strategies"]["pred"]["ratio_to_full"]["mission_time"] == 2.0
    assert (tmp_path / "wing" / "results.csv").exists() and (
        tmp_path / "rooms" / "fig5_unsolvable.png"
    ).exists()
    assert json.loads((tmp_path / "summary.json").read_text())["maps"] == ["wing", "rooms"]
    table = deploy.bench.maps_table_text(suite).splitlines()
    assert table[1].split() == ["wing", "1/1", "1/1", "1/1", "2.00", "1.50", "-", "-"]
    assert table[3].split()[:2] == ["suite", "2/3"] and table[3].split()[-2:] == ["1/1", "1/1"]


@pytest.mark.e2e
def test_a_killed_bench_leaves_no_worker_running(tmp_path):
    """SIGTERM to `relink bench paper` while its workers run trials: they end within seconds
    instead of running their trials out for nobody."""
    run = start("bench", "paper", "--trials", "6", "--jobs", "2", "--out", str(tmp_path / "b"))
    try:
        deadline, workers = time.monotonic() + 60, []
        while len(workers) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
            workers = [
                p for p in _children(run.pid) if b"spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes()
            ]
        assert len(workers) == 2, "the workers never started"
        run.send_signal(signal.SIGTERM)
        run.communicate(timeout=30)
        deadline = time.monotonic() + 10
        while any(Path(f"/proc/{p}").exists() for p in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [p for p in workers if Path(f"/proc/{p}").exists()]
    finally:
        if run.poll() is None:
            run.kill()


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
        except OSError:
            continue
    return out
