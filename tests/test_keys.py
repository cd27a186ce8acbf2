"""Run-scoped key expressions."""

from __future__ import annotations

import dataclasses
import re

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from protocol.keys import Keys

VALID_RUN = re.compile(r"[A-Za-z0-9_\-]+")


def _all_keys(k: Keys) -> list[str]:
    return [
        k.tick(),
        k.obs(3),
        k.cmd(3),
        k.state(),
        k.map(),
        k.radio_tx(3),
        k.radio_rx(3),
        k.radio_links(),
        k.agent_status(3),
        k.ctl("pause"),
        k.alive("agent", 3),
    ]


def test_every_key_of_the_design():
    k = Keys("trial-7_b")
    assert k.root == "relink/trial-7_b"
    assert k.tick() == "relink/trial-7_b/sim/tick"
    assert k.obs(3) == "relink/trial-7_b/sim/obs/3"
    assert k.cmd(3) == "relink/trial-7_b/sim/cmd/3"
    assert k.state() == "relink/trial-7_b/sim/state"
    assert k.map() == "relink/trial-7_b/sim/map"
    assert k.radio_tx(3) == "relink/trial-7_b/radio/tx/3"
    assert k.radio_rx(-1) == "relink/trial-7_b/radio/rx/-1"
    assert k.radio_links() == "relink/trial-7_b/radio/links"
    assert k.agent_status(3) == "relink/trial-7_b/agent/3/status"
    assert k.ctl("pause") == "relink/trial-7_b/ctl/pause"
    assert k.alive("agent", 3) == "relink/trial-7_b/alive/agent/3"
    assert k.all() == "relink/trial-7_b/**"


def test_default_run():
    assert Keys().run == "default"
    assert Keys().tick() == "relink/default/sim/tick"


def test_keys_are_distinct_and_run_scoped():
    a, b = _all_keys(Keys("a")), _all_keys(Keys("b"))
    assert len(set(a)) == len(a)
    assert not set(a) & set(b)
    assert all(key.startswith("relink/a/") for key in a)
    assert all(key.startswith("relink/b/") for key in b)
    # one run's prefix is not a prefix of a run whose id extends it
    assert not any(key.startswith(Keys("a").root + "/") for key in _all_keys(Keys("ab")))


def test_keys_are_immutable():
    k = Keys("r")
    with pytest.raises(dataclasses.FrozenInstanceError):
        k.run = "other"  # type: ignore[misc]


@pytest.mark.parametrize(
    "run",
    [
        "",
        "a/b",
        "/",
        "*",
        "**",
        "a*",
        "$*",
        "a?",
        "a#b",
        "a b",
        " a",
        "a.b",
        "ä",
        "a\n",
        "run\n",
        "\n",
        "a\tb",
    ],
)
def test_invalid_run_ids_raise(run):
    with pytest.raises(ValueError):
        Keys(run)


@settings(max_examples=100, deadline=None)
@given(st.from_regex(VALID_RUN, fullmatch=True))
def test_valid_run_ids(run):
    k = Keys(run)
    assert k.root == f"relink/{run}"
    for key in _all_keys(k):
        assert key.startswith(f"relink/{run}/")
        assert not any(ch.isspace() for ch in key)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=12))
@example("abc\n")
def test_run_ids_outside_the_alphabet_raise(run):
    if VALID_RUN.fullmatch(run):
        assert Keys(run).root == f"relink/{run}"
    else:
        with pytest.raises(ValueError):
            Keys(run)


def test_protocol_md_tables_are_generated_from_the_models():
    """PROTOCOL.md is what a client in another language is written from: it must match the wire."""
    from deploy.protocol_doc import DOC, render

    text = DOC.read_text()
    assert render(text) == text, "PROTOCOL.md is stale: run `python -m deploy.protocol_doc`"


def test_protocol_md_names_every_key():
    from deploy.protocol_doc import DOC

    text = DOC.read_text().replace("relink/<run>/", "relink/RUN/")
    k = Keys("RUN")
    for key in (k.tick(), k.obs("<agent>"), k.cmd("<node>"), k.state(), k.map(), k.mission(), k.end()):
        assert f"`{key}`" in text
    for key in (k.radio_tx("<node>"), k.radio_rx("<node>"), k.radio_links(), k.agent_status("<agent>")):
        assert f"`{key}`" in text
    assert f"`{k.ctl('fault')}`" in text and f"`{k.alive('<role>', '<id>')}`" in text


PER_NODE = ("obs", "cmd", "radio_tx", "radio_rx", "agent_status", "heartbeat")


def test_liveliness_tokens_read_back_to_role_and_id():
    k = Keys("trial-7_b")
    assert k.alive_all() == "relink/trial-7_b/alive/**"
    for role, ident in (("world", 0), ("radio", 0), ("base", -1), ("agent", 0), ("agent", 12)):
        assert k.parse_alive(k.alive(role, ident)) == (role, ident)
    foreign = [
        Keys("other").alive("agent", 3),  # another run's
        k.alive("agent", "*"),
        k.alive("agent", "03"),  # not the id's decimal form
        "relink/trial-7_b/alive/agent",
        "relink/trial-7_b/alive//3",
        "relink/trial-7_b/alive/a/b/3",
        k.cmd(3),
    ]
    assert [k.parse_alive(key) for key in foreign] == [None] * len(foreign)


def test_a_per_node_key_names_its_node():
    k = Keys("trial-7_b")
    for name in PER_NODE:
        for node in (-1, 0, 12):
            assert k.node_of(getattr(k, name)(node)) == node, name
    foreign = [
        Keys("other").cmd(3),
        k.cmd("*"),
        k.cmd("-0"),
        k.tick(),
        k.radio_links(),
        k.alive("agent", 3),
        k.obs(3) + "/x",
        "relink/trial-7_b/agent/beat",
        "relink/trial-7_b/agent//beat",
    ]
    assert [k.node_of(key) for key in foreign] == [None] * len(foreign)


@settings(max_examples=100, deadline=None)
@given(st.from_regex(VALID_RUN, fullmatch=True), st.integers(-1, 10**6), st.sampled_from(PER_NODE))
def test_keys_read_back_in_any_run(run, node, name):
    """A run id may itself look like a node id (`relink/7/sim/obs/7`): reading a key back
    takes it apart by its builder, not by position."""
    k = Keys(run)
    assert k.node_of(getattr(k, name)(node)) == node
    assert k.parse_alive(k.alive("agent", node)) == ("agent", node)
    assert Keys(run + "x").node_of(getattr(k, name)(node)) is None
