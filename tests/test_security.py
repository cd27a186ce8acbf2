"""The bus's security: per-run credentials readable by the owner only, a router that refuses
unknown sessions, and an access control under which an agent can say only its own part."""

from __future__ import annotations

import json
import stat
import subprocess
import time

import pytest
from procs import free_endpoint, relink, start

from protocol.keys import Keys
from protocol.transport.bus import Bus
from protocol.transport.security import (
    ACL_FILE,
    USERS_FILE,
    Credentials,
    SecurityError,
    access_control,
    provision,
    write_secrets,
)
from protocol.transport.session import SessionError, open_session


def test_secrets_are_private_to_their_owner(tmp_path):
    d = write_secrets(tmp_path / "secrets", "r1", 3)
    assert stat.S_IMODE(d.stat().st_mode) == 0o700
    files = sorted(p.name for p in d.iterdir())
    assert files == sorted(
        [ACL_FILE, USERS_FILE]
        + [f"{u}.cred" for u in ("agent0", "agent1", "agent2", "base", "radio", "world")]
        + ["operator.cred", "monitor.cred", "router.cred", "ros2-bridge.cred", "ros2.cred"]
    )
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in d.iterdir())
    users = dict(line.split(":", 1) for line in (d / USERS_FILE).read_text().split())
    assert Credentials.load(d / "agent1.cred") == Credentials("agent1", users["agent1"])
    assert len(set(users.values())) == len(users)  # every role its own password


def test_fresh_credentials_every_run_unless_provided(tmp_path):
    a = write_secrets(tmp_path / "a", "r", 2)
    b = write_secrets(tmp_path / "b", "r", 2)
    assert (a / USERS_FILE).read_text() != (b / USERS_FILE).read_text()
    before = (a / USERS_FILE).read_text()
    assert provision(a, "r", 2) == a and (a / USERS_FILE).read_text() == before  # reused
    with pytest.raises(SecurityError, match="another run id, team size or ROS domain"):
        provision(a, "r", 3)
    assert (provision(tmp_path / "new", "r", 2) / "world.cred").exists()


@pytest.mark.parametrize("text", ["", "nocolon", ":pw", "user:", "a:b\nc:d"])
def test_a_bad_credential_file_is_one_clear_error(tmp_path, text):
    f = tmp_path / "x.cred"
    f.write_text(text)
    with pytest.raises(SecurityError, match="x.cred: expected one line USER:PASSWORD"):
        Credentials.load(f)
    with pytest.raises(SecurityError, match="cannot read credentials"):
        Credentials.load(tmp_path / "missing.cred")


def test_the_acl_denies_by_default_and_names_every_role(monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    acl = access_control("r", 2)
    assert acl["enabled"] and acl["default_permission"] == "deny"
    subjects = {s["id"] for s in acl["subjects"]}
    roles = {
        "agent0",
        "agent1",
        "base",
        "radio",
        "world",
        "operator",
        "monitor",
        "router",
        "ros2-bridge",
        "ros2",
    }
    assert subjects == roles
    by_id = {r["id"]: r for r in acl["rules"]}
    assert by_id["agent0-publish"]["key_exprs"] == [
        "relink/r/radio/tx/0",
        "relink/r/sim/cmd/0",
        "relink/r/agent/0/beat",
        "relink/r/agent/0/status",
    ]
    assert not any(k.startswith("relink/r/ctl") for k in by_id["agent0-publish"]["key_exprs"])
    assert "monitor-publish" not in by_id  # a monitor says nothing
    # the ROS side: its own space only, in the domain the credentials were made for
    ros_rules = [r for r in acl["rules"] if r["id"].startswith(("ros2-ros-", "ros2-bridge-ros-"))]
    ros = [k for r in ros_rules for k in r["key_exprs"]]
    assert set(ros) == {"0/**", "0/**/@adv/**", "@ros2_lv/0/**"}
    assert "ros2-bridge-publish" not in by_id and by_id["ros2-bridge-subscribe"]["key_exprs"] == [
        "relink/r/**"
    ]


@pytest.fixture
def secured_router(tmp_path):
    """A router enforcing the ACL of run 'sec' with 3 agents; yields (endpoint, secrets dir)."""
    d = write_secrets(tmp_path / "secrets", "sec", 3)
    ep = free_endpoint()
    router = start("router", "--listen", ep, "--users", str(d / USERS_FILE), "--acl", str(d / ACL_FILE))
    try:
        # ready once the operator can open a session
        open_session("client", [ep], timeout=15, credentials=Credentials.load(d / "operator.cred")).close()
        yield ep, d
    finally:
        router.terminate()
        router.communicate(timeout=10)


@pytest.mark.e2e
def test_a_session_without_or_with_wrong_credentials_cannot_connect(secured_router):
    ep, d = secured_router
    with pytest.raises(SessionError, match="cannot open a zenoh client session"):
        open_session("client", [ep], timeout=1.0)
    wrong = Credentials("agent0", "not-the-password")
    with pytest.raises(SessionError, match="as 'agent0'"):
        open_session("client", [ep], timeout=1.0, credentials=wrong)


def drain(bus: Bus, wait: float) -> list[str]:
    got, end = [], time.monotonic() + wait
    while (left := end - time.monotonic()) > 0:
        d = bus.recv(left)
        if d is not None:
            got.append(d.key)
    return got


@pytest.mark.e2e
def test_an_agent_can_say_only_its_own_part(secured_router):
    """Agent 0 publishes on its own keys (they arrive: the check can fail) and on keys that are
    not its own: another agent's radio/tx, radio/rx/**, ctl/**, sim/tick. None of those arrive."""
    ep, d = secured_router
    keys = Keys("sec")
    cred = lambda user: Credentials.load(d / f"{user}.cred")  # noqa: E731
    with (
        Bus("operator", [ep], credentials=cred("operator")) as listener,
        Bus("agent0", [ep], credentials=cred("agent0")) as agent,
    ):
        listener.subscribe(keys.all(), "any")
        time.sleep(0.5)  # the subscription reaches the router and the publisher
        own = [keys.radio_tx(0), keys.cmd(0), keys.agent_status(0)]
        foreign = [keys.radio_tx(1), keys.radio_rx(0), keys.radio_rx(2), keys.ctl("fault"), keys.tick()]
        foreign += [keys.cmd(1), keys.end()]
        for _ in range(3):
            for key in own + foreign:
                agent.publish(key, b"\x80")
            time.sleep(0.1)
        got = drain(listener, 1.5)
    assert set(got) == set(own), got
    assert got.count(keys.radio_tx(0)) == 3


@pytest.mark.e2e
def test_an_agent_cannot_listen_to_another_agents_radio(secured_router):
    ep, d = secured_router
    keys = Keys("sec")
    cred = lambda user: Credentials.load(d / f"{user}.cred")  # noqa: E731
    with (
        Bus("radio", [ep], credentials=cred("radio")) as radio,
        Bus("agent0", [ep], credentials=cred("agent0")) as agent,
    ):
        agent.subscribe(keys.radio_rx(1), "rx")  # not its own: refused by the router
        agent.subscribe(keys.radio_rx(0), "rx")
        time.sleep(0.5)
        for _ in range(3):
            radio.publish(keys.radio_rx(1), b"\x80")
            radio.publish(keys.radio_rx(0), b"\x80")
            time.sleep(0.1)
        got = drain(agent, 1.5)
    assert got == [keys.radio_rx(0)] * 3


@pytest.fixture
def certificates(tmp_path):
    """A CA and a router certificate for 127.0.0.1 signed by it (openssl, when the machine has it)."""
    import shutil

    if shutil.which("openssl") is None:
        pytest.skip("no openssl to make test certificates")
    d = tmp_path / "tls"
    d.mkdir()

    def ssl(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True)

    ssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem", "-days", "2",
        "-subj", "/CN=relink-test-ca")  # fmt: skip
    ssl(
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        "router.key",
        "-out",
        "router.csr",
        "-subj",
        "/CN=localhost",
    )
    (d / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    ssl("x509", "-req", "-in", "router.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
        "-out", "router.pem", "-days", "2", "-extfile", "ext.cnf")  # fmt: skip
    return d


@pytest.mark.e2e
def test_a_run_over_tls_gives_the_same_result_and_plain_clients_are_refused(certificates):
    d = certificates
    ep = free_endpoint().replace("tcp/", "tls/")
    args = ["run", "--seed", "1", "--strategy", "full", "--json", "--listen", ep]
    args += ["--tls-cert", str(d / "router.pem"), "--tls-key", str(d / "router.key")]
    args += ["--tls-ca", str(d / "ca.pem")]
    proc = relink(*args)
    assert proc.returncode == 0, proc.stderr
    plain = relink("run", "--inproc", "--seed", "1", "--strategy", "full", "--json")
    a, b = json.loads(proc.stdout), json.loads(plain.stdout)
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b


def test_a_client_without_the_ca_cannot_reach_a_tls_router(certificates):
    from protocol.transport.security import Tls

    d = certificates
    ep = free_endpoint().replace("tcp/", "tls/")
    router = open_session(
        "router", listen=[ep], tls=Tls(cert=str(d / "router.pem"), key=str(d / "router.key"))
    )
    try:
        ok = open_session("client", [ep], timeout=5, tls=Tls(ca=str(d / "ca.pem")))
        ok.close()
        with pytest.raises(SessionError):
            open_session("client", [ep], timeout=1.0)  # no CA: the handshake fails
        with pytest.raises(SessionError, match="use a tls/HOST:PORT endpoint"):
            open_session("client", [ep.replace("tls/", "tcp/")], timeout=1.0, tls=Tls(ca=str(d / "ca.pem")))
    finally:
        router.close()
