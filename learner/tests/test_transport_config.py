"""The learner's Zenoh config (``lookout.client.transport.make_config``): endpoints over a link
Zenoh 1.10 drops under load (``tls/``) are named in a warning, in either form Zenoh takes
endpoints in (a list, or one list per mode); ``quic/`` and ``tcp/`` ones are not."""

from __future__ import annotations

import logging

import pytest

from lookout.client.transport import config_endpoints, make_config, racy_endpoints


@pytest.mark.parametrize(
    ("config", "named"),
    [
        ({"mode": "client", "connect": {"endpoints": ["tls/10.0.0.2:7447", "quic/10.0.0.3:7447"]}}, ["tls/10.0.0.2:7447"]),
        ({"mode": "peer", "listen": {"endpoints": {"peer": ["tls/0.0.0.0:7447"], "router": ["tcp/0.0.0.0:7448"]}}},
         ["tls/0.0.0.0:7447"]),
        ({"mode": "client", "connect": {"endpoints": ["quic/10.0.0.3:7447", "tcp/10.0.0.4:7447"]}}, []),
    ],
)
def test_tls_endpoints_are_named_in_a_warning(caplog, config: dict, named: list[str]) -> None:
    with caplog.at_level(logging.WARNING, logger="lookout.transport"):
        built = make_config(config, multicast=False)
    assert racy_endpoints(config_endpoints(built)) == named
    warnings = [r.getMessage() for r in caplog.records if "eclipse-zenoh/zenoh#2557" in r.getMessage()]
    assert len(warnings) == (1 if named else 0)
    if named:
        assert warnings[0].startswith(f">> [learner] {', '.join(named)}: ") and "quic/" in warnings[0]
