"""The progress of the dask commands (sweep, suite, sensitivity): a bar on a terminal, a few
plain lines in a log (issue 19, item 5)."""

from __future__ import annotations

import io

from cfabc_study.cluster import Progress


class Stream(io.StringIO):
    def __init__(self, terminal: bool):
        super().__init__()
        self.terminal = terminal

    def isatty(self) -> bool:
        return self.terminal


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def run(progress: Progress, clock: Clock, total: int, seconds_each: float) -> None:
    for done in range(total + 1):
        progress.update(done)
        clock.now += seconds_each
    progress.close()


def test_a_log_gets_a_line_per_tenth_and_no_frames():
    out, clock = Stream(terminal=False), Clock()
    run(Progress(400, True, stream=out, clock=clock), clock, 400, 0.05)
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert lines == [f"{40 * k} of 400 done ({10 * k} %, {2.0 * k:.1f} s)" for k in range(1, 11)]


def test_a_slow_log_gets_a_line_at_least_every_30_s_while_tasks_finish():
    out, clock = Stream(terminal=False), Clock()
    run(Progress(5, True, stream=out, clock=clock), clock, 5, 100.0)  # each task a fifth
    assert len(out.getvalue().splitlines()) == 5
    out, clock = Stream(terminal=False), Clock()
    run(Progress(1000, True, stream=out, clock=clock), clock, 1000, 1.0)  # 30 s between lines, not 100 s
    times = [float(line.split(", ")[1].rstrip(" s)")) for line in out.getvalue().splitlines()]
    assert times[-1] == 1000.0 and max(b - a for a, b in zip([0.0, *times], times)) <= 30.0
    # and none while nothing finishes
    out, clock = Stream(terminal=False), Clock()
    progress = Progress(10, True, stream=out, clock=clock)
    for _ in range(20):
        progress.update(0)
        clock.now += 60.0
    assert out.getvalue() == ""


def test_a_terminal_gets_the_bar_redrawn_in_place():
    out, clock = Stream(terminal=True), Clock()
    run(Progress(400, True, stream=out, clock=clock), clock, 400, 0.05)
    text = out.getvalue()
    frames = text.split("\r")[1:]
    assert text.endswith("\n") and "\n" not in text[:-1]
    assert frames[-1].startswith("[" + "#" * 40 + "] | 100% Completed |")
    assert len(frames) <= 101 + 40  # redrawn when the percentage or the bar moves, not per update


def test_no_progress_writes_nothing():
    for terminal in (True, False):
        out, clock = Stream(terminal), Clock()
        run(Progress(10, False, stream=out, clock=clock), clock, 10, 1.0)
        assert out.getvalue() == ""
