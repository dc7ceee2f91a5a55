"""``lookout bench --wan``: ``ZenohVecEnv`` across network namespaces whose worker links have
the delay, jitter and loss of a wide-area network, against the model of
:mod:`lookout.commands.bench.wan_model`.

The grid: for each one-way delay in ``--wan-delays-ms`` (0 is the clean reference: no delay,
jitter or loss), each worker count in ``--workers`` (at most the topology's two worker hosts)
and each env count per worker in ``--wan-envs``, one "ZenohVecEnv WAN" cell
(:func:`lookout.commands.bench.lab.netns_sweep`) with every worker host's link impaired by
:mod:`lookout.commands.bench.wan_link` (jitter ``--wan-jitter-pct`` of the delay, loss
``--wan-loss-pct`` each way), so the learner <-> worker RTT is twice the delay. Writes
``<out>/wan.json`` (cells, model, machine load) and ``<out>/wan.md`` (the tables of
docs/performance.md's WAN section).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import tempfile
import time
from pathlib import Path

from lookout.commands.bench import netns, wan_link
from lookout.commands.bench.lab import netns_sweep
from lookout.commands.bench.wan_model import StepModel, envs_to_hide, fit

log = logging.getLogger("lookout.commands.bench.command")

ZENOH_WAN = "ZenohVecEnv WAN"
#: RTTs the "envs per host to hide it" table is given for, ms.
HIDE_RTTS_MS = (2.0, 20.0, 100.0)
#: Fewest steps a cell times: at long RTTs a cell runs longer than ``--seconds`` (200 steps of
#: 100 ms are 20 s), so that its p99 rests on more than a handful of steps.
MIN_TIMED_STEPS = 200
#: Shares of the step the RTT may take in that table.
HIDE_SHARES = (0.5, 0.2)


def delays_ms(text: str) -> list[float]:
    """``"0,1,10,50"`` -> ``[0.0, 1.0, 10.0, 50.0]``: one-way delays, ms, each >= 0, else an
    ``argparse`` error naming the value."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of delays in ms, e.g. 0,1,10,50") from None
    if not values or any(v < 0 or v != v for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: delays must be one or more numbers >= 0 (ms)")
    return values


def link_of(delay_ms: float, jitter_pct: float, loss_pct: float) -> wan_link.LinkImpairment:
    """The link of one grid row; delay 0 is the clean reference (no jitter, no loss)."""
    if delay_ms == 0:
        return wan_link.LinkImpairment(0.0)
    return wan_link.LinkImpairment(delay_ms, delay_ms * jitter_pct / 100.0, loss_pct)


def wan_cells(args, binary: Path | None) -> tuple[list[dict], list[dict], str | None]:
    """The grid (see the module docs); returns the cells, the skip reasons and the link backend.
    Bad jitter or loss is refused (ValueError naming it) before anything starts."""
    links = [link_of(delay, args.wan_jitter_pct, args.wan_loss_pct) for delay in args.wan_delays_ms]
    reason = netns.netns_skip_reason() if binary is not None else "no local lookout-worker binary to start in the namespaces"
    backend, why = (None, None) if reason else wan_link.link_backend()
    if reason or backend is None:
        return [], [{"backend": ZENOH_WAN, "reason": reason or why}], None
    netns.clean_stale()
    counts = [w for w in args.workers if w <= len(netns.WORKER_HOSTS)]
    cells: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="lookout-bench-wan-") as logs:
        topo = netns.Topology(Path(logs))
        try:
            topo.create()
            for link in links:
                for w in counts:
                    cells += wan_row(args, binary, topo, netns.WORKER_HOSTS[:w], link, backend)
        finally:
            topo.close()
    return cells, [], backend


def wan_row(
    args, binary: Path, topo: netns.Topology, hosts: tuple[str, ...], link: wan_link.LinkImpairment, backend: str,
) -> list[dict]:
    """The cells of one delay and worker count, with the link imposed on every host in ``hosts``;
    each records the configured RTT and the measured one (the slowest host's TCP round trip p50,
    :func:`lookout.commands.bench.wan_link.rtt_p50_ms`), which the model uses."""
    log.info(">> [bench] WAN: %s on %d worker host(s)", "clean links" if link.clean else link, len(hosts))
    procs = {} if link.clean else {h: wan_link.impair(topo, h, link, backend) for h in hosts}
    try:
        rtt_ms = max(wan_link.rtt_p50_ms(topo, h) for h in hosts)
        seconds = max(args.seconds, MIN_TIMED_STEPS * link.rtt_ms / 1000.0)
        cells = netns_sweep(args, binary, topo, hosts, args.wan_envs, backend=ZENOH_WAN, seconds=seconds)
    finally:
        for h, proc in procs.items():
            wan_link.lift(topo, h, backend, proc)
    for c in cells:
        c.update(
            delay_ms=link.delay_ms, rtt_ms=link.rtt_ms, rtt_measured_ms=rtt_ms, jitter_ms=link.jitter_ms, loss_pct=link.loss_pct,
            link_backend=None if link.clean else backend, step_mean_s=c["envs"] / c["env_steps_per_s"],
        )
    return cells


#: What each fitted model is fitted to: the step time's median and its mean (envs / throughput).
FITS = {"p50": lambda c: c["step_p50_us"] / 1e6, "mean": lambda c: c["step_mean_s"]}


def models(cells: list[dict]) -> dict[int, dict[str, StepModel]]:
    """For each worker count with RTT = 0 cells at two or more env counts, the step model fitted
    to their p50 and to their mean step time (:data:`FITS`)."""
    out = {}
    for w in sorted({c["workers"] for c in cells}):
        clean = [c for c in cells if c["workers"] == w and c["rtt_ms"] == 0]
        if len({c["envs_per_worker"] for c in clean}) >= 2:
            out[w] = {name: fit([c["envs_per_worker"] for c in clean], [of(c) for c in clean]) for name, of in FITS.items()}
    return out


def predict(model: StepModel, cell: dict) -> float:
    """The model's step time for ``cell``, s: its slowest host (``placement``) at the RTT measured."""
    return model.slowest_step_s(cell["rtt_measured_ms"] / 1000.0, cell["placement"])


def hide_table(fitted: dict[int, dict[str, StepModel]]) -> list[dict]:
    """For each worker count and RTT of :data:`HIDE_RTTS_MS`, the envs per host at which the RTT
    is each share of :data:`HIDE_SHARES` of the step, by each fit."""
    return [
        {"workers": w, "rtt_ms": rtt, "fit": name, **{f"envs_at_{round(s * 100)}pct": envs_to_hide(m, rtt / 1000.0, s) for s in HIDE_SHARES}}
        for w, fits in fitted.items() for rtt in HIDE_RTTS_MS for name, m in fits.items()
    ]


def retransmit_share(c: dict) -> float | None:
    """Estimated share of a lossy cell's steps that waited for a TCP retransmission:
    ``(mean - p50) / (p99 - p50)``, the extra mean time over what such a step costs (a lost
    segment costs about the p99, an RTO of 200 ms or more); None on a loss-free link."""
    if not c.get("loss_pct") or c["step_p99_us"] <= c["step_p50_us"]:
        return None
    return max(0.0, (c["step_mean_s"] * 1e6 - c["step_p50_us"]) / (c["step_p99_us"] - c["step_p50_us"]))


def cell_row(c: dict, fits: dict[str, StepModel] | None) -> str:
    """One cell's row: measured, and each fit's prediction (``-`` without a fit)."""
    if fits is None:
        model = "- | - | - | -"
    else:
        p50_s, mean_s = predict(fits["p50"], c), predict(fits["mean"], c)
        model = f"{p50_s * 1000:.2f} | {c['step_p50_us'] / 1e6 / p50_s:.2f} | {c['envs'] / mean_s:,.0f} | {c['env_steps_per_s'] * mean_s / c['envs']:.2f}"
    return (
        f"| {c['rtt_ms']:g} | {c['rtt_measured_ms']:.2f} | {c['workers']} | {c['envs_per_worker']} | "
        f"{c['step_p50_us'] / 1000:.2f} | {c['step_p99_us'] / 1000:.1f} | {c['step_mean_s'] * 1000:.2f} | {c['env_steps_per_s']:,.0f} | "
        f"{model} | {'-' if (hit := retransmit_share(c)) is None else f'{hit * 100:.1f}'} | {c['worker_losses']} | {c['load1_before']:.1f} |"
    )


def markdown(result: dict) -> str:
    """The WAN tables: measured vs model per cell, the fitted models, the envs that hide an RTT."""
    lines = [
        f"WAN grid, {result['started']}; link backend: {result['link_backend']}; load average "
        f"{' / '.join(f'{v:.2f}' for v in result['load_avg_start'])} at start, "
        f"{' / '.join(f'{v:.2f}' for v in result['load_avg_end'])} at end.", "",
        "| RTT ms | measured | workers | envs/worker | step p50 ms | p99 ms | mean ms | env-steps/s "
        "| model p50 ms | p50 / model | model env-steps/s | measured / model | retransmit % | losses | load |",
        "|" + "---:|" * 15,
    ]
    fitted = {int(w): {name: StepModel(**m) for name, m in fits.items()} for w, fits in result["models"].items()}
    lines += [cell_row(c, fitted.get(c["workers"])) for c in result["cells"]]
    lines += ["", "| workers | fit to | t_fixed ms | t_env us/env |", "|---:|---|---:|---:|"]
    lines += [f"| {w} | {name} | {m.fixed_s * 1000:.3f} | {m.env_s * 1e6:.2f} |" for w, fits in fitted.items() for name, m in fits.items()]
    lines += ["", "| workers | RTT ms | fit to | envs/host for RTT <= 50 % of step | for RTT <= 20 % |", "|---:|---:|---|---:|---:|"]
    lines += [f"| {h['workers']} | {h['rtt_ms']:g} | {h['fit']} | {h['envs_at_50pct']} | {h['envs_at_20pct']} |" for h in result["hide"]]
    if result["skipped"]:
        lines += [""] + [f"- skipped {s['backend']}: {s['reason']}" for s in result["skipped"]]
    return "\n".join(lines) + "\n"


def run_wan(args, binary: Path | None) -> dict:
    """Runs the grid, writes ``wan.json`` and ``wan.md`` to ``args.out``; returns the result."""
    started, load_start = time.strftime("%Y-%m-%d %H:%M:%S"), list(os.getloadavg())
    cells, skipped, backend = wan_cells(args, binary)
    fitted = models(cells)
    result = {
        "started": started,
        "args": {"delays_ms": args.wan_delays_ms, "envs": args.wan_envs, "workers": args.workers,
                 "jitter_pct": args.wan_jitter_pct, "loss_pct": args.wan_loss_pct, "seconds": args.seconds, "warmup_s": args.warmup_s},
        "link_backend": backend,
        "load_avg_start": load_start,
        "load_avg_end": list(os.getloadavg()),
        "cells": cells,
        "skipped": skipped,
        "models": {w: {name: vars(m) for name, m in fits.items()} for w, fits in fitted.items()},
        "hide": hide_table(fitted),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "wan.json").write_text(json.dumps(result, indent=2))
    (args.out / "wan.md").write_text(markdown(result))
    return result
