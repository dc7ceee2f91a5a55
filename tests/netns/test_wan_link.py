"""The WAN link of :mod:`lookout.commands.bench.wan_link` really delays: a TCP round trip from
the learner host to an impaired worker host takes at least the configured RTT, and is short
again once the link is lifted. Skips, with the reason, where neither ``tc netem`` nor the
NFQUEUE delay line works."""

from __future__ import annotations

import pytest

from lookout.commands.bench import wan_link


@pytest.fixture
def backend(netns_ready) -> str:
    found, why = wan_link.link_backend()
    if found is None:
        pytest.skip(why)
    return found


def test_an_impaired_link_adds_its_round_trip_until_lifted(topology, backend: str) -> None:
    clean_ms = wan_link.rtt_p50_ms(topology, "w1")
    link = wan_link.LinkImpairment(delay_ms=10.0, jitter_ms=1.0)
    proc = wan_link.impair(topology, "w1", link, backend)
    impaired_ms = wan_link.rtt_p50_ms(topology, "w1")
    wan_link.lift(topology, "w1", backend, proc)
    lifted_ms = wan_link.rtt_p50_ms(topology, "w1")
    print(f"{backend}: RTT p50 {clean_ms:.2f} ms clean, {impaired_ms:.2f} ms at {link.rtt_ms:g} ms configured, {lifted_ms:.2f} ms lifted")
    assert link.rtt_ms - 2 * link.jitter_ms <= impaired_ms < link.rtt_ms + 15.0
    assert lifted_ms < 5.0
