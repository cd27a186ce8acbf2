"""Human-facing output of a run: the summary, the run directory and the trial figure."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from protocol.config import RunConfig
from protocol.grid import OccupancyGrid
from protocol.results import TrialResult
from world_sim.scenario import Scenario


def summary_text(r: TrialResult) -> str:
    def s(v):
        return "-" if v is None else f"{v:.1f} s"

    lines = [
        f"seed {r.seed}  strategy {r.strategy}  solvable {r.solvable}  ->  {r.status.upper()}",
        f"  mission time {s(r.mission_time_s)}   reconnection {s(r.reconnection_time_s)}   "
        f"distance {r.distance_m:.1f} m   ticks {r.ticks}   wall {r.wall_s:.2f} s",
        f"  groups initial {r.groups.initial}  max {r.groups.max}  final {r.groups.final}",
    ]
    if r.chain:
        lines.append("  chain: base -> " + " -> ".join(f"{c.agent}({c.x:.1f},{c.y:.1f})" for c in r.chain))
    return "\n".join(lines)


def write_run(out: Path, config: RunConfig, result: TrialResult, trace) -> None:
    from deploy.inproc import trial_world
    from deploy.trials import generate

    out.mkdir(parents=True, exist_ok=True)
    (out / "result.json").write_text(json.dumps(result.as_json(), indent=2) + "\n")
    (out / "config.json").write_text(config.model_dump_json(indent=2) + "\n")
    scenario = generate(trial_world(config), config)
    scenario.save(out / "scenario.relink")
    np.savez_compressed(out / "trace.npz", positions=np.asarray(trace.positions, dtype=np.float64))
    draw_trial(scenario, result, np.asarray(trace.positions), out / "trial.png")


def plot_seed(config: RunConfig, out: Path) -> Path:
    from deploy.inproc import Trace, run_trial, trial_world
    from deploy.trials import generate

    scenario = generate(trial_world(config), config)
    trace = Trace()
    result = run_trial(config, scenario=scenario, trace=trace)
    return draw_trial(scenario, result, np.asarray(trace.positions), out)


def plot_run_dir(run: Path, out: Path | None) -> Path:
    try:
        result = TrialResult.model_validate_json((run / "result.json").read_text())
        positions = np.load(run / "trace.npz")["positions"]
    except FileNotFoundError as exc:
        raise FileNotFoundError(f"{run}: not a run directory ({Path(exc.filename).name} missing)") from None
    scenario = Scenario.load(run / "scenario.relink")
    return draw_trial(scenario, result, positions, out or run / "trial.png")


def draw_trial(scenario: Scenario, result: TrialResult, positions: np.ndarray, out: Path) -> Path:
    w = scenario.world
    return draw(w.prior, scenario.final_truth, w.base, w.goal, result, positions, out)


def draw(
    prior: OccupancyGrid,
    truth: OccupancyGrid,
    base: tuple[float, float],
    goal: tuple[float, float],
    result: TrialResult,
    positions: np.ndarray,
    out: Path,
) -> Path:
    """Map, changes, trajectories and final chain, like the paper's Fig. 3."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ext = (prior.origin[0], prior.origin[0] + prior.width, prior.origin[1], prior.origin[1] + prior.height)
    img = np.ones((*prior.shape, 3))
    img[prior.occupied & truth.occupied] = (0.15, 0.15, 0.15)
    img[~prior.occupied & truth.occupied] = (0.85, 0.1, 0.1)  # appeared: closures, obstacles
    img[prior.occupied & ~truth.occupied] = (0.55, 0.85, 0.55)  # disappeared: openings
    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    ax.imshow(img, origin="lower", extent=ext, interpolation="nearest")
    cmap = plt.get_cmap("tab10")
    if positions.size:
        for i in range(positions.shape[1]):
            p = positions[:, i, :]
            ax.plot(p[:, 0], p[:, 1], "-", color=cmap(i % 10), lw=1.5, label=f"agent {i}")
            ax.plot(p[0, 0], p[0, 1], "o", color=cmap(i % 10), ms=5)
            ax.plot(p[-1, 0], p[-1, 1], "s", color=cmap(i % 10), ms=6, mec="k")
    if result.chain:
        xs = [base[0]] + [c.x for c in result.chain]
        ys = [base[1]] + [c.y for c in result.chain]
        ax.plot(xs, ys, "-", color="red", lw=2.5, alpha=0.8, label="final chain")
    ax.plot(*base, "^", color="navy", ms=12, label="base")
    ax.plot(*goal, "*", color="gold", mec="k", ms=16, label="goal")
    t = "-" if result.mission_time_s is None else f"{result.mission_time_s:.1f} s"
    ax.set_title(
        f"{result.strategy}, seed {result.seed}: {result.status} (mission {t}, {result.distance_m:.0f} m)"
    )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper left", fontsize=7, ncol=2, framealpha=0.85)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def draw_map(world, out: Path) -> Path:
    """The prior map with its doors outlined (green open, red closed) and named, base and goal:
    to check the doorways found in a map_server image before a study runs on it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    g = world.prior
    ext = (g.origin[0], g.origin[0] + g.width, g.origin[1], g.origin[1] + g.height)
    fig, ax = plt.subplots(figsize=(7, 7 * g.height / g.width + 0.6), dpi=110)
    ax.imshow(np.where(g.occupied, 0.15, 1.0), cmap="gray", vmin=0, vmax=1, origin="lower", extent=ext)
    for d in world.doors:
        colour = (0.1, 0.6, 0.1) if d.open else (0.85, 0.1, 0.1)
        x, y, w, h = d.rect
        ax.add_patch(Rectangle((x, y), w, h, fill=True, alpha=0.6, color=colour, lw=0))
        ax.annotate(d.name, (x + w / 2, y + h / 2), fontsize=5, ha="center", va="center", color=colour)
    ax.plot(*world.base, "^", color="navy", ms=10, label="base")
    ax.plot(*world.goal, "*", color="gold", mec="k", ms=14, label="goal")
    shut = sum(not d.open for d in world.doors)
    ax.set_title(f"{world.name}: {len(world.doors)} doors ({len(world.doors) - shut} open, {shut} closed)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
