"""The fork server: children that are the CLI, their exit status, their command line, and the
fields a forked agent starts with."""

from __future__ import annotations

import signal
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import pytest
from procs import free_endpoint

from deploy.forkserver import ForkServer
from deploy.launcher import Supervisor, node_env


@pytest.fixture
def server():
    s = ForkServer(node_env())
    yield s
    s.close()


def test_a_forked_child_is_the_cli_and_its_exit_status_comes_back(server, tmp_path):
    ok = server.spawn(["maps"], tmp_path / "maps.log", append=False)
    bad = server.spawn(["run", "--seed", "x"], tmp_path / "bad.log", append=False)
    assert ok is not None and bad is not None
    assert ok.wait(timeout=60) == 0
    listed = (tmp_path / "maps.log").read_text().count("office")
    assert listed > 0
    assert bad.wait(timeout=60) == 2  # argparse's usage error, as from `python -m deploy.cli`
    assert "--seed" in (tmp_path / "bad.log").read_text()
    again = server.spawn(["maps"], tmp_path / "maps.log", append=True)
    assert again.wait(timeout=60) == 0
    assert (tmp_path / "maps.log").read_text().count("office") == 2 * listed  # appended


def test_a_forked_child_shows_its_own_command_line_and_dies_by_the_signal_sent(server, tmp_path):
    ep = free_endpoint()
    router = server.spawn(["router", "--listen", ep], tmp_path / "router.log", append=False)
    deadline = time.monotonic() + 60
    while "listening" not in (tmp_path / "router.log").read_text() and time.monotonic() < deadline:
        time.sleep(0.1)
    argv = Path(f"/proc/{router.pid}/cmdline").read_bytes().split(b"\0")
    assert argv[1:6] == [b"-m", b"deploy.cli", b"router", b"--listen", ep.encode()]
    with pytest.raises(subprocess.TimeoutExpired):
        router.wait(timeout=0.2)
    router.kill()
    assert router.wait(timeout=30) == -signal.SIGKILL


def test_a_supervisor_whose_server_is_gone_starts_processes_itself(tmp_path):
    server = ForkServer(node_env())
    server.close()
    sup = Supervisor(tmp_path, server)
    child = sup.start("maps", ["maps"])
    assert isinstance(child.proc, subprocess.Popen)
    assert child.proc.wait(timeout=60) == 0
    sup.stop()


def test_an_agent_forked_after_warm_plans_its_deployment_marching_no_field():
    from agent import node
    from agent.brain import Brain
    from deploy.inproc import trial_world
    from deploy.trials import generate
    from protocol.config import RunConfig
    from world_sim.scenario import mission_of

    config = RunConfig(seed=8, strategy="pred")
    mission = mission_of(generate(trial_world(config), config), config)
    node.warm(mission)
    warm = node._warm[mission.fields]
    marched = warm.computed
    assert marched > 0
    forked = Brain(3, mission, warm)
    forked.prepare()
    cold = Brain(3, replace(mission))
    cold.prepare()
    assert warm.computed == marched  # every field the deployment needs was there
    assert forked.strategy.team.deployment() == cold.strategy.team.deployment()
    node._warm.clear()
