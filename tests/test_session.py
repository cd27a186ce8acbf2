"""The Zenoh configuration a session gets: the site's own file under what relink must keep."""

from __future__ import annotations

import pytest

from protocol.transport.session import SessionError, session_config

SITE = """{
  // a site's own settings: kept
  transport: { link: { tx: { lease: 5000 } } },
  // relink's own: replaced
  mode: "peer",
  scouting: { multicast: { enabled: true } },
  listen: { endpoints: ["tcp/0.0.0.0:1"] },
}
"""


def test_a_site_configuration_is_read_and_relink_keeps_its_own_over_it(tmp_path, monkeypatch):
    site = tmp_path / "site.json5"
    site.write_text(SITE)
    monkeypatch.setenv("ZENOH_CONFIG", str(site))
    conf = session_config("client", connect=["tcp/127.0.0.1:7447"])
    assert conf.get_json("transport/link/tx/lease") == "5000"
    assert conf.get_json("mode") == '"client"'
    assert conf.get_json("scouting/multicast/enabled") == "false"
    assert conf.get_json("listen/endpoints") == "[]"
    assert conf.get_json("connect/endpoints") == '["tcp/127.0.0.1:7447"]'


def test_without_a_site_configuration_zenohs_defaults_are_the_base(monkeypatch):
    monkeypatch.delenv("ZENOH_CONFIG", raising=False)
    conf = session_config("router", listen=["tcp/127.0.0.1:7447"])
    assert conf.get_json("transport/link/tx/lease") == "10000"  # Zenoh's default
    assert conf.get_json("mode") == '"router"'
    assert conf.get_json("transport/shared_memory/enabled") == "false"  # relink's default


SHM_ON = "{ transport: { shared_memory: { enabled: true } } }"


@pytest.mark.parametrize("site, shm", [("{}", "false"), (SHM_ON, "true")])
def test_shared_memory_is_off_unless_the_site_configuration_names_it(tmp_path, monkeypatch, site, shm):
    path = tmp_path / "site.json5"
    path.write_text(site)
    monkeypatch.setenv("ZENOH_CONFIG", str(path))
    assert session_config("client").get_json("transport/shared_memory/enabled") == shm


@pytest.mark.parametrize("text", [None, "{ transport: { link: ", "{ no_such_key: 1 }"])
def test_a_site_configuration_zenoh_cannot_read_is_one_line(tmp_path, monkeypatch, text):
    site = tmp_path / "site.json5"
    if text is not None:
        site.write_text(text)
    monkeypatch.setenv("ZENOH_CONFIG", str(site))
    with pytest.raises(SessionError, match=r"ZENOH_CONFIG=.*site\.json5: not a Zenoh configuration") as info:
        session_config("client", connect=["tcp/127.0.0.1:7447"])
    assert "\n" not in str(info.value)
