"""A userspace delay line: what ``tc netem`` does to a link (delay, jitter, loss), for kernels
built without ``sch_netem``.

An ``iptables`` rule hands every packet of a host's ``eth0`` to netfilter queue 0
(``NFQUEUE``); this program, running in that host's namespace, holds each packet in the kernel
(it reads only the packet's id, never its bytes) and tells the kernel to let it pass
(``NF_ACCEPT``) once its delay is over, or drops it (``NF_DROP``) with the loss probability.
The delay of a packet is ``delay_ms`` plus a uniform draw in ``[-jitter_ms, +jitter_ms]``,
never before the previous packet (a link keeps its order; netem's jitter may reorder). TCP
sees real delay and real loss (a dropped segment is retransmitted), as with netem.

Speaks nfnetlink_queue over a raw netlink socket (``linux/netfilter/nfnetlink_queue.h``), so it
needs no library. ``python -m lookout.commands.bench.delayline --delay-ms 10 --jitter-ms 1
--loss-pct 1`` runs it until SIGTERM; the rule's ``--queue-bypass`` lets packets through
when it is not running.
"""

from __future__ import annotations

import argparse
import heapq
import os
import random
import select
import signal
import socket
import struct
import sys
import time

NETLINK_NETFILTER = 12
NFNL_SUBSYS_QUEUE = 3
NFQNL_MSG_PACKET, NFQNL_MSG_VERDICT, NFQNL_MSG_CONFIG = 0, 1, 2
NFQA_PACKET_HDR, NFQA_VERDICT_HDR = 1, 2
NFQA_CFG_CMD, NFQA_CFG_PARAMS, NFQA_CFG_QUEUE_MAXLEN = 1, 2, 3
NFQNL_CFG_CMD_BIND = 1
NFQNL_COPY_META = 1
NLM_F_REQUEST, NLM_F_ACK = 1, 4
NLMSG_ERROR = 2
NF_DROP, NF_ACCEPT = 0, 1
#: Packets the kernel may hold for us at once (its default, 1024, is short at 50 ms).
QUEUE_MAXLEN = 65536
SOL_NETLINK, NETLINK_NO_ENOBUFS = 270, 5
RCVBUF_BYTES = 8 << 20
#: How long to wait for a packet when none is held, s (how soon SIGTERM is seen).
IDLE_WAIT_S = 0.2
#: ``SCHED_FIFO`` priority of the delay line (low: it only has to beat normal processes).
REALTIME_PRIORITY = 10


def attr(kind: int, payload: bytes) -> bytes:
    """One netlink attribute, padded to 4 bytes."""
    head = struct.pack("=HH", 4 + len(payload), kind)
    return head + payload + b"\0" * (-len(payload) % 4)


def message(msg_type: int, queue: int, attrs: bytes, flags: int = NLM_F_REQUEST) -> bytes:
    """An nfnetlink_queue message: netlink header, nfgenmsg (family unspec, queue number), attributes."""
    body = struct.pack("!BBH", socket.AF_UNSPEC, 0, queue) + attrs
    return struct.pack("=IHHII", 16 + len(body), (NFNL_SUBSYS_QUEUE << 8) | msg_type, flags, 0, 0) + body


def bind_messages(queue: int) -> list[bytes]:
    """Bind ``queue``, copy metadata only, and lengthen the queue."""
    return [
        message(NFQNL_MSG_CONFIG, queue, attr(NFQA_CFG_CMD, struct.pack("!BBH", NFQNL_CFG_CMD_BIND, 0, socket.AF_INET)), NLM_F_REQUEST | NLM_F_ACK),
        message(NFQNL_MSG_CONFIG, queue, attr(NFQA_CFG_PARAMS, struct.pack("!IB", 0, NFQNL_COPY_META)), NLM_F_REQUEST | NLM_F_ACK),
        message(NFQNL_MSG_CONFIG, queue, attr(NFQA_CFG_QUEUE_MAXLEN, struct.pack("!I", QUEUE_MAXLEN)), NLM_F_REQUEST | NLM_F_ACK),
    ]


def verdict(queue: int, packet_id: int, accept: bool) -> bytes:
    return message(NFQNL_MSG_VERDICT, queue, attr(NFQA_VERDICT_HDR, struct.pack("!II", NF_ACCEPT if accept else NF_DROP, packet_id)))


def packet_ids(data: bytes) -> list[int]:
    """The packet ids of the queued-packet messages in one netlink read; raises on a netlink
    error reply (a failed bind names its errno)."""
    ids, at = [], 0
    while at + 16 <= len(data):
        length, msg_type = struct.unpack_from("=IH", data, at)
        if msg_type == NLMSG_ERROR:
            errno = -struct.unpack_from("=i", data, at + 16)[0]
            if errno:
                raise OSError(errno, f"nfnetlink_queue refused a request (errno {errno})")
        elif msg_type == (NFNL_SUBSYS_QUEUE << 8) | NFQNL_MSG_PACKET:
            ids += packet_header_ids(data[at + 20: at + length])
        at += (length + 3) & ~3
    return ids


def packet_header_ids(attrs: bytes) -> list[int]:
    at = 0
    while at + 4 <= len(attrs):
        length, kind = struct.unpack_from("=HH", attrs, at)
        if kind & 0x3FFF == NFQA_PACKET_HDR:
            return [struct.unpack_from("!I", attrs, at + 4)[0]]
        at += (length + 3) & ~3
    return []


class DelayLine:
    """The schedule: when each held packet leaves, or that it is dropped."""

    def __init__(self, delay_ms: float, jitter_ms: float, loss_pct: float, seed: int) -> None:
        if delay_ms < 0 or jitter_ms < 0 or jitter_ms > delay_ms or not 0 <= loss_pct < 100:
            raise ValueError(f"need 0 <= jitter_ms <= delay_ms and 0 <= loss_pct < 100, got {delay_ms=}, {jitter_ms=}, {loss_pct=}")
        self.delay_s, self.jitter_s, self.loss = delay_ms / 1000, jitter_ms / 1000, loss_pct / 100
        self.rng = random.Random(seed)
        self.last_release_s = 0.0
        self.held: list[tuple[float, int]] = []  # (release time, packet id), a heap

    def arrive(self, packet_id: int, now_s: float) -> bool:
        """Schedules a packet that arrived at ``now_s``; False when it is to be dropped."""
        if self.rng.random() < self.loss:
            return False
        release = max(self.last_release_s, now_s + self.delay_s + self.rng.uniform(-self.jitter_s, self.jitter_s))
        self.last_release_s = release
        heapq.heappush(self.held, (release, packet_id))
        return True

    def due(self, now_s: float) -> list[int]:
        """The ids of the packets whose time has come, in order."""
        out = []
        while self.held and self.held[0][0] <= now_s:
            out.append(heapq.heappop(self.held)[1])
        return out

    def wait_s(self, now_s: float) -> float | None:
        return None if not self.held else max(0.0, self.held[0][0] - now_s)


def realtime() -> None:
    """Runs this process under ``SCHED_FIFO`` where it may, so that a packet leaves on time
    on a loaded host (a normal process wakes up late there, and each late wake-up adds to the
    delay); otherwise keeps the normal policy."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
    except (PermissionError, OSError) as err:
        print(f">> [delayline] normal scheduling ({err}): delays may run long on a loaded host", file=sys.stderr)


def serve(line: DelayLine, queue: int) -> None:
    """Binds ``queue`` and runs the delay line until SIGTERM or SIGINT."""
    realtime()
    sock = socket.socket(socket.AF_NETLINK, socket.SOCK_RAW, NETLINK_NETFILTER)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
    sock.setsockopt(SOL_NETLINK, NETLINK_NO_ENOBUFS, 1)
    sock.bind((0, 0))
    for request in bind_messages(queue):
        sock.send(request)
        packet_ids(sock.recv(65536))
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    print(f">> [delayline] queue {queue} bound", file=sys.stderr, flush=True)
    while not stop:
        wait_s = line.wait_s(time.monotonic())
        ready, _, _ = select.select([sock], [], [], IDLE_WAIT_S if wait_s is None else wait_s)
        if ready:
            now = time.monotonic()
            for packet_id in packet_ids(sock.recv(1 << 20)):
                if not line.arrive(packet_id, now):
                    sock.send(verdict(queue, packet_id, accept=False))
        for packet_id in line.due(time.monotonic()):
            sock.send(verdict(queue, packet_id, accept=True))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m lookout.commands.bench.delayline", description=__doc__.splitlines()[0])
    p.add_argument("--delay-ms", type=float, required=True, help="one-way delay added to each packet, ms")
    p.add_argument("--jitter-ms", type=float, default=0.0, help="uniform jitter around the delay, +- ms")
    p.add_argument("--loss-pct", type=float, default=0.0, help="packets dropped, percent")
    p.add_argument("--queue", type=int, default=0, help="netfilter queue number")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    serve(DelayLine(a.delay_ms, a.jitter_ms, a.loss_pct, a.seed), a.queue)
    return 0


if __name__ == "__main__":
    sys.exit(main())
