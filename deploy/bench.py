"""`relink bench paper`: the paper's Sect. 5 experiment (DESIGN sections 7 and 8).

Every trial seed is run with every strategy; the rows go to `results.csv`, their aggregate to
`summary.json`, and the figures of the paper's Fig. 4 (solvable scenarios) and Fig. 5 (unsolvable) to
PNG. The file is in three parts kept apart on purpose:

- rows and aggregation: pure functions over plain dicts, testable on hand-made rows without a trial;
- the runner: worker processes (spawn, never fork: the parent may hold threads, e.g. rich's refresher,
  and fork would copy them mid-state) and progress on stderr;
- the report: figures and the stdout table, drawn from the summary alone, so they can be redrawn.

Our map is not the paper's, so the numbers to compare are the ratios to Full on the same scenarios.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Future
from pathlib import Path

from protocol.config import STRATEGIES, RunConfig

COLUMNS: tuple[str, ...] = (
    "seed", "strategy", "solvable", "status", "mission_time_s", "reconnection_time_s", "distance_m",
    "groups_initial", "groups_max", "groups_final", "ticks", "wall_s",
)  # fmt: skip
STATUSES: tuple[str, ...] = ("success", "infeasible", "timeout", "error")
NOT_BUILT = "not built yet"  # the wording of agent.strategies.make_strategy for a strategy still to come

# DESIGN section 7: the paper's results (7 agents, 100 trials, its own map). Full's mean distance is not
# given; the distance ratios are the paper's "+57 %" and "+187 %" over Full.
PAPER: dict = {
    "trials": 100,
    "solvable": 48,
    "solvable_scenarios": {
        "full": {
            "mission_time_mean": 32.91, "mission_time_max": 57.66, "ratio_time": 1.0, "ratio_distance": 1.0,
        },
        "search": {
            "mission_time_mean": 111.9, "distance_mean": 647.4, "distance_max": 1029.0,
            "ratio_time": 3.40, "ratio_distance": 2.87,
        },
        "pred": {
            "mission_time_mean": 50.42, "mission_time_max": 130.3,
            "distance_mean": 353.8, "distance_max": 956.0,
            "ratio_time": 1.53, "ratio_distance": 1.57,
        },
    },
    "unsolvable_scenarios": {
        "search": {"groups_final_mean": 1.12, "end_time_mean": 80.84},
        "pred": {"groups_final_mean": 1.35, "end_time_mean": 60.99},
    },
}  # fmt: skip


class BenchInputError(ValueError):
    """A bench option the user has to fix (the CLI turns it into its one-line error, exit 2)."""


# ---------------------------------------------------------------- rows and aggregation (pure)


def parse_strategies(text: str) -> list[str]:
    """`full,search,pred` -> the distinct names in the project's order, so files compare across runs."""
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise BenchInputError("--strategies: give at least one of " + ", ".join(STRATEGIES))
    for n in names:
        if n not in STRATEGIES:
            raise BenchInputError(
                f"--strategies: unknown strategy {n!r} (choose from {', '.join(STRATEGIES)})"
            )
    return [s for s in STRATEGIES if s in names]


def check_options(trials: int, seed: int, jobs: int | None, out: Path) -> None:
    """Refuse what would fail later, before any worker starts."""
    if trials < 1:
        raise BenchInputError(f"--trials {trials}: must be at least 1")
    if seed < 0:
        raise BenchInputError(f"--seed {seed}: must be at least 0")
    if jobs is not None and jobs < 1:
        raise BenchInputError(f"--jobs {jobs}: must be at least 1")
    if out.exists() and not out.is_dir():
        raise BenchInputError(f"--out {out}: is a file, not a directory")


def _round(v: float | None, digits: int = 4) -> float | None:
    return None if v is None else round(float(v), digits)


def row_of(result) -> dict:
    """One CSV row from a TrialResult: groups flattened, float noise of tick sums rounded off."""
    return {
        "seed": result.seed,
        "strategy": result.strategy,
        "solvable": result.solvable,
        "status": result.status,
        "mission_time_s": _round(result.mission_time_s),
        "reconnection_time_s": _round(result.reconnection_time_s),
        "distance_m": _round(result.distance_m),
        "groups_initial": result.groups.initial,
        "groups_max": result.groups.max,
        "groups_final": result.groups.final,
        "ticks": result.ticks,
        "wall_s": _round(result.wall_s, 3),
    }


def error_row(seed: int, strategy: str, solvable: bool | None, wall_s: float | None = None) -> dict:
    """A run that raised: kept as a row so a failure is visible in the results, not silently missing."""
    row = dict.fromkeys(COLUMNS)
    row.update(seed=seed, strategy=strategy, solvable=solvable, status="error", wall_s=_round(wall_s, 3))
    return row


def sort_rows(rows: Iterable[dict]) -> list[dict]:
    order = {s: i for i, s in enumerate(STRATEGIES)}
    return sorted(rows, key=lambda r: (r["seed"], order.get(r["strategy"], len(order))))


def scenario_solvable(rows: Iterable[dict]) -> dict[int, bool | None]:
    """Solvability is a property of the scenario (the seed), not of the strategy: an error row borrows
    it from another strategy's row of the same seed."""
    out: dict[int, bool | None] = {}
    for r in rows:
        if out.get(r["seed"]) is None:
            out[r["seed"]] = r["solvable"]
    return out


def end_time(row: dict, dt: float) -> float | None:
    """When the run ended, from ticks * dt: mission time is null on an unsolvable scenario, so this is its
    "time". The world stamps `infeasible` at the start of the tick whose commands concluded (the step then
    counts that tick), so an infeasible run ended one dt before ticks * dt: t = 0 for one concluded at once.
    """
    if row["ticks"] is None:
        return None
    ticks = row["ticks"] - 1 if row["status"] == "infeasible" else row["ticks"]
    return _round(max(ticks, 0) * dt)


def stats(values: Iterable[float | None]) -> dict:
    """n, min, mean, max over the values that exist (nulls left out; all null when there are none)."""
    v = [float(x) for x in values if x is not None]
    if not v:
        return {"n": 0, "min": None, "mean": None, "max": None}
    return {"n": len(v), "min": min(v), "mean": math.fsum(v) / len(v), "max": max(v)}


def paired_ratio(mine: dict[int, float | None], full: dict[int, float | None]) -> tuple[float | None, int]:
    """mean(mine) / mean(full) over the seeds where both have a value: the paper's comparison on the same
    scenarios. None without pairs or when Full's mean is 0 (e.g. Full ends unsolvable runs at t = 0)."""
    seeds = sorted(s for s in mine if mine[s] is not None and full.get(s) is not None)
    if not seeds:
        return None, 0
    den = math.fsum(full[s] for s in seeds)
    if den <= 0:
        return None, len(seeds)
    return math.fsum(mine[s] for s in seeds) / den, len(seeds)


def _mission(r: dict) -> float | None:
    return r["mission_time_s"] if r["status"] == "success" else None


def _section(rows: list[dict], strategies: Sequence[str], dt: float, solvable: bool) -> dict:
    """Per-strategy aggregate of one kind of scenario; rows are already of that kind."""
    by = {s: [r for r in rows if r["strategy"] == s] for s in strategies}
    ok = {s: [r for r in by[s] if r["status"] != "error"] for s in strategies}
    first: dict[int, dict] = {}
    for r in rows:
        if r["status"] != "error":
            first.setdefault(r["seed"], r)
    if solvable:
        time_key, time_of = "mission_time", _mission
    else:
        time_key, time_of = "end_time", lambda r: end_time(r, dt)
    full_time = {r["seed"]: time_of(r) for r in ok.get("full", [])}
    full_dist = {r["seed"]: r["distance_m"] for r in ok.get("full", [])}
    paper = PAPER["solvable_scenarios" if solvable else "unsolvable_scenarios"]
    out: dict = {
        "scenarios": len({r["seed"] for r in rows}),
        "groups_initial": stats(r["groups_initial"] for r in first.values()),  # one value per scenario
        "strategies": {},
    }
    for s in strategies:
        if not by[s]:
            continue
        tr, tn = paired_ratio({r["seed"]: time_of(r) for r in ok[s]}, full_time) if full_time else (None, 0)
        dr, dn = (
            paired_ratio({r["seed"]: r["distance_m"] for r in ok[s]}, full_dist) if full_dist else (None, 0)
        )
        entry = {
            "n": len(by[s]),
            "status": {k: sum(r["status"] == k for r in by[s]) for k in STATUSES},
            "mission_time_s": stats(_mission(r) for r in ok[s]),
            "reconnection_time_s": stats(r["reconnection_time_s"] for r in ok[s]),
            "distance_m": stats(r["distance_m"] for r in ok[s]),
            "groups_initial": stats(r["groups_initial"] for r in ok[s]),
            "groups_max": stats(r["groups_max"] for r in ok[s]),
            "groups_final": stats(r["groups_final"] for r in ok[s]),
        }
        if not solvable:
            entry["end_time_s"] = stats(end_time(r, dt) for r in ok[s])
        entry["ratio_to_full"] = {time_key: tr, f"{time_key}_pairs": tn, "distance": dr, "distance_pairs": dn}
        entry["paper"] = paper.get(s, {})
        out["strategies"][s] = entry
    return out


def summarize(rows: Sequence[dict], strategies: Sequence[str], dt: float) -> dict:
    """rows -> summary.json's content (without the run's timing, which the runner adds)."""
    kind = scenario_solvable(rows)
    seeds = sorted(kind)
    return {
        "seeds": seeds,
        "strategies": list(strategies),
        "dt": dt,
        "scenarios": {
            "total": len(seeds),
            "solvable": sum(v is True for v in kind.values()),
            "unsolvable": sum(v is False for v in kind.values()),
            "unknown": sum(v is None for v in kind.values()),
        },
        "solvable": _section([r for r in rows if kind[r["seed"]] is True], strategies, dt, True),
        "unsolvable": _section([r for r in rows if kind[r["seed"]] is False], strategies, dt, False),
        "paper": PAPER,
    }


def write_csv(rows: Iterable[dict], path: Path) -> None:
    """Empty cell for null, true/false like the JSON."""

    def cell(v):
        if v is None:
            return ""
        if isinstance(v, bool):
            return "true" if v else "false"
        return v

    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in sort_rows(rows):
            w.writerow([cell(r[c]) for c in COLUMNS])


# ---------------------------------------------------------------- the runner


_WORKER: dict = {}  # what a worker process keeps between its trials


def run_one(config: RunConfig) -> tuple[str, dict | None, str]:
    """One (seed, strategy) in a worker: ("ok", row, ""), ("not-built", None, why) or ("error", row, why).

    Exceptions become values here, so one bad trial cannot take the pool or the benchmark down."""
    from deploy.inproc import run_trial

    start = time.perf_counter()
    try:
        # the worker's fields, kept from trial to trial: those of the prior map serve every seed
        return "ok", row_of(run_trial(config, fields=_WORKER.setdefault("fields", {}))), ""
    except NotImplementedError as exc:
        if NOT_BUILT in str(exc):
            return "not-built", None, str(exc)
        err = exc
    except Exception as exc:  # noqa: BLE001 - any failure of a trial is recorded, not raised
        err = exc
    wall = time.perf_counter() - start
    why = f"{type(err).__name__}: {err}".splitlines()[0]
    return "error", error_row(config.seed, config.strategy, _solvable_or_none(config), wall), why


def _solvable_or_none(config: RunConfig) -> bool | None:
    """Classify a failed run's scenario anyway, so its error row lands in the right half of the summary."""
    try:
        from deploy.inproc import trial_world
        from deploy.trials import generate, solvable

        return solvable(generate(trial_world(config), config), config)
    except Exception:  # noqa: BLE001 - unknown is an honest answer
        return None


def _quiet_worker(parent: int) -> None:
    """Workers ignore Ctrl-C: the parent alone handles it (and ends them), so one interrupt gives one
    message instead of a traceback per worker. A worker whose parent is gone (killed) ends too:
    nothing else would, and it would run its trials out for nobody."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def orphaned() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=orphaned, name="parent watch", daemon=True).start()


class BenchProgress:
    """Trials done / total on stderr: a rich bar on a terminal, else a plain line every ~10 %."""

    def __init__(self, total: int, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.total, self.done, self.start = total, 0, time.perf_counter()
        self._next_pct = 10
        self._bar = None

    def __enter__(self) -> BenchProgress:
        if self.stream.isatty():
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(
                TextColumn("[bold]bench paper"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("trials"),
                TimeElapsedColumn(),
                TextColumn("eta"),
                TimeRemainingColumn(),
                console=Console(file=self.stream),
                transient=True,
            )
            self._bar.__enter__()
            self._task = self._bar.add_task("bench", total=self.total)
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def note(self, line: str) -> None:
        """A message that must not break the bar."""
        if self._bar is not None:
            self._bar.console.print(line, markup=False, highlight=False)
        else:
            print(line, file=self.stream, flush=True)

    def set_total(self, total: int) -> None:
        self.total = total
        if self._bar is not None:
            self._bar.update(self._task, total=total, completed=self.done)

    def advance(self) -> None:
        self.done += 1
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done)
            return
        pct = 100 * self.done / max(self.total, 1)
        if pct >= self._next_pct or self.done == self.total:
            while self._next_pct <= pct:
                self._next_pct += 10
            el = time.perf_counter() - self.start
            eta = el / self.done * (self.total - self.done)
            print(
                f"bench: {self.done}/{self.total} trials ({pct:.0f} %), elapsed {el:.0f} s, eta {eta:.0f} s",
                file=self.stream,
                flush=True,
            )


def run_bench(
    base: RunConfig,
    seeds: Sequence[int],
    strategies: Sequence[str],
    jobs: int,
    progress: BenchProgress | None = None,
    note: Callable[[str], None] | None = None,
    worker: Callable[[RunConfig], tuple[str, dict | None, str]] = run_one,
) -> tuple[list[dict], list[str]]:
    """Run every seed with every strategy in `jobs` spawned worker processes.

    Returns (rows, skipped strategies). A strategy whose trials say "not built yet" is skipped whole:
    its pending trials are cancelled and nothing of it is recorded. `worker` (a module-level function,
    so spawn can import it) is there for tests."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    note = note or (lambda line: print(line, file=sys.stderr, flush=True))
    tasks = [(seed, s) for seed in seeds for s in strategies]  # seed-major: each strategy is tried early
    rows: list[dict] = []
    skipped: list[str] = []
    dump = base.model_dump()
    ctx = multiprocessing.get_context("spawn")
    n_workers = max(1, min(jobs, len(tasks)))
    with ProcessPoolExecutor(
        max_workers=n_workers, mp_context=ctx, initializer=_quiet_worker, initargs=(os.getpid(),)
    ) as pool:
        futures: dict[Future, tuple[int, str]] = {
            pool.submit(worker, RunConfig(**{**dump, "seed": seed, "strategy": s})): (seed, s)
            for seed, s in tasks
        }
        try:
            for fut in as_completed(futures):
                seed, s = futures[fut]
                if fut.cancelled() or s in skipped:
                    continue
                try:
                    kind, row, why = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. a worker process that died
                    kind, row, why = (
                        "error",
                        error_row(seed, s, None),
                        f"{type(exc).__name__}: {exc}".splitlines()[0],
                    )
                if kind == "not-built":
                    skipped.append(s)
                    for f, (_, s2) in futures.items():
                        if s2 == s:
                            f.cancel()
                    dropped = sum(r["strategy"] == s for r in rows)
                    rows = [r for r in rows if r["strategy"] != s]
                    note(f"relink: note: strategy {s} is not built yet; skipped")
                    if progress is not None:
                        progress.done -= dropped
                        progress.set_total(progress.total - len(seeds))
                    continue
                if kind == "error":
                    note(f"relink: warning: seed {seed} strategy {s} failed: {why}")
                rows.append(row)
                if progress is not None:
                    progress.advance()
        except BaseException:  # Ctrl-C included: stop our own workers now rather than finish their trials
            procs = list((getattr(pool, "_processes", None) or {}).values())  # shutdown() forgets them
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.terminate()
            raise
    return sort_rows(rows), skipped


# ---------------------------------------------------------------- the report

_BAR_COLOURS = {"min": "#9ecae1", "mean": "#3182bd", "max": "#08306b"}


def _bars(ax, groups: list[tuple[str, dict]], ylabel: str, title: str) -> None:
    """Min, mean and max bars per category, like the paper's Fig. 4 and 5; a note where there is no data."""
    groups = [(label, st) for label, st in groups if st and st.get("n")]
    ax.set_title(title, fontsize=10, loc="left")
    ax.set_ylabel(ylabel)
    if not groups:
        ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes, color="0.4")
        ax.set_xticks([])
        ax.set_yticks([])
        return
    width = 0.26
    top = max(st["max"] for _, st in groups) or 1.0
    for j, key in enumerate(("min", "mean", "max")):
        xs = [i + (j - 1) * width for i in range(len(groups))]
        vals = [st[key] for _, st in groups]
        ax.bar(xs, vals, width, color=_BAR_COLOURS[key], label=key, edgecolor="white", linewidth=0.5)
        for x, v in zip(xs, vals, strict=True):
            if top >= 100 or float(v).is_integer():
                txt = f"{v:.0f}"
            else:
                txt = f"{v:.1f}" if top >= 10 else f"{v:.2f}"
            ax.text(x, v + 0.01 * top, txt, ha="center", va="bottom", fontsize=7)
    ax.set_xticks(range(len(groups)))
    ax.set_xticklabels([f"{label}\n(n={st['n']})" for label, st in groups], fontsize=8)
    ax.set_ylim(0, top * 1.12)
    half = max(len(groups), 3) / 2  # room for three categories, so bar widths match across panels
    ax.set_xlim((len(groups) - 1) / 2 - half, (len(groups) - 1) / 2 + half)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)


def _figure(panels, suptitle: str, out: Path, ncols: int) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nrows = math.ceil(len(panels) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 4.3 * nrows), dpi=110, squeeze=False)
    for ax, (groups, ylabel, title) in zip(axes.flat, panels, strict=False):
        _bars(ax, groups, ylabel, title)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    handles = [matplotlib.patches.Patch(color=c, label=k) for k, c in _BAR_COLOURS.items()]
    fig.legend(handles=handles, loc="upper right", ncol=3, fontsize=9, frameon=False)
    fig.suptitle(suptitle, x=0.02, ha="left", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(out)
    plt.close(fig)
    return out


def plot_fig4(summary: dict, out: Path) -> Path:
    """Solvable scenarios, like the paper's Fig. 4: groups, reconnection time, mission time, distance."""
    sec = summary["solvable"]
    st = sec["strategies"]
    groups = [("initial", sec["groups_initial"])]
    groups += [(f"max {s}", st[s]["groups_max"]) for s in st if s != "full"]
    panels = [
        (groups, "groups", "(a) number of groups"),
        ([(s, st[s]["reconnection_time_s"]) for s in st if s != "full"], "s", "(b) reconnection time"),
        ([(s, st[s]["mission_time_s"]) for s in st], "s", "(c) mission time (successes)"),
        ([(s, st[s]["distance_m"]) for s in st], "m", "(d) travelled distance"),
    ]
    n = summary["scenarios"]
    return _figure(panels, f"Solvable scenarios: {sec['scenarios']} of {n['total']}", out, ncols=2)


def plot_fig5(summary: dict, out: Path) -> Path:
    """Unsolvable scenarios, like the paper's Fig. 5: groups, time to the end of the run, distance."""
    sec = summary["unsolvable"]
    st = sec["strategies"]
    groups = [("initial", sec["groups_initial"])] + [(f"final {s}", st[s]["groups_final"]) for s in st]
    panels = [
        (groups, "groups", "(a) number of groups"),
        ([(s, st[s]["end_time_s"]) for s in st], "s", "(b) time to the end of the run"),
        ([(s, st[s]["distance_m"]) for s in st], "m", "(c) travelled distance"),
    ]
    n = summary["scenarios"]
    return _figure(panels, f"Unsolvable scenarios: {sec['scenarios']} of {n['total']}", out, ncols=3)


def _f(v, fmt: str = ".2f") -> str:
    return "-" if v is None else format(v, fmt)


def _plural(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def table_text(summary: dict) -> str:
    """The stdout table: what to compare with the paper at a glance (ratios to Full, same scenarios)."""
    n = summary["scenarios"]
    p = summary["paper"]
    lines = [
        f"solvable scenarios: {n['solvable']} of {n['total']}   (paper: {p['solvable']} of {p['trials']})"
    ]
    head = (
        f"  {'strategy':<9}{'n':>5}{'success':>9}{'mission s':>11}{'dist m':>9}"
        f"{'time/full':>11}{'dist/full':>11}{'paper t/f':>11}{'paper d/f':>11}"
    )
    lines.append(head)
    for s, e in summary["solvable"]["strategies"].items():
        r, pp = e["ratio_to_full"], e["paper"]
        lines.append(
            f"  {s:<9}{e['n']:>5}{e['status']['success']:>9}{_f(e['mission_time_s']['mean'], '.1f'):>11}"
            f"{_f(e['distance_m']['mean'], '.1f'):>9}{_f(r['mission_time']):>11}{_f(r['distance']):>11}"
            f"{_f(pp.get('ratio_time')):>11}{_f(pp.get('ratio_distance')):>11}"
        )
    lines.append(f"unsolvable scenarios: {n['unsolvable']} of {n['total']}")
    lines.append(
        f"  {'strategy':<9}{'n':>5}{'infeasible':>12}{'timeout':>9}{'final groups':>14}{'end s':>8}"
        f"{'paper groups':>14}{'paper end s':>13}"
    )
    for s, e in summary["unsolvable"]["strategies"].items():
        pp = e["paper"]
        lines.append(
            f"  {s:<9}{e['n']:>5}{e['status']['infeasible']:>12}{e['status']['timeout']:>9}"
            f"{_f(e['groups_final']['mean']):>14}{_f(e['end_time_s']['mean'], '.1f'):>8}"
            f"{_f(pp.get('groups_final_mean')):>14}{_f(pp.get('end_time_mean'), '.1f'):>13}"
        )
    errors = sum(
        e["status"]["error"] for k in ("solvable", "unsolvable") for e in summary[k]["strategies"].values()
    )
    if errors or n["unknown"]:
        lines.append(f"errors: {errors} runs; scenarios of unknown solvability: {n['unknown']}")
    if summary.get("skipped"):
        lines.append("skipped (not built yet): " + ", ".join(summary["skipped"]))
    run = summary.get("run")
    if run:
        lines.append(
            f"{run['runs']} trials ({len(summary['seeds'])} seeds x "
            f"{_plural(len(summary['strategies']), 'strategy', 'strategies')}) "
            f"in {run['wall_s']:.1f} s wall, {run['trials_per_min']:.1f} trials/min, {run['jobs']} jobs"
        )
    return "\n".join(lines)


def bench_paper(
    base: RunConfig,
    trials: int,
    seed: int,
    out: Path,
    jobs: int | None = None,
    strategies: str = ",".join(STRATEGIES),
) -> dict:
    """The whole `relink bench paper`: check, run, write results.csv, summary.json and both figures."""
    return _study(base, trials, seed, out, jobs, strategies)[1]


def _study(base: RunConfig, trials: int, seed: int, out: Path, jobs: int | None, strategies: str):
    """One map's study into `out`: its rows and its summary."""
    names = parse_strategies(strategies)
    check_options(trials, seed, jobs, out)
    jobs = jobs or os.cpu_count() or 1
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(seed, seed + trials))
    start = time.perf_counter()
    with BenchProgress(total=trials * len(names)) as prog:
        rows, skipped = run_bench(base, seeds, names, jobs, progress=prog, note=prog.note)
    wall = time.perf_counter() - start
    built = [s for s in names if s not in skipped]
    if not built:
        raise BenchInputError("no strategy of --strategies is built yet: " + ", ".join(skipped))
    write_csv(rows, out / "results.csv")
    summary = summarize(rows, built, base.dt)
    summary["skipped"] = skipped
    summary["run"] = {
        "runs": len(rows),
        "jobs": min(jobs, max(1, len(seeds) * len(names))),
        "wall_s": round(wall, 3),
        "trials_per_min": round(60.0 * len(rows) / wall, 2) if wall > 0 else None,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_fig4(summary, out / "fig4_solvable.png")
    plot_fig5(summary, out / "fig5_unsolvable.png")
    return rows, summary


SUITE_SEEDS = 1_000_000  # a map's seeds are kept apart from the next map's in the suite's pooled rows


def bench_maps(
    configs: Mapping[str, RunConfig],
    trials: int,
    seed: int,
    out: Path,
    jobs: int | None = None,
    strategies: str = ",".join(STRATEGIES),
    note: Callable[[str], None] = lambda _: None,
) -> dict:
    """`relink bench maps`: the paper's study on every map (its config in `configs`), each into
    out/MAP/ as `bench paper` writes it, and the suite's: every map's trials pooled (a ratio to
    Full over all of them), in out/summary.json."""
    per_map, pooled = {}, []
    for k, (name, config) in enumerate(configs.items()):
        note(f"map {name} ({k + 1} of {len(configs)})")
        rows, per_map[name] = _study(config, trials, seed, out / Path(name).stem, jobs, strategies)
        pooled += [{**r, "seed": k * SUITE_SEEDS + r["seed"]} for r in rows]
    first = next(iter(per_map.values()))
    suite = {
        "maps": list(configs),
        "per_map": per_map,
        "suite": summarize(pooled, first["strategies"], first["dt"]),
    }
    (out / "summary.json").write_text(json.dumps(suite, indent=2) + "\n")
    return suite


def maps_table_text(suite: dict) -> str:
    """One line per map and one for the suite: what the bars are read from."""
    names = suite["suite"]["strategies"]
    others = [s for s in names if s != "full"]
    head = f"  {'map':<11}{'solvable':>9}" + "".join(f"{s + ' ok':>11}" for s in names)
    head += "".join(f"{s + ' t/f':>11}{s + ' d/f':>11}" for s in others)
    head += "".join(f"{s + ' inf':>11}" for s in names)
    lines = [head]
    for name, summary in [*suite["per_map"].items(), ("suite", suite["suite"])]:
        n, sol, uns = (
            summary["scenarios"],
            summary["solvable"]["strategies"],
            summary["unsolvable"]["strategies"],
        )
        line = f"  {name:<11}{str(n['solvable']) + '/' + str(n['total']):>9}"
        line += "".join(f"{_count(sol, s, 'success'):>11}" for s in names)
        for s in others:
            r = sol.get(s, {}).get("ratio_to_full", {})
            line += f"{_f(r.get('mission_time')):>11}{_f(r.get('distance')):>11}"
        line += "".join(f"{_count(uns, s, 'infeasible'):>11}" for s in names)
        lines.append(line)
    return "\n".join(lines)


def _count(section: dict, strategy: str, status: str) -> str:
    e = section.get(strategy)
    return "-" if e is None else f"{e['status'][status]}/{e['n']}"
