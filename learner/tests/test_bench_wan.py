"""The WAN grid's pieces that need no namespace: the step model and its fit, how many envs
hide an RTT, the flags' parsing, the link's validation and netem arguments, the delay line's
schedule and its netlink messages, and the WAN tables on made-up cells."""

from __future__ import annotations

import argparse
import struct

import pytest

from lookout.commands.bench import delayline, wan, wan_link
from lookout.commands.bench.wan_link import LinkImpairment
from lookout.commands.bench.wan_model import StepModel, envs_to_hide, fit
from lookout.commands.cli import main


# --------------------------------------------------------------------------- the model
def test_a_step_waits_for_its_slowest_host() -> None:
    model = StepModel(fixed_s=0.001, env_s=10e-6)
    assert model.step_s(0.02, 100) == pytest.approx(0.02 + 0.001 + 0.001)
    assert model.slowest_step_s(0.02, [100, 300]) == pytest.approx(model.step_s(0.02, 300))
    with pytest.raises(ValueError, match="empty placement"):
        model.slowest_step_s(0.02, [])


def test_the_fit_recovers_a_line_and_refuses_one_env_count() -> None:
    truth = StepModel(fixed_s=0.0004, env_s=3e-6)
    envs = [8, 64, 256]
    fitted = fit(envs, [truth.step_s(0.0, n) for n in envs])
    assert fitted.fixed_s == pytest.approx(truth.fixed_s) and fitted.env_s == pytest.approx(truth.env_s)
    with pytest.raises(ValueError, match="two or more env counts"):
        fit([64, 64], [0.001, 0.001])


def test_envs_to_hide_an_rtt_solve_the_share() -> None:
    model = StepModel(fixed_s=0.001, env_s=10e-6)
    n = envs_to_hide(model, 0.02, 0.5)  # 20 ms <= half the step: 1 ms + 10 us x n >= 20 ms
    assert n == 1900
    assert 0.02 <= 0.5 * model.step_s(0.02, n) and 0.02 > 0.5 * model.step_s(0.02, n - 1)
    assert envs_to_hide(model, 0.02, 0.2) == 7900  # 4 x 20 ms - 1 ms = 79 ms of envs
    assert envs_to_hide(model, 0.0001, 0.5) == 1  # hidden by the fixed cost alone
    assert envs_to_hide(StepModel(0.0, 0.0), 0.02, 0.5) is None
    with pytest.raises(ValueError, match="share"):
        envs_to_hide(model, 0.02, 1.0)


# --------------------------------------------------------------------------- flags, link
def test_delays_parse_and_bad_ones_are_named() -> None:
    assert wan.delays_ms("0,1,10,50") == [0.0, 1.0, 10.0, 50.0]
    assert wan.delays_ms("2.5") == [2.5]
    for bad in ("", "1,x", "-1", "nan"):
        with pytest.raises(argparse.ArgumentTypeError, match="delay|ms"):
            wan.delays_ms(bad)


def test_bench_refuses_a_bad_delay_list_by_name(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["bench", "--wan", "--wan-delays-ms", "1,fast"])
    assert "1,fast" in capsys.readouterr().err


def test_a_link_gives_netem_its_arguments_and_refuses_bad_values() -> None:
    link = LinkImpairment(delay_ms=10, jitter_ms=1, loss_pct=1)
    assert link.rtt_ms == 20
    assert link.netem_args() == ["delay", "10ms", "1ms", "loss", "1%"]
    assert wan.link_of(0, 10, 1).clean and not wan.link_of(1, 10, 0).clean
    assert wan.link_of(50, 10, 1) == LinkImpairment(50, 5, 1)
    for bad in ({"delay_ms": -1}, {"delay_ms": 1, "jitter_ms": 2}, {"delay_ms": 1, "loss_pct": 100}):
        with pytest.raises(ValueError, match="delay_ms"):
            LinkImpairment(**bad)


def test_bad_jitter_or_loss_is_refused_before_the_grid_starts() -> None:
    args = argparse.Namespace(wan_delays_ms=[0.0, 10.0], wan_jitter_pct=150.0, wan_loss_pct=1.0)
    with pytest.raises(ValueError, match="jitter_ms"):
        wan.wan_cells(args, binary=None)


def test_without_netem_or_iptables_the_reason_names_both(monkeypatch) -> None:
    monkeypatch.setattr(wan_link.shutil, "which", lambda name: None)
    assert wan_link.netem_skip_reason() == "no `tc` command (iproute2)"
    backend, why = wan_link.link_backend()
    assert backend is None and "`tc`" in why and "iptables-legacy" in why


# --------------------------------------------------------------------------- the delay line
def test_the_delay_line_holds_packets_in_order_and_drops_its_share() -> None:
    line = delayline.DelayLine(delay_ms=10, jitter_ms=2, loss_pct=1, seed=3)
    kept = [i for i in range(20000) if line.arrive(i, now_s=i * 1e-5)]
    assert 0.008 < 1 - len(kept) / 20000 < 0.012
    assert line.due(0.0079) == []
    released = line.due(1.0)
    assert released == kept  # in order, every one
    assert line.wait_s(1.0) is None


def test_the_delay_line_reads_packet_ids_and_writes_verdicts() -> None:
    header = delayline.attr(delayline.NFQA_PACKET_HDR, struct.pack("!IHB", 77, 0x0800, 3))
    packet = delayline.message(delayline.NFQNL_MSG_PACKET, 0, header)
    assert delayline.packet_ids(packet + packet) == [77, 77]
    error = struct.pack("=IHHII", 36, delayline.NLMSG_ERROR, 0, 0, 0) + struct.pack("=i", -1) + bytes(16)
    with pytest.raises(OSError, match="errno 1"):
        delayline.packet_ids(error)
    verdict = delayline.verdict(0, 77, accept=True)
    assert struct.unpack_from("!II", verdict, 24) == (delayline.NF_ACCEPT, 77)


# --------------------------------------------------------------------------- the tables
def cell(rtt_ms: float, workers: int, n: int, p50_ms: float, measured_ms: float = 0.0) -> dict:
    return {
        "rtt_ms": rtt_ms, "rtt_measured_ms": measured_ms, "workers": workers, "envs_per_worker": n, "envs": n * workers, "placement": [n] * workers,
        "env_steps_per_s": n * workers / (p50_ms / 1000), "step_p50_us": p50_ms * 1000, "step_p99_us": p50_ms * 2000,
        "step_mean_s": p50_ms / 1000, "worker_losses": 0, "load1_before": 2.0,
    }


def test_the_wan_tables_compare_each_cell_with_the_model() -> None:
    cells = [cell(0, 1, 8, 0.5), cell(0, 1, 64, 0.9), cell(20, 1, 64, 21.0, measured_ms=21.0), cell(20, 2, 8, 22.0, measured_ms=21.0)]
    fitted = wan.models(cells)
    assert list(fitted) == [1]  # two workers have no clean cells to fit
    result = {
        "started": "now", "link_backend": "delayline", "load_avg_start": [1, 2, 3], "load_avg_end": [1, 2, 3],
        "cells": cells, "skipped": [], "models": {w: {k: vars(m) for k, m in fits.items()} for w, fits in fitted.items()},
        "hide": wan.hide_table(fitted),
    }
    text = wan.markdown(result)
    # model: 21 ms measured RTT + 0.9 ms of the clean 64-env step
    assert "| 20 | 21.00 | 1 | 64 | 21.00 | 42.0 | 21.00 | 3,048 | 21.90 | 0.96 | 2,922 | 1.04 | - | 0 | 2.0 |" in text
    assert "| 20 | 21.00 | 2 | 8 | 22.00 | 44.0 | 22.00 | 727 | - | - | - | - | - | 0 | 2.0 |" in text
    assert len(result["hide"]) == len(wan.HIDE_RTTS_MS) * len(wan.FITS)


def test_the_retransmit_share_is_the_mean_excess_over_the_tail() -> None:
    lossy = {**cell(20, 1, 8, 20.0), "loss_pct": 1.0, "step_p99_us": 220_000.0, "step_mean_s": 0.026}
    assert wan.retransmit_share(lossy) == pytest.approx(0.03)
    assert wan.retransmit_share({**lossy, "loss_pct": 0.0}) is None
