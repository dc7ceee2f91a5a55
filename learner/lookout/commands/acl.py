"""``lookout acl``: a Zenoh router configuration in which each worker credential may publish
and answer only under its own worker id, and each learner credential only under its own
learner id (``docs/security.md``, "Access control per identity").

Zenoh's access control has no per-user substitution (a rule cannot say "the key of the
user's own id"), so this writes one rule set per credential, from
:func:`lookout.wire.keyexpr.worker_uses` and :func:`~lookout.wire.keyexpr.learner_uses`: the
keys each side sends and receives on, spelled by the key functions, not copied here. For every
credential, its ``sends`` become ``ingress`` rules and its ``receives`` ``egress`` rules of its
link at the router; everything else is denied (``default_permission: "deny"``).

``lookout acl --namespace lab --worker w0 --worker w1 --learner alice --out DIR`` writes:

- ``DIR/router-acl.json5``: ``mode: "router"``, the listen endpoints, multicast scouting off,
  logins from a dictionary file (``transport.auth.usrpwd.dictionary_file``) and the
  ``access_control`` section;
- ``DIR/users.txt``: one ``user:password`` line per credential (``worker-w0``, ...,
  ``learner-alice``; ``--worker w0=NAME`` names the login), passwords already in the file
  kept, new ones random; mode 0600;
- ``DIR/worker-<wid>.json5`` and ``DIR/learner-<lid>.json5``: client configs that log in to
  the router with that credential (mode 0600), for ``lookout-worker --id <wid> --config ...``
  and ``lookout train --learner-id <lid> --config ...`` (``eval``, ``experiment``, ``bench``
  and ``report`` too) or ``ZenohVecEnv(learner_id="<lid>", zenoh_config=...)``.

``--no-credentials`` writes the router config only. ``--tls-key``/``--tls-cert`` (the
router's) and ``--tls-ca`` (what the clients check it with) encrypt the links, the default
endpoint then being ``quic/0.0.0.0:7447`` (QUIC over UDP, with TLS 1.3 inside): without them a
login is not given away (Zenoh's usrpwd answers a challenge) but the traffic, capabilities
included, can be read on the wire. A ``tls/`` endpoint is written as asked, with a warning
(:data:`lookout.client.transport.RACY_LINK_WARNING`).
``docs/zenoh/router-acl.json5`` is this command's output for the example in its first lines.
"""

from __future__ import annotations

import json
import os
import secrets
import shlex
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lookout.client.transport import RACY_LINK_WARNING, racy_endpoints
from lookout.commands.options import Command, option
from lookout.wire import keyexpr

ROUTER_FILE = "router-acl.json5"
USERS_FILE = "users.txt"
#: What a login is called by default: ``worker-<wid>``, ``learner-<lid>``.
WORKER_PREFIX, LEARNER_PREFIX = "worker-", "learner-"
DEFAULT_LISTEN, DEFAULT_LISTEN_ENCRYPTED = "tcp/0.0.0.0:7447", "quic/0.0.0.0:7447"
#: Hosts of a listen endpoint that mean "every interface"; clients reach them on loopback
#: unless ``--router`` says where.
_ANY_HOST = ("0.0.0.0", "[::]")
#: Flow of each side of :class:`lookout.wire.keyexpr.Uses` at the router.
_FLOWS = (("sends", "ingress"), ("receives", "egress"))


@dataclass
class AclArgs:
    """Arguments of ``lookout acl``."""

    namespace: str = option(keyexpr.DEFAULT_NAMESPACE)
    """Key namespace lookout/<ns>/ of the workers and learners."""
    worker: list[str] = option(factory=list, metavar="ID[=LOGIN]")
    """A worker id, or ID=LOGIN (default login worker-ID); repeatable."""
    learner: list[str] = option(factory=list, metavar="ID[=LOGIN]")
    """A learner id, or ID=LOGIN (default login learner-ID); repeatable."""
    out: str = option("acl")
    """Directory the files go to."""
    listen: list[str] = option(factory=list, metavar="ENDPOINT")
    """Endpoint the router listens on (repeatable; default: tcp/0.0.0.0:7447, quic/0.0.0.0:7447
    with --tls-key)."""
    router: list[str] = option(factory=list, metavar="ENDPOINT")
    """Endpoint the client configs connect to (repeatable; default: the listen endpoints, 0.0.0.0 as
    127.0.0.1)."""
    users_file: str | None = option(None)
    """Dictionary file path written into the router config (default: users.txt in --out)."""
    tls_key: str | None = option(None)
    """The router's TLS private key (PEM path written into its config)."""
    tls_cert: str | None = option(None)
    """The router's TLS certificate (PEM path written into its config)."""
    tls_ca: str | None = option(None)
    """The CA certificate the clients check the router's with (PEM path)."""
    credentials: bool = option(True)
    """Write the logins (users.txt) and the client configs, not the router config alone."""


# --------------------------------------------------------------------------- the rules
def parse_identities(specs: Sequence[str], prefix: str, what: str) -> dict[str, str]:
    """``{login: id}`` of ``ID`` / ``ID=LOGIN`` arguments; raises ``ValueError`` naming a bad
    id, a bad login or a repeated one."""
    found: dict[str, str] = {}
    for spec in specs:
        ident, _, login = spec.partition("=")
        try:
            keyexpr.validate_segment(ident)
        except ValueError as err:
            raise ValueError(f"{what} {spec!r}: {err}") from None
        login = login or prefix + ident
        if not login or any(c in login for c in ":\n\r") or login != login.strip():
            raise ValueError(f"{what} {spec!r}: a login may not be empty, hold ':' or a line break, or start or end with a space")
        if login in found or ident in found.values():
            raise ValueError(f"{what} {spec!r} is given twice")
        found[login] = ident
    return found


def access_control(ns: str, workers: Mapping[str, str], learners: Mapping[str, str]) -> dict[str, Any]:
    """The ``access_control`` section for namespace ``ns`` and the ``{login: id}`` of the
    workers and learners: one subject per login, and per login and flow one rule for each
    group of messages allowed on the same keys."""
    keyexpr.validate_segment(ns)
    clash = workers.keys() & learners.keys()
    if clash:
        raise ValueError(f"login {sorted(clash)[0]!r} is both a worker's and a learner's")
    if not workers and not learners:
        raise ValueError("no --worker and no --learner: the router would admit nobody")
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    identities = [(login, wid, keyexpr.worker_uses(ns, wid)) for login, wid in workers.items()]
    identities += [(login, lid, keyexpr.learner_uses(ns, lid)) for login, lid in learners.items()]
    for login, _, uses in identities:
        own: list[str] = []
        for side, flow in _FLOWS:
            by_keys: dict[tuple[str, ...], list[str]] = {}
            for message, keys in getattr(uses, side).items():
                by_keys.setdefault(keys, []).append(message)
            for keys, messages in by_keys.items():
                rule_id = f"{login} {side} {' '.join(messages)}"
                rules.append(
                    {"id": rule_id, "messages": messages, "flows": [flow], "permission": "allow", "key_exprs": list(keys)}
                )
                own.append(rule_id)
        subjects.append({"id": login, "usernames": [login]})
        policies.append({"id": login, "rules": own, "subjects": [login]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def router_config(
    acl: dict[str, Any], listen: Sequence[str], users_file: str, tls_key: str | None = None, tls_cert: str | None = None
) -> dict[str, Any]:
    """A router listening on ``listen``, logins from ``users_file``, access control ``acl``,
    with TLS when given its key and certificate."""
    transport: dict[str, Any] = {"auth": {"usrpwd": {"dictionary_file": users_file}}}
    if tls_key and tls_cert:
        transport = {"link": {"tls": {"listen_private_key": tls_key, "listen_certificate": tls_cert}}, **transport}
    return {
        "mode": "router",
        "listen": {"endpoints": list(listen)},
        "scouting": {"multicast": {"enabled": False}},
        "transport": transport,
        "access_control": acl,
    }


def client_config(connect: Sequence[str], login: str, password: str, tls_ca: str | None = None) -> dict[str, Any]:
    """A client of the router at ``connect`` logging in as ``login``, checking the router's
    TLS certificate against ``tls_ca`` when given."""
    transport: dict[str, Any] = {"auth": {"usrpwd": {"user": login, "password": password}}}
    if tls_ca:
        transport = {"link": {"tls": {"root_ca_certificate": tls_ca}}, **transport}
    return {
        "mode": "client",
        "connect": {"endpoints": list(connect)},
        "scouting": {"multicast": {"enabled": False}},
        "transport": transport,
    }


def listen_endpoints(args: AclArgs) -> list[str]:
    """``--listen``, or the default endpoint (QUIC when the router has a key)."""
    return list(args.listen) or [DEFAULT_LISTEN_ENCRYPTED if args.tls_key else DEFAULT_LISTEN]


def tls_endpoints(args: AclArgs) -> list[str]:
    """The endpoints the router listens on or the clients connect to that
    :data:`lookout.client.transport.RACY_LINK_PROTOCOLS` warns of, each once."""
    return racy_endpoints([*listen_endpoints(args), *args.router])


def client_endpoints(listen: Sequence[str]) -> list[str]:
    """The listen endpoints with an every-interface host replaced by ``127.0.0.1``."""
    out = []
    for endpoint in listen:
        proto, _, address = endpoint.partition("/")
        host, _, port = address.rpartition(":")
        out.append(f"{proto}/127.0.0.1:{port}" if host in _ANY_HOST else endpoint)
    return out


def read_users(path: Path) -> dict[str, str]:
    """``{user: password}`` of a dictionary file; ``{}`` when there is none."""
    if not path.is_file():
        return {}
    users = {}
    for line in path.read_text().splitlines():
        user, sep, password = line.partition(":")
        if sep and user:
            users[user] = password
    return users


# --------------------------------------------------------------------------- files
def command_line(args: AclArgs) -> str:
    """The ``lookout acl`` command that writes what ``args`` does (the files' first comment)."""
    words = ["lookout", "acl", "--namespace", args.namespace]
    words += [w for spec in args.worker for w in ("--worker", spec)]
    words += [w for spec in args.learner for w in ("--learner", spec)]
    words += [w for endpoint in args.listen for w in ("--listen", endpoint)]
    words += [w for endpoint in args.router for w in ("--router", endpoint)]
    words += ["--users-file", args.users_file] if args.users_file else []
    for flag, value in (("--tls-key", args.tls_key), ("--tls-cert", args.tls_cert), ("--tls-ca", args.tls_ca)):
        words += [flag, value] if value else []
    words += [] if args.credentials else ["--no-credentials"]
    return shlex.join(words)


#: Longest line :func:`json5` writes a value on one line in.
LINE_WIDTH = 110


def json5(value: Any, indent: str = "") -> str:
    """``value`` in JSON5 as ``docs/zenoh/`` writes it: bare keys, trailing commas, and on one
    line whatever fits in :data:`LINE_WIDTH` characters."""
    if isinstance(value, dict):
        items = [(key if key.isidentifier() else json.dumps(key), item) for key, item in value.items()]
        inline = "{ " + ", ".join(f"{key}: {json5(item)}" for key, item in items) + " }" if items else "{}"
        if len(indent) + len(inline) <= LINE_WIDTH and "\n" not in inline:
            return inline
        inner = indent + "  "
        return "{\n" + "".join(f"{inner}{key}: {json5(item, inner)},\n" for key, item in items) + indent + "}"
    if isinstance(value, list):
        inline = "[" + ", ".join(json5(item) for item in value) + "]"
        if len(indent) + len(inline) <= LINE_WIDTH and "\n" not in inline:
            return inline
        inner = indent + "  "
        return "[\n" + "".join(f"{inner}{json5(item, inner)},\n" for item in value) + indent + "]"
    return json.dumps(value)


def json5_text(value: dict[str, Any], comment: Sequence[str]) -> str:
    """``value`` in JSON5 after ``//`` comment lines."""
    head = "".join(f"// {line}".rstrip() + "\n" for line in comment)
    return head + json5(value) + "\n"


def _write_private(path: Path, text: str) -> None:
    """Writes ``text`` to ``path`` readable by its owner only (it holds passwords)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as out:
        out.write(text)
    os.chmod(path, 0o600)


def router_text(args: AclArgs, workers: Mapping[str, str], learners: Mapping[str, str], users_file: str) -> str:
    """The router config file's text."""
    acl = access_control(args.namespace, workers, learners)
    config = router_config(acl, listen_endpoints(args), users_file, args.tls_key, args.tls_cert)
    comment = [
        f"Written by `{command_line(args)}` (lookout.commands.acl).",
        "",
        f"A Zenoh router for namespace {args.namespace!r}: logins from the dictionary file, and access",
        "control in which each login may send, declare and receive only on the keys of its own",
        "worker or learner id (lookout.wire.keyexpr.worker_uses / learner_uses); whatever no rule",
        "allows is dropped. Rule '<login> sends ...' is what may enter from that login (ingress),",
        "'<login> receives ...' what may be delivered to it (egress). Workers and learners connect",
        "to this router as clients; run it with `lookout-router --config <this file>`.",
        "Limits (docs/security.md): the ACL sees keys, not payloads, so a control request naming",
        "another learner (a Close of its session, which the capability check refuses, or an Open",
        "in its name) still reaches the worker; and it holds only on links to this router: keep",
        "workers from listening to learners directly, and learners to their own learner id.",
    ]
    return json5_text(config, comment)


def write(args: AclArgs) -> list[Path]:
    """Writes the files of ``args`` (see the module docs); returns their paths."""
    if bool(args.tls_key) != bool(args.tls_cert):
        raise ValueError("--tls-key and --tls-cert go together: the router needs both for TLS")
    workers = parse_identities(args.worker, WORKER_PREFIX, "--worker")
    learners = parse_identities(args.learner, LEARNER_PREFIX, "--learner")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    users_path = out / USERS_FILE
    users_file = args.users_file or str(users_path.resolve())
    router = out / ROUTER_FILE
    text = router_text(args, workers, learners, users_file)
    router.write_text(text)
    written = [router]
    if not args.credentials:
        return written
    known = read_users(users_path)
    passwords = {login: known.get(login) or secrets.token_urlsafe(18) for login in [*workers, *learners]}
    _write_private(users_path, "".join(f"{login}:{pw}\n" for login, pw in passwords.items()))
    written.append(users_path)
    connect = args.router or client_endpoints(listen_endpoints(args))
    for kind, identities in (("worker", workers), ("learner", learners)):
        for login, ident in identities.items():
            path = out / f"{kind}-{ident}.json5"
            comment = [
                f"Written by `{command_line(args)}`: {kind} {ident!r} of namespace {args.namespace!r}, logging in",
                f"to the router as {login!r}. Readable by its owner only: it holds the password.",
            ]
            _write_private(path, json5_text(client_config(connect, login, passwords[login], args.tls_ca), comment))
            written.append(path)
    return written


def run(args: AclArgs) -> int:
    """``lookout acl``: writes the files and says how to use them; 2 on a bad argument."""
    try:
        written = write(args)
    except ValueError as err:
        print(f">> [acl] {err}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    if tls := tls_endpoints(args):
        print(f">> [acl] warning: {', '.join(tls)}: {RACY_LINK_WARNING}", file=sys.stderr)
    if args.credentials:
        out, ns = Path(args.out), args.namespace
        print(f"\nrouter:   lookout-router --config {out / ROUTER_FILE}", file=sys.stderr)
        for spec in args.worker:
            wid = spec.partition("=")[0]
            print(f"worker:   lookout-worker --namespace {ns} --id {wid} --config {out / f'worker-{wid}.json5'}", file=sys.stderr)
        for spec in args.learner:
            lid = spec.partition("=")[0]
            cfg = out / f"learner-{lid}.json5"
            print(f"learner:  lookout train --namespace {ns} --learner-id {lid} --config {cfg} ...   (also eval, experiment, "
                  "bench, report)", file=sys.stderr)
            print(f"          ZenohVecEnv(..., namespace={ns!r}, learner_id={lid!r}, zenoh_config={str(cfg)!r})", file=sys.stderr)
        if args.learner:
            print("          one process per learner id at a time; lookout status needs no --learner-id", file=sys.stderr)
    return 0


COMMAND = Command("acl", "write a router config with per-identity Zenoh access control and logins", AclArgs, run)
