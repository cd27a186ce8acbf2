"""The `relink` command line, run as a user runs it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from procs import free_endpoint, relink, start

pytestmark = pytest.mark.e2e  # every test runs the CLI as a subprocess

RESULT_FIELDS = [
    "seed", "strategy", "solvable", "status", "mission_time_s", "reconnection_time_s",
    "distance_m", "groups", "chain", "ticks", "wall_s",
]  # fmt: skip


def test_run_json_prints_one_object_with_the_result_fields():
    p = relink("run", "--inproc", "--strategy", "full", "--seed", "8", "--json")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 1
    r = json.loads(lines[0])
    assert list(r) == RESULT_FIELDS
    assert r["status"] == "success" and r["seed"] == 8 and r["strategy"] == "full"
    assert set(r["groups"]) == {"initial", "max", "final"}
    assert all(set(c) == {"agent", "x", "y"} for c in r["chain"])


def test_run_plans_on_the_field_engine_asked_for():
    """`--fields fast` reaches the robots (the trial itself is made on skfmm either way)."""
    for backend in ("skfmm", "fast"):
        p = relink("run", "--inproc", "--strategy", "full", "--seed", "8", "--fields", backend, "--json")
        assert p.returncode == 0, p.stderr
        assert json.loads(p.stdout)["status"] == "success"
    p = relink("run", "--inproc", "--fields", "fmm")
    assert p.returncode == 2 and "--fields: invalid choice: 'fmm'" in p.stderr


def test_scenario_export_writes_the_documented_arrays(tmp_path):
    out = tmp_path / "s.npz"
    p = relink("scenario", "export", "--seed", "3", "--out", str(out))
    assert p.returncode == 0, p.stderr
    z = np.load(out)
    assert set(z.files) >= {
        "prior",
        "truth",
        "resolution",
        "origin",
        "base",
        "goal",
        "agents",
        "c_range",
        "v_range",
    }
    assert z["prior"].dtype == np.uint8 and z["truth"].shape == z["prior"].shape == (200, 200)
    assert z["agents"].shape == (7, 2) and float(z["c_range"]) == 30.0
    assert (z["prior"] != z["truth"]).any()


def test_scenario_export_writes_map_server_maps_that_load_back_as_the_trials_maps(tmp_path):
    from world_sim.maps import load_map

    out = tmp_path / "ms"
    p = relink(
        "scenario", "export", "--seed", "3", "--out", str(tmp_path / "s.npz"), "--map-server", str(out)
    )
    assert p.returncode == 0, p.stderr
    z = np.load(tmp_path / "s.npz")
    for name in ("prior", "truth"):
        assert (out / f"{name}.pgm").read_bytes()[:2] == b"P5"
        w = load_map(out / f"{name}.yaml")  # base and goal from its own keys
        assert (w.prior.occupied == z[name].astype(bool)).all()
        assert w.base == tuple(z["base"]) and w.goal == tuple(z["goal"])


def test_run_out_writes_a_run_directory_that_plot_redraws(tmp_path):
    run = tmp_path / "run"
    p = relink("run", "--inproc", "--strategy", "full", "--seed", "8", "--out", str(run))
    assert p.returncode == 0, p.stderr
    for name in ("result.json", "trace.npz", "scenario.relink", "trial.png", "config.json"):
        assert (run / name).stat().st_size > 0
    fig = tmp_path / "again.png"
    p = relink("plot", "--run", str(run), "--out", str(fig))
    assert p.returncode == 0, p.stderr
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "args, says",
    [
        (["run", "--inproc", "--map", "no-such-map"], "no-such-map"),
        (["run", "--inproc", "--agents", "0"], "--agents"),
        (["run", "--inproc", "--seed", "-1"], "seed"),
        (["plot", "--run", "/nonexistent/run"], "not a run directory"),
        (["run", "--inproc", "--base", "0.2", "0.2"], "base"),
        (["run", "--inproc", "--loss", "1.5"], "--loss 1.5"),
        (["run", "--inproc", "--hang", "0"], "--hang 0.0: give a positive number"),
        (["world", "--config", "/nonexistent/config.json"], "/nonexistent/config.json: cannot read"),
        (["secrets", "/proc/no/such"], "/proc/no/such: cannot write credentials"),
        (["router", "--acl", "/nonexistent/acl.json"], "--acl /nonexistent/acl.json: cannot read"),
        (["monitor", "--credentials", "/nonexistent/m.cred"], "/nonexistent/m.cred: cannot read credentials"),
        (["faults", "run", "/nonexistent/t.yaml"], "/nonexistent/t.yaml"),
        (["run", "--zenoh-config", "/nonexistent/z.json5"], "ZENOH_CONFIG=/nonexistent/z.json5: not a Zenoh"),
        (["run", "--connect", "tcp/127.0.0.1:9"], "--connect tcp/127.0.0.1:9: a router relink did not start"),
        (["bench", "maps", "--base", "1", "1", "--out", "/tmp/x"], "--base and --goal are one map's points"),
        (["bench", "maps", "--maps", "wing", "nowhere.yaml", "--out", "/tmp/x"], "nowhere.yaml: no such map"),
        (["maps", "office", "no-such-map"], "unknown map 'no-such-map'"),
    ],
)
def test_bad_input_gets_one_line_and_exit_status_2(args, says):
    p = relink(*args)
    assert p.returncode == 2
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and says in err[0], p.stderr
    assert "Traceback" not in p.stderr


def test_a_malformed_world_file_is_named_in_the_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: x\nsize: [10, 10]\nresolution: 0.5\nbase: [1, 1]\ngoal: [8, 8]\nwalls: []\ncolour: red\n"
    )
    p = relink("run", "--inproc", "--map", str(bad))
    assert p.returncode == 2 and "bad.yaml" in p.stderr and "colour" in p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize(
    "text, says",
    [
        ('{"seed": -1}', "cfg.json: seed: Input should be greater than or equal to 0"),
        ('{"team": {"n_agents": 0}}', "cfg.json: team.n_agents:"),
        ('{"radio": {"loss": 2}}', "cfg.json: radio.loss:"),
        ("{", "cfg.json: (top level):"),
    ],
)
def test_a_bad_configuration_file_names_the_file_and_field(tmp_path, text, says):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(text)
    p = relink("world", "--config", str(cfg))
    assert p.returncode == 2 and says in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr


@pytest.mark.parametrize(
    "text, says",
    [
        ("faults:\n  - {t: -1, kind: door-close}\n", "t.yaml:2: faults[0].t"),
        ("faults: [\n", "t.yaml:2: YAML syntax error"),
        ("faults:\n  - {t: 1, kind: explode}\n", "t.yaml:2: faults[0].kind: unknown fault 'explode'"),
    ],
)
def test_a_bad_fault_timeline_names_the_line(tmp_path, text, says):
    t = tmp_path / "t.yaml"
    t.write_text(text)
    p = relink("faults", "run", str(t), "--connect", "tcp/127.0.0.1:1")
    assert p.returncode == 2 and says in p.stderr, p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("command", [["run", "--seed", "8"], ["router"]])
def test_a_port_in_use_gets_one_line_that_names_it_at_once(command):
    """Another process listens on the port (another run's router, say): no router is started
    beside it, no client waits for it; one line, exit 2, within seconds."""
    import socket
    import time

    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        t = time.perf_counter()
        p = relink(*command, "--listen", f"tcp/127.0.0.1:{port}", timeout=60)
        took = time.perf_counter() - t
    err = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(err) == 1, p.stderr
    assert f"port {port} is in use" in err[0] and "Traceback" not in p.stderr
    assert took < 5


def test_a_map_server_map_runs_with_base_and_goal_from_the_flags(tmp_path):
    """A ROS map_server PGM + YAML without doors, base or goal: --base and --goal are taken, and
    its trials drop obstacles only, which the run says once."""
    from world_sim.mapserver import write_pgm

    img = np.full((80, 80), 254, dtype=np.uint8)  # 40 m x 40 m at 0.5 m, walled round
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    write_pgm(tmp_path / "room.pgm", img)
    (tmp_path / "room.yaml").write_text(
        "image: room.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    args = ("run", "--inproc", "--map", str(tmp_path / "room.yaml"), "--base", "3", "3", "--goal", "35", "35")
    p = relink(*args, "--strategy", "full", "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["status"] == "success"
    assert "has doors for 0 of a trial's 3 closures and 0 of its 5 openings" in p.stderr
    p = relink("run", "--inproc", "--map", str(tmp_path / "room.yaml"))
    hint = "add `base: [x, y]` (metres) to the YAML or its sidecar room.relink.yaml, or give --base X Y"
    assert p.returncode == 2 and hint in p.stderr


def test_a_floor_plan_as_a_map_server_map_gives_trials_with_doors(tmp_path):
    """The office floor as ROS map_server files, as a user would bring it: `relink maps --doors`
    lists the doorways found, a sidecar closes five of them, and a trial makes all its
    closures and openings (no note that it drops some)."""
    from world_sim.maps import load_map
    from world_sim.mapserver import save_map_server

    path = tmp_path / "floor.yaml"
    save_map_server(load_map("office"), path)
    p = relink("maps", str(path), "--doors", "--plot", str(tmp_path / "floor.png"))
    assert p.returncode == 0, p.stderr
    assert "27 doors (27 open, 0 closed), 27 of them found in the image" in p.stdout
    assert "  - {name: doorway-1, rect: [40, 8, 1, 3], open: true}" in p.stdout.splitlines()
    assert (tmp_path / "floor.png").stat().st_size > 10_000
    closed = ", ".join(f"doorway-{i}" for i in (1, 5, 12, 16, 20))
    (tmp_path / "floor.relink.yaml").write_text(f"closed: [{closed}]\n")
    p = relink("run", "--inproc", "--map", str(path), "--seed", "3", "--strategy", "full", "--json")
    assert p.returncode == 0, p.stderr
    result = json.loads(p.stdout)
    assert result["solvable"] and result["status"] == "success" and "note" not in p.stderr
    p = relink("scenario", "export", "--map", str(path), "--out", str(tmp_path / "t.npz"))
    changes = np.load(tmp_path / "t.npz")
    prior, truth = changes["prior"].astype(bool), changes["truth"].astype(bool)
    assert p.returncode == 0 and (prior & ~truth).any() and (~prior & truth).any()  # opened, closed


def test_a_run_takes_the_sites_zenoh_configuration_and_a_log_level(tmp_path):
    """Every process of the run opens its session over the site's file (a lease of its own
    here), and logs at the level asked for: no INFO lines at --log-level warning."""
    site = tmp_path / "site.json5"
    site.write_text("{ transport: { link: { tx: { lease: 4000 } } } }")
    out = tmp_path / "run"
    p = relink("run", "--seed", "8", "--strategy", "full", "--listen", free_endpoint(), "--json",
               "--zenoh-config", str(site), "--log-level", "warning", "--out", str(out))  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["status"] == "success"
    logs = {f.name: f.read_text() for f in (out / "logs").glob("*.log")}
    assert {"world.log", "radio.log", "base.log", "agent-0.log"} <= set(logs)
    assert not [name for name, text in logs.items() if " INFO: " in text]


def test_a_run_joins_a_router_already_running_and_leaves_it_running():
    ep = free_endpoint()
    router = start("router", "--listen", ep)
    try:
        p = relink("run", "--seed", "8", "--strategy", "full", "--connect", ep, "--insecure", "--json")
        assert p.returncode == 0, p.stderr
        assert json.loads(p.stdout)["status"] == "success"
        assert router.poll() is None  # not this run's to stop
    finally:
        router.terminate()
        router.communicate(timeout=30)
