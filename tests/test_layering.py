"""The layers of DESIGN section 1, read from every module's imports (ast, nothing imported):
the pure floor (`protocol` without `protocol.transport`) imports nothing above it and no
transport; `protocol.transport` imports only the protocol; `world_sim` and `radio` never import
`agent` (the truth does not depend on a robot's brain), `agent` never imports `world_sim` or
`radio` (a robot cannot see the true world), and only `deploy` composes them all."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from procs import ROOT

PACKAGES = ("protocol", "world_sim", "radio", "agent", "deploy")
FORBIDDEN = {
    "protocol": {"protocol.transport", "world_sim", "radio", "agent", "deploy", "zenoh"},
    "protocol.transport": {"world_sim", "radio", "agent", "deploy"},
    "world_sim": {"agent", "radio", "deploy"},
    "radio": {"agent", "world_sim", "deploy"},
    "agent": {"world_sim", "radio", "deploy"},
    "deploy": set(),
}


def layer_of(module: str) -> str:
    return "protocol.transport" if module.startswith("protocol.transport") else module.split(".")[0]


def imports_of(path: Path) -> list[tuple[int, str]]:
    """Every module a file imports, at any depth (lazy imports inside functions count)."""
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
    return found


def violations(root: Path) -> list[str]:
    out = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            module = ".".join(path.relative_to(root).with_suffix("").parts)
            banned = FORBIDDEN[layer_of(module)]
            for line, name in imports_of(path):
                if any(name == b or name.startswith(b + ".") for b in banned):
                    out.append(f"{path.relative_to(root)}:{line} ({layer_of(module)}) imports {name}")
    return out


def test_every_module_imports_only_below_its_layer():
    assert violations(ROOT) == []


@pytest.mark.parametrize(
    ("where", "line", "caught"),
    [
        ("agent/planted.py", "from world_sim.world import World\n", True),
        ("protocol/planted.py", "def f():\n    import zenoh\n", True),
        ("protocol/planted.py", "from protocol.transport.bus import Bus\n", True),
        ("world_sim/planted.py", "import agent.brain\n", True),
        ("protocol/transport/planted.py", "from protocol.grid import OccupancyGrid\n", False),
        ("deploy/planted.py", "from agent.brain import Brain\nfrom world_sim.world import World\n", False),
    ],
)
def test_a_planted_import_is_caught(tmp_path, where, line, caught):
    for package in PACKAGES:
        (tmp_path / package).mkdir()
    (tmp_path / "protocol" / "transport").mkdir()
    (tmp_path / where).write_text(line)
    assert bool(violations(tmp_path)) is caught
