"""The report of ``lookout bench``: ratios measured in one run, issue 4's and issue 23's targets
against the measured values, the markdown tables (``bench.md``) and the plot (``bench.png``).

Everything here reads the result dict that ``bench.json`` holds; nothing is measured.
"""

from __future__ import annotations

from pathlib import Path

from lookout.commands.bench.cell import DUMMY, PING_PONG, RUST_SIM, SUBPROC, ZENOH, ZENOH_NETNS

#: Order of the methods in tables and legends.
METHODS = (ZENOH, ZENOH_NETNS, PING_PONG, DUMMY, SUBPROC, RUST_SIM)


def _rates(cells: list[dict]) -> dict[tuple[str, int | None, int], float]:
    return {(c["backend"], c["workers"], c["envs_per_worker"]): c["env_steps_per_s"] for c in cells}


def ratios(cells: list[dict]) -> list[dict]:
    """Env-steps/s ratios at each env count per worker where both cells exist: one loopback
    worker over each Python baseline (same total envs), the namespaces over loopback (same
    worker count), and two loopback workers over one (twice the envs)."""
    rate = _rates(cells)
    envs = sorted({c["envs_per_worker"] for c in cells})
    pairs = [
        ((ZENOH, 1), (SUBPROC, None)),
        ((ZENOH, 1), (DUMMY, None)),
        ((ZENOH, 1), (PING_PONG, None)),
        ((ZENOH_NETNS, 1), (ZENOH, 1)),
        ((ZENOH_NETNS, 2), (ZENOH, 2)),
        ((ZENOH, 2), (ZENOH, 1)),
    ]
    out = []
    for n in envs:
        for (top, top_w), (base, base_w) in pairs:
            if (top, top_w, n) in rate and (base, base_w, n) in rate:
                out.append({
                    "ratio": f"{label(top, top_w)} / {label(base, base_w)}",
                    "envs_per_worker": n,
                    "env_steps_per_s_ratio": rate[(top, top_w, n)] / rate[(base, base_w, n)],
                })
    return out


def label(backend: str, workers: int | None) -> str:
    """A method and its worker count, as tables and legends name it."""
    return backend if workers is None else f"{backend} x{workers}"


def targets(cells: list[dict], ppo: dict | None) -> list[dict]:
    """Issue 4's and issue 23's targets (one loopback worker) with the measured values; a
    target whose cell was not measured in this run says so (``measured`` None, ``met`` None)."""
    cell = {(c["backend"], c["workers"], c["envs_per_worker"]): c for c in cells}
    zen8, zen64 = cell.get((ZENOH, 1, 8)), cell.get((ZENOH, 1, 64))
    sub8, sub64 = cell.get((SUBPROC, None, 8)), cell.get((SUBPROC, None, 64))
    ping8, dummy64 = cell.get((PING_PONG, None, 8)), cell.get((DUMMY, None, 64))
    out = []

    def add(target: str, measured: float | None, threshold_met, shown) -> None:
        if measured is None:
            out.append({"target": target, "measured": None, "met": None, "shown": "not measured in this run"})
        else:
            out.append({"target": target, "measured": measured, "met": bool(threshold_met(measured)), "shown": shown(measured)})

    add("1 worker, 64 envs: >= 300,000 env-steps/s", zen64 and zen64["env_steps_per_s"], lambda v: v >= 300_000, lambda v: f"{v:,.0f}")
    add("1 worker, 8 envs: p50 step() <= 250 us", zen8 and zen8["step_p50_us"], lambda v: v <= 250, lambda v: f"{v:.1f} us")
    add(
        "64 envs: >= 10x SubprocVecEnv env-steps/s",
        zen64 and sub64 and zen64["env_steps_per_s"] / sub64["env_steps_per_s"], lambda v: v >= 10, lambda v: f"{v:.1f}x",
    )
    add(
        "8 envs: faster than SubprocVecEnv",
        zen8 and sub8 and zen8["env_steps_per_s"] / sub8["env_steps_per_s"], lambda v: v > 1, lambda v: f"{v:.1f}x",
    )
    add("thesis PPO: rollout <= 10% of wall time", ppo and ppo["rollout_fraction"], lambda v: v <= 0.10, lambda v: f"{100 * v:.1f}%")
    add(
        "8 envs: p50 step() <= 1.2x the raw Zenoh ping-pong's",
        zen8 and ping8 and zen8["step_p50_us"] / ping8["step_p50_us"], lambda v: v <= 1.2, lambda v: f"{v:.2f}x",
    )
    add(
        "64 envs: >= 0.5x DummyVecEnv's no-op env-steps/s",
        zen64 and dummy64 and zen64["env_steps_per_s"] / dummy64["env_steps_per_s"], lambda v: v >= 0.5, lambda v: f"{v:.2f}x",
    )
    return out


def _sorted_cells(cells: list[dict]) -> list[dict]:
    return sorted(cells, key=lambda c: (METHODS.index(c["backend"]), c["workers"] or 0, c["envs_per_worker"]))


def markdown(result: dict) -> str:
    """The report as markdown: the sweep table, ratios, the PPO split, targets, skips."""
    facts = result["machine"]
    a = result["args"]
    lines = [
        f"# lookout bench ({result['started']})",
        "",
        f"{facts['cpu_model']}, {facts['usable_cores']} cores, {facts['memory_gib']} GiB; load average "
        f"{facts['load_avg_start'][0]:.2f} at start, {facts['load_avg_end'][0]:.2f} at end; "
        f"{a['seconds']:g} s per cell after {a['warmup_s']:g} s warm-up; workers: {result['workers']}. "
        "load: the 1-minute load average before the cell (the bench's own processes included).",
        "",
        "| method | workers | envs/worker | envs | env-steps/s | p50 us | p99 us | worker p50 us | load |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]

    def us(v: float | None) -> str:
        return "-" if v is None else f"{v:.1f}"

    for c in _sorted_cells(result["cells"]):
        workers = "-" if c["workers"] is None else str(c["workers"])
        load = f"{c['load1_before']:.1f}" if "load1_before" in c else "-"
        lines.append(
            f"| {c['backend']} | {workers} | {c['envs_per_worker']} | {c['envs']} | {c['env_steps_per_s']:,.0f} "
            f"| {us(c['step_p50_us'])} | {us(c['step_p99_us'])} | {us(c.get('worker_step_p50_us'))} | {load} |"
        )
    if result["ratios"]:
        lines += ["", "| ratio of env-steps/s | envs/worker | ratio |", "|---|---:|---:|"]
        for r in result["ratios"]:
            lines.append(f"| {r['ratio']} | {r['envs_per_worker']} | {r['env_steps_per_s_ratio']:.2f}x |")
    ppo = result["ppo"]
    if ppo is not None:
        lines += [
            "",
            f"PPO `thesis` on {ZENOH} ({ppo['iterations']} iteration(s), {ppo['env_steps']:,} env steps, {ppo['wall_s']:.1f} s):",
            "",
            "| rollout s | update s | rollout fraction | env step s (of rollout) | rollout env-steps/s |",
            "|---:|---:|---:|---:|---:|",
            f"| {ppo['rollout_s']:.2f} | {ppo['update_s']:.2f} | {100 * ppo['rollout_fraction']:.1f}% "
            f"| {ppo['env_step_s']:.2f} ({100 * ppo['env_step_fraction_of_rollout']:.0f}%) | {ppo['rollout_env_steps_per_s']:,.0f} |",
        ]
    lines += ["", "| target | measured | met |", "|---|---:|---|"]
    for t in result["targets"]:
        met = "-" if t["met"] is None else ("yes" if t["met"] else "no")
        lines.append(f"| {t['target']} | {t['shown']} | {met} |")
    if result["skipped"]:
        lines += ["", "Skipped:", ""]
        lines += [f"- {s['backend']}: {s['reason']}" for s in result["skipped"]]
    return "\n".join(lines) + "\n"


def plot(result: dict, path: Path) -> None:
    """``bench.png``: env-steps/s and p50 ``step()`` latency against envs per worker (log-log),
    one line per method and worker count."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.ticker
        import matplotlib.pyplot as plt
    except ImportError as err:
        raise ImportError("the bench plot needs matplotlib: pip install 'lookout[report]'") from err

    series: dict[str, list[dict]] = {}
    for c in _sorted_cells(result["cells"]):
        series.setdefault(label(c["backend"], c["workers"]), []).append(c)
    fig, (rate_ax, lat_ax) = plt.subplots(1, 2, figsize=(12, 4.8))
    for name, cells in series.items():
        x = [c["envs_per_worker"] for c in cells]
        style = "--" if cells[0]["backend"] in (DUMMY, SUBPROC, RUST_SIM, PING_PONG) else "-"
        rate_ax.plot(x, [c["env_steps_per_s"] for c in cells], style, marker="o", label=name)
        timed = [c for c in cells if c["step_p50_us"] is not None]
        if timed:
            lat_ax.plot([c["envs_per_worker"] for c in timed], [c["step_p50_us"] for c in timed], style, marker="o", label=name)
    envs = sorted({c["envs_per_worker"] for c in result["cells"]})
    for ax, ylabel in ((rate_ax, "env-steps/s seen by Python"), (lat_ax, "p50 step() latency, us")):
        ax.set_xscale("log", base=2)
        ax.set_xticks(envs, [str(n) for n in envs])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.set_yscale("log")
        ax.set_xlabel("envs per worker (baselines: envs)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    lat_ax.legend(*rate_ax.get_legend_handles_labels(), fontsize=8, loc="upper left")
    load = result["machine"]["load_avg_start"][0]
    fig.suptitle(f"lookout bench {result['started']} (load average {load:.2f} at start)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
