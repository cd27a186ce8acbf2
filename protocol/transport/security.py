"""Who may say what on the bus: per-run credentials and the router's access control.

Every process authenticates to the router with its own user and password (Zenoh user/password
authentication); the router's access-control list then lets each role publish, subscribe,
query and declare tokens only on the keys of its part in the lockstep. Default: deny.

| role      | publishes                                  | subscribes to                          |
|-----------|--------------------------------------------|----------------------------------------|
| agent i   | radio/tx/i, sim/cmd/i, agent/i/status      | radio/rx/i, sim/obs/i, sim/tick, sim/resync |
| base      | radio/tx/-1, sim/cmd/-1                    | radio/rx/-1, sim/tick, sim/resync      |
| radio     | radio/rx/*, radio/links                    | radio/tx/*, sim/tick, sim/map, sim/resync |
| world     | sim/** (all but the commands)              | sim/cmd/*, ctl/**                      |
| operator  | ctl/**                                     | everything                             |
| monitor   | nothing                                    | everything                             |
| router    | everything (a router linked with another)  | everything                             |
| ros2-bridge | ROS 2 keys                               | everything (as the monitor)            |
| ros2      | ROS 2 keys (the run's ROS nodes)           | ROS 2 keys                             |

ROS 2 keys are rmw_zenoh's, outside the run's root: `<domain>/**`, the advanced publishers' `@adv`
keys under them and the graph's `@ros2_lv/<domain>/**`, in the domain `ROS_DOMAIN_ID` names where
the credentials are made (default 0, as the bridge's). ROS nodes may do anything there and nothing
on relink's keys, so a ROS graph joined to a run's router reads the trial only as the bridge
publishes it and can disturb none of it.
"""

from __future__ import annotations

import json
import os
import secrets
import stat
from dataclasses import dataclass
from pathlib import Path

from protocol.comms import BASE
from protocol.keys import Keys

USERS_FILE, ACL_FILE = "users.txt", "acl.json"


class SecurityError(ValueError):
    """Unusable credentials: one line for the user."""


@dataclass(frozen=True)
class Credentials:
    user: str
    password: str

    @classmethod
    def load(cls, path: str | os.PathLike) -> Credentials:
        try:
            text = Path(path).read_text().strip()
        except OSError as exc:
            raise SecurityError(f"{os.fspath(path)}: cannot read credentials ({exc.strerror})") from None
        user, sep, password = text.partition(":")
        if not sep or not user or not password or "\n" in text:
            raise SecurityError(f"{os.fspath(path)}: expected one line USER:PASSWORD")
        return cls(user, password)


@dataclass(frozen=True)
class Tls:
    """TLS on the router's endpoint: the router holds a certificate and its key, every client
    the CA that signed it."""

    ca: str | None = None
    cert: str | None = None
    key: str | None = None

    def __post_init__(self) -> None:
        for what, path in (("CA", self.ca), ("certificate", self.cert), ("key", self.key)):
            if path is not None and not os.access(path, os.R_OK):
                raise SecurityError(f"{path}: cannot read the TLS {what}")
        if (self.cert is None) != (self.key is None):
            raise SecurityError("TLS: give the router's certificate and its key together")

    def link_config(self, mode: str) -> dict:
        if mode == "router":
            if self.cert is None:
                raise SecurityError("TLS: the router needs its certificate and key (--tls-cert, --tls-key)")
            conf = {"listen_certificate": self.cert, "listen_private_key": self.key}
            return conf | ({"root_ca_certificate": self.ca} if self.ca else {})  # to link with another
        if self.ca is None:
            raise SecurityError("TLS: a client needs the CA that signed the router's certificate (--tls-ca)")
        return {"root_ca_certificate": self.ca}


def agent_user(i: int) -> str:
    return "base" if i == BASE else f"agent{i}"


@dataclass(frozen=True)
class Grant:
    """What one role may do; keys are relative to the run's root."""

    publish: tuple[str, ...] = ()
    subscribe: tuple[str, ...] = ()
    query: tuple[str, ...] = ()
    serve: tuple[str, ...] = ()
    token: tuple[str, ...] = ()
    watch: tuple[str, ...] = ("alive/world/*",)
    absolute: bool = False  # keys are not under the run's root (ROS 2's)


def ros_domain() -> int:
    """The ROS 2 domain a run's credentials open: ROS_DOMAIN_ID, else 0 (the bridge's rule)."""
    raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not raw:
        return 0
    if not raw.isdigit():
        raise SecurityError(f"ROS_DOMAIN_ID={raw!r}: give a whole number")
    return int(raw)


def grants(n_agents: int) -> dict[str, Grant]:
    def node(i: int) -> Grant:
        pub = (f"radio/tx/{i}", f"sim/cmd/{i}", f"agent/{i}/beat") + (
            () if i == BASE else (f"agent/{i}/status",)
        )
        sub = (f"radio/rx/{i}", "sim/tick", "sim/resync") + (() if i == BASE else (f"sim/obs/{i}",))
        role = "base" if i == BASE else "agent"
        return Grant(publish=pub, subscribe=sub, query=("sim/mission",), token=(f"alive/{role}/{i}",))

    out = {agent_user(i): node(i) for i in [BASE, *range(n_agents)]}
    out["radio"] = Grant(
        publish=("radio/rx/*", "radio/links"),
        subscribe=("radio/tx/*", "sim/tick", "sim/map", "sim/resync"),
        query=("sim/mission", "sim/map", "sim/tick"),
        token=("alive/radio/0",),
    )
    out["world"] = Grant(
        publish=("sim/tick", "sim/obs/*", "sim/state", "sim/map", "sim/end", "sim/resync"),
        subscribe=("sim/cmd/*", "agent/*/beat", "ctl/**"),
        serve=("sim/mission", "sim/map", "sim/tick"),
        token=("alive/world/0",),
        watch=("alive/**",),
    )
    out["operator"] = Grant(
        publish=("ctl/**",), subscribe=("**",), query=("sim/mission", "sim/map"), watch=("alive/**",)
    )
    out["monitor"] = Grant(subscribe=("**",), query=("sim/mission", "sim/map"), watch=("alive/**",))
    out["ros2-bridge"] = out["monitor"]
    # a router linked with another (a run across hosts) carries every role's traffic: what each
    # may say was checked where it joined the bus
    every = ("**",)
    out["router"] = Grant(every, every, every, every, token=("alive/**",), watch=("alive/**",))
    return out


def ros_grants() -> dict[str, Grant]:
    """Grants outside the run's root: the ROS 2 space, to the bridge and the ROS nodes."""
    d = ros_domain()
    keys = (f"{d}/**", f"{d}/**/@adv/**", f"@ros2_lv/{d}/**")
    space = Grant(keys, keys, keys, keys, keys, keys, absolute=True)
    return {"ros2-bridge": space, "ros2": space}


def users(n_agents: int) -> list[str]:
    return [*grants(n_agents), *(u for u in ros_grants() if u not in grants(n_agents))]


def access_control(run: str, n_agents: int) -> dict:
    """The router's `access_control` config for one run."""
    root = Keys(run).root
    rules = []

    def rule(rid: str, messages: list[str], flows: list[str], keys: tuple[str, ...]) -> str:
        """An allow rule on `keys` of the grant `g` being written."""
        rules.append(
            {
                "id": rid,
                "permission": "allow",
                "messages": messages,
                "flows": flows,
                "key_exprs": list(keys) if g.absolute else [f"{root}/{k}" for k in keys],
            }
        )
        return rid

    everyone = [(user, g) for user, g in grants(n_agents).items()]
    everyone += [(f"{user}-ros", g) for user, g in ros_grants().items()]
    ids_of: dict[str, list[str]] = {}
    for user, g in everyone:
        ids = ids_of.setdefault(user.removesuffix("-ros"), [])
        if g.publish:
            ids.append(rule(f"{user}-publish", ["put", "delete"], ["ingress"], g.publish))
            # a publisher sends only where it knows a subscriber is, so it must hear of every
            # subscriber (wildcard ones too, e.g. the world's sim/cmd/*): knowing is not saying
            readers = g.publish if g.absolute else ("**",)
            ids.append(rule(f"{user}-readers", ["declare_subscriber"], ["egress"], readers))
        if g.subscribe:
            ids.append(rule(f"{user}-subscribe", ["declare_subscriber"], ["ingress"], g.subscribe))
            ids.append(rule(f"{user}-receive", ["put", "delete"], ["egress"], g.subscribe))
        if g.query:
            ids.append(rule(f"{user}-query", ["query"], ["ingress"], g.query))
            servers = g.query if g.absolute else ("**",)
            ids.append(rule(f"{user}-servers", ["declare_queryable"], ["egress"], servers))
            ids.append(rule(f"{user}-replies", ["reply"], ["egress"], g.query))
        if g.serve:
            ids.append(rule(f"{user}-serve", ["declare_queryable", "reply"], ["ingress"], g.serve))
            ids.append(rule(f"{user}-queries", ["query"], ["egress"], g.serve))
        if g.token:
            ids.append(rule(f"{user}-token", ["liveliness_token"], ["ingress"], g.token))
        if g.watch:
            msgs = ["declare_liveliness_subscriber", "liveliness_query"]
            ids.append(rule(f"{user}-watch", msgs, ["ingress"], g.watch))
            ids.append(rule(f"{user}-seen", ["liveliness_token", "reply"], ["egress"], g.watch))
    policies = [{"rules": ids, "subjects": [user]} for user, ids in ids_of.items()]
    subjects = [{"id": user, "usernames": [user]} for user in users(n_agents)]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def linked_routers(acl: dict, zids: list[str]) -> dict:
    """`acl` with the `router` role granted to the routers of these ids as well: a router that
    links with another opens that link itself, so the other shows no user name on it."""
    out = json.loads(json.dumps(acl))
    out["subjects"].append({"id": "linked-routers", "zids": list(zids)})
    for policy in out["policies"]:
        if "router" in policy["subjects"]:
            policy["subjects"].append("linked-routers")
    return out


def _private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, stat.S_IRUSR | stat.S_IWUSR)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)


def write_secrets(directory: Path, run: str, n_agents: int) -> Path:
    """Fresh credentials for every role of a run, the router's user list and its ACL, in a
    directory only the owner can read. Returns the directory; `<role>.cred` is each role's."""
    directory.mkdir(parents=True, exist_ok=True)
    os.chmod(directory, stat.S_IRWXU)
    lines = []
    for user in users(n_agents):
        password = secrets.token_urlsafe(18)
        lines.append(f"{user}:{password}")
        _private(directory / f"{user}.cred", f"{user}:{password}\n")
    _private(directory / USERS_FILE, "\n".join(lines) + "\n")
    _private(directory / ACL_FILE, json.dumps(access_control(run, n_agents), indent=1))
    return directory


def provision(directory: Path, run: str, n_agents: int) -> Path:
    """The run's credentials in `directory`: those already there if they were made for this
    run and team (so a monitor can be handed its credential before the run starts), else
    fresh ones."""
    acl_file = directory / ACL_FILE
    if not acl_file.exists():
        return write_secrets(directory, run, n_agents)
    try:
        acl = json.loads(acl_file.read_text())
    except (OSError, ValueError):
        raise SecurityError(f"{acl_file}: not an access-control file written by relink") from None
    if acl != access_control(run, n_agents):
        raise SecurityError(
            f"{directory}: credentials for another run id, team size or ROS domain (want run {run!r}, "
            f"{n_agents} agents, ROS domain {ros_domain()}); make them with `relink secrets` or use "
            "another directory"
        )
    missing = [u for u in users(n_agents) if not (directory / f"{u}.cred").exists()]
    if missing or not (directory / USERS_FILE).exists():
        gone = ", ".join(missing) or USERS_FILE
        raise SecurityError(f"{directory}: incomplete credentials (missing {gone})")
    return directory
