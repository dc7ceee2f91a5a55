"""Training reproducible to the bit, and records that say where they were made.

- Two short pinned trainings (thesis profile, one torch thread, torch's kernels pinned), each
  in a process of its own, give the same weights (``run.json``'s ``weights_sha256``, the
  SHA-256 of the policy's tensors: :func:`lookout.commands.provenance.policy_sha256`).
- The same training on two workers whose step replies reach the learner in a shuffled order
  (``shuffled_replies.py``; the test checks that both orders were handed over) gives them too.
- A short pinned training's weights are checked in (``fixtures/pinned_training_hash.json``,
  keyed by the kernel width pinned): a host or a change that trains other weights fails.
- The pin refuses a CPU that lacks its kernels and a torch that already chose others, naming
  the flag; every shipped grid trains pinned. The records (``run.json``, eval files, the
  report) name the commit, the command, the machine and torch's kernels, and the weights.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from lookout.client.local_workers import LocalWorkers
from lookout.commands import provenance, torch_pin
from lookout.wire import keyexpr
from lookout_test_support import REPO_ROOT, TESTS_DIR, skip_reason, unique_namespace

#: The kernel width the trainings pin: AVX2 where the CPU runs it (the shipped grids' pin).
PINNED = "avx2" if "avx2" in (provenance.cpu_capabilities() or []) else "default"
#: The checked-in weights of :data:`TRAINING`, by the kernel width pinned.
HASH_FIXTURE = TESTS_DIR / "fixtures" / "pinned_training_hash.json"
#: Set to 1 to write this host's hash into :data:`HASH_FIXTURE` instead of checking it.
BLESS_ENV_VAR = "LOOKOUT_BLESS"
#: Env steps of the trainings: two PPO iterations of 8 envs x 512 steps (the fast preset's).
STEPS = 8192
ENVS = 8
#: Episodes of 200 steps, so that episodes end (and auto-reset) on both workers in one step.
OVERRIDES = "episode_steps = 200\n"
#: The training's flags, after ``lookout train``; runs folder, name and workers come on top.
TRAINING = [
    "--env", "pattern_base", "--profile", "thesis", "--preset", "fast", "--envs", str(ENVS), "--steps", str(STEPS), "--seed", "0",
    "--torch-threads", "1", "--torch-capability", PINNED, "--no-progress", "--local-workers", "0", "--checkpoint-every", "1e9",
]
#: A training's time limit, s (about 15 s here: most of it starting Python and torch).
TRAIN_TIMEOUT_S = 120
#: What the trainings must not inherit: the pin comes from the flag.
KERNEL_ENV = ("ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@pytest.fixture(scope="module")
def workers() -> Iterator[LocalWorkers]:
    """Two local worker daemons of 4 env slots each in a namespace of their own, so a run of
    :data:`ENVS` envs has one session on each."""
    if skip_reason():
        pytest.skip(skip_reason())
    started = LocalWorkers(count=2, namespace=unique_namespace("repro"), capacity=ENVS // 2).start()
    yield started
    started.stop()


@pytest.fixture(scope="module")
def one_worker() -> Iterator[LocalWorkers]:
    """One local worker daemon with a slot for every env."""
    if skip_reason():
        pytest.skip(skip_reason())
    started = LocalWorkers(count=1, namespace=unique_namespace("repro"), capacity=ENVS).start()
    yield started
    started.stop()


def train(out: Path, name: str, on: LocalWorkers, launcher: list[str] | None = None) -> dict:
    """Runs ``lookout train`` :data:`TRAINING` in a new process (through ``launcher`` when
    given) on the workers ``on``; returns its ``run.json``."""
    overrides = out / "overrides.toml"
    overrides.write_text(OVERRIDES)
    where = ["--namespace", on.namespace, *(flag for e in on.endpoints for flag in ("--connect", e))]
    argv = [*(launcher or ["-m", "lookout.commands.cli"]), "train", *TRAINING, "--env-overrides", str(overrides), "--runs-dir", str(out), "--run-name", name, *where]
    env = {k: v for k, v in os.environ.items() if k not in KERNEL_ENV}
    done = subprocess.run([sys.executable, *argv], env=env, capture_output=True, text=True, timeout=TRAIN_TIMEOUT_S, cwd=REPO_ROOT)
    assert done.returncode == 0, f"training {name} failed ({done.returncode}):\n{done.stderr[-3000:]}"
    return json.loads((out / name / "run.json").read_text())


@pytest.fixture(scope="module")
def reference(one_worker, tmp_path_factory) -> dict:
    """The ``run.json`` of the pinned training on one worker, trained once for the module."""
    return train(tmp_path_factory.mktemp("reference"), "reference", one_worker)


# --------------------------------------------------------------------------- same weights
def test_two_pinned_trainings_in_separate_processes_give_the_same_weights(reference, one_worker, tmp_path):
    from stable_baselines3 import PPO

    again = train(tmp_path, "again", one_worker)

    assert again["weights_sha256"] == reference["weights_sha256"]
    saved = PPO.load(tmp_path / "again" / "model.zip", device="cpu")
    assert provenance.policy_sha256(saved.policy) == again["weights_sha256"], "run.json names the weights of model.zip"
    machine = again["provenance"]["machine"]
    assert machine["torch_capability"] == torch_pin.CAPABILITIES[PINNED].reported and machine["torch_threads"] == 1
    assert machine["env"]["ATEN_CPU_CAPABILITY"] == PINNED and again["args"]["torch_capability"] == PINNED


def test_workers_answering_in_a_shuffled_order_give_the_same_weights(reference, workers, tmp_path):
    log = tmp_path / "order.log"
    shim = [str(TESTS_DIR / "shuffled_replies.py"), str(log), str(len(workers.endpoints))]

    shuffled = train(tmp_path, "shuffled", workers, launcher=shim)

    def worker_ids(keys: str) -> tuple[str, ...]:
        return tuple(keyexpr.parse_session_key(workers.namespace, key)[0] for key in keys.split())

    steps = [tuple(map(worker_ids, line.split(" -> "))) for line in log.read_text().splitlines()]
    assert len(steps) >= STEPS // ENVS, "every vector step went through the shuffle"
    handed_over = {order for _, order in steps}
    assert len(handed_over) == 2 and all(len(set(order)) == 2 for order in handed_over), f"both workers, in both orders: {handed_over}"
    assert any(arrived != order for arrived, order in steps), "some steps were handed over in another order than they arrived in"
    assert shuffled["weights_sha256"] == reference["weights_sha256"]


def test_a_pinned_trainings_weights_are_the_checked_in_ones(reference):
    """The hash of :data:`HASH_FIXTURE` for the kernel width pinned: a host, torch or change
    that trains other weights fails; ``LOOKOUT_BLESS=1`` writes this host's."""
    fixture = json.loads(HASH_FIXTURE.read_text())
    machine = reference["provenance"]["machine"]
    if os.environ.get(BLESS_ENV_VAR) == "1":
        fixture["hashes"][PINNED] = blessed_entry(reference)
        HASH_FIXTURE.write_text(json.dumps(fixture, indent=2) + "\n")
    entry = fixture["hashes"].get(PINNED)
    how = f"{BLESS_ENV_VAR}=1 .venv/bin/python -m pytest {Path(__file__).relative_to(REPO_ROOT)} -k checked_in"
    if entry is None:
        pytest.skip(f"{HASH_FIXTURE.name} has no hash for torch's {PINNED} kernels (this CPU: {machine['cpu_model']}); add it with: {how}")
    assert reference["weights_sha256"] == entry["weights_sha256"], (
        f"with torch's {PINNED} kernels pinned this host ({machine['cpu_model']}, torch {reference['provenance']['versions']['torch']}) "
        f"trained other weights than the checked-in ones (blessed on {entry['blessed_on']}). If a change of the code "
        f"means to train otherwise, re-bless: {how}; else this CPU trains differently under the pin"
    )


def blessed_entry(record: dict) -> dict:
    """A fixture entry: the weights and where they were trained."""
    p = record["provenance"]
    where = {
        "cpu_model": p["machine"]["cpu_model"], "cpu_capabilities": p["machine"]["cpu_capabilities"],
        "torch": p["versions"]["torch"], "mkl": p["versions"]["mkl"], "commit": p["code"]["commit"], "dirty": p["code"]["dirty"],
    }
    return {"weights_sha256": record["weights_sha256"], "blessed_on": where}


# --------------------------------------------------------------------------- the pin
def test_the_pin_refuses_a_cpu_without_the_kernels_naming_the_flag(monkeypatch):
    monkeypatch.setattr(torch_pin, "cpu_flags", lambda: {"sse4_1", "avx"})
    before = {var: os.environ.get(var) for var in KERNEL_ENV}
    with pytest.raises(torch_pin.TorchPinError, match=r"--torch-capability avx2: this CPU cannot run torch's avx2 kernels \(/proc/cpuinfo lacks avx2 fma\); pin one it can, e\.g\. --torch-capability default"):
        torch_pin.pin_capability("avx2")
    assert {var: os.environ.get(var) for var in KERNEL_ENV} == before


def test_the_pin_refuses_once_torch_chose_other_kernels():
    import torch

    (torch.ones(3) + 1).sum()  # torch has chosen its kernels now
    running = torch.backends.cpu.get_cpu_capability()
    other = next(name for name, c in torch_pin.CAPABILITIES.items() if c.reported != running)
    before = os.environ.get("ATEN_CPU_CAPABILITY")
    with pytest.raises(torch_pin.TorchPinError, match=f"--torch-capability {other}: torch already runs its {running} kernels"):
        torch_pin.pin_capability(other)
    assert os.environ.get("ATEN_CPU_CAPABILITY") == before


def test_every_shipped_grid_trains_pinned_and_bad_pins_are_named(tmp_path):
    from lookout.commands.experiment import SHIPPED_GRIDS, GridError, load_grid

    for path in SHIPPED_GRIDS.glob("*.toml"):
        assert (load_grid(path).torch_threads, load_grid(path).torch_capability) == (1, "avx2"), f"{path.name} trains pinned"
    bad = {
        "torch_threads = 0": "torch_threads must be a whole number of at least 1, got 0",
        "torch_threads = true": "torch_threads must be a whole number of at least 1, got True",
        "torch_capability = 'avx3'": "torch_capability must be one of default, avx2, avx512, got 'avx3'",
    }
    for line, message in bad.items():
        (tmp_path / "g.toml").write_text(f"{line}\n[[config]]\nenv = 'pattern_base'\n")
        with pytest.raises(GridError, match=message):
            load_grid(tmp_path / "g.toml")


def test_a_grid_that_pins_kernels_the_cpu_lacks_is_refused_before_any_worker_starts(monkeypatch, caplog):
    from lookout.client import local_workers
    from lookout.commands import experiment

    monkeypatch.setattr(torch_pin, "cpu_flags", lambda: {"sse4_1"})
    monkeypatch.setattr(local_workers, "workers_or_local", lambda *a: pytest.fail("workers were looked for"))

    assert experiment.run(experiment.ExperimentArgs(grid=Path("recipe"))) == 2
    assert "grid 'recipe' pins torch_capability = 'avx2'; --torch-capability avx2: this CPU cannot run" in caplog.text


# --------------------------------------------------------------------------- provenance
def test_provenance_names_the_checkout_commit_and_the_command(monkeypatch):
    monkeypatch.setattr(sys, "argv", ["lookout", "train", "--env-overrides", "my file.toml"])
    record = provenance.provenance()
    head = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    assert record["code"]["commit"] == head and isinstance(record["code"]["dirty"], bool)
    assert record["command"] == "lookout train --env-overrides 'my file.toml'"
    assert shlex.split(record["command"])[3] == "my file.toml"
    assert record["machine"]["cores"] >= 1 and record["machine"]["torch_threads"] >= 1
    assert record["versions"]["sb3_contrib"] and record["versions"]["torch"]


def test_the_eval_and_the_report_name_the_weights_and_where_they_were_made(reference, one_worker, tmp_path):
    """An eval of the reference run names the weights it played (the run's), and the report's
    provenance block names the run's command, commit and pinned kernels, and its weights."""
    from lookout.commands import cli

    run_dir = Path(reference["args"]["runs_dir"]) / "reference"
    where = ["--namespace", one_worker.namespace, "--connect", *one_worker.endpoints, "--local-workers", "0"]
    assert cli.main(["eval", "--model", str(run_dir), "--episodes", "2", *where]) == 0
    (result,) = [json.loads(path.read_text()) for path in (run_dir / "eval").glob("*.json")]
    assert result["policy"]["weights_sha256"] == reference["weights_sha256"]
    assert result["provenance"]["code"] == provenance.code() and result["provenance"]["command"] == shlex.join(sys.argv)

    assert cli.main(["report", str(run_dir), "--no-episode", "--out", str(tmp_path / "report")]) == 0

    text = (tmp_path / "report" / "report.md").read_text()
    block = text[text.index("## Provenance"):]
    made = reference["provenance"]
    assert f"`{made['command']}` at commit `{made['code']['commit'][:12]}`" in block
    assert f"with {torch_pin.CAPABILITIES[PINNED].reported} kernels (pinned), 1 thread: run reference." in block
    assert f"reference `{reference['weights_sha256'][:16]}`" in block
    assert json.loads((tmp_path / "report" / "report.json").read_text())["provenance"]["code"] == provenance.code()


def test_provenance_says_unknown_outside_a_git_checkout(monkeypatch):
    monkeypatch.setattr(provenance, "source_checkout", lambda: None)
    assert provenance.code() == {"commit": "unknown", "dirty": "unknown", "diff_sha256": "unknown"}
