"""`relink scenario export`: a trial's maps and team as .npz, so anyone can check a result
against the true map without relink, and its maps as map_server PGM + YAML, so a ROS tool
can open them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deploy.inproc import trial_world
from deploy.trials import generate
from protocol.config import RunConfig
from world_sim.mapserver import save_grid
from world_sim.scenario import Scenario


def scenario_arrays(scenario: Scenario, config: RunConfig) -> dict[str, np.ndarray]:
    w = scenario.world
    prior = w.prior
    return {
        "prior": prior.occupied.astype(np.uint8),
        "truth": scenario.final_truth.occupied.astype(np.uint8),
        "resolution": np.float64(prior.resolution),
        "origin": np.asarray(prior.origin, dtype=np.float64),
        "base": np.asarray(w.base, dtype=np.float64),
        "goal": np.asarray(w.goal, dtype=np.float64),
        "agents": np.asarray(scenario.agents, dtype=np.float64).reshape(-1, 2),
        "c_range": np.float64(config.team.c_range),
        "v_range": np.float64(config.team.v_range),
        "seed": np.int64(scenario.seed if scenario.seed is not None else -1),
    }


def export_npz(config: RunConfig, out: Path, scenario: Scenario | None = None) -> Scenario:
    scenario = scenario or generate(trial_world(config), config)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "wb") as fh:
        np.savez_compressed(fh, **scenario_arrays(scenario, config))
    return scenario


def export_map_server(config: RunConfig, out: Path, scenario: Scenario | None = None) -> list[Path]:
    """DIR/prior.yaml and DIR/truth.yaml, each with its PGM: the map the team knows at the
    start and the true one (doors changed, obstacles dropped), both with the trial's base
    and goal."""
    scenario = scenario or generate(trial_world(config), config)
    out.mkdir(parents=True, exist_ok=True)
    w = scenario.world
    written = []
    for name, grid in (("prior", w.prior), ("truth", scenario.final_truth)):
        save_grid(grid, f"{w.name}-{name}", w.base, w.goal, out / f"{name}.yaml")
        written.append(out / f"{name}.yaml")
    return written
