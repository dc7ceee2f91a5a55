"""Long commands in a log: a progress line every few seconds (steps, rate, ETA, what the work
reports), where a progress bar would draw only its last frame."""

from __future__ import annotations

import io

from lookout.commands.progress import ProgressLog, duration, episodes_summary, on_terminal


def test_a_line_is_printed_when_due_and_at_the_end() -> None:
    now = [0.0]
    out = io.StringIO()
    log = ProgressLog("train", 1000, "env steps", lambda: "2 worker(s)", every_s=10, stream=out, clock=lambda: now[0])
    for t, done in ((1, 10), (5, 50), (11, 110), (12, 120), (22, 220)):
        now[0] = t
        log.update(done)
    now[0] = 30
    log.done = 1000
    log.finish()
    lines = out.getvalue().splitlines()
    assert lines == [
        ">> [train] 110 / 1,000 env steps (11 %), 10 env steps/s, 11 s in, ETA 1 min 29 s; 2 worker(s)",
        ">> [train] 220 / 1,000 env steps (22 %), 10 env steps/s, 22 s in, ETA 1 min 18 s; 2 worker(s)",
        ">> [train] 1,000 / 1,000 env steps (100 %), 33 env steps/s, 30 s in; 2 worker(s)",
    ]


def test_durations_and_episode_summaries_read_as_words() -> None:
    assert [duration(s) for s in (5, 75, 3725)] == ["5 s", "1 min 15 s", "1 h 02 min"]
    summary = episodes_summary([1.0, 3.0], [{"upright": 0.5, "offset_m": 0.1, "x": 1.0}, {"upright": 0.7, "offset_m": 0.2}], shown=2)
    assert summary == "last 2 episode(s): return 2.0, upright 0.600, offset_m 0.150"
    assert episodes_summary([], []) == "no episode ended yet"


def test_a_file_is_not_a_terminal(tmp_path) -> None:
    with open(tmp_path / "log", "w") as f:
        assert not on_terminal(f)
