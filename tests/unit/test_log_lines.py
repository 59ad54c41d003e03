"""Plain progress lines for logs: printed on the interval, only off a terminal, with hand-worked numbers."""

import io

from rich.console import Console

from ampkit.log_lines import LogLines, bar_is_live


class _Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_lines_on_the_interval_with_share_elapsed_and_remaining():
    clock, out = _Clock(), io.StringIO()
    lines = LogLines("train", 1000, "steps", interval=60.0, stream=out, clock=clock)
    clock.t += 30.0
    assert not lines.update(100)  # 30 s < 60 s: nothing yet
    clock.t += 45.0  # 75 s in, a quarter done: 225 s left at that rate
    assert lines.update(250, "ep len 40")
    assert out.getvalue() == "train:  25.0% (250/1,000 steps), 0:01:15 elapsed, 0:03:45 left | ep len 40\n"
    clock.t += 59.0
    assert not lines.update(300)  # 59 s after the last line
    assert lines.update(300, force=True)
    assert out.getvalue().count("\n") == 2


def test_resumed_rate_counts_from_begin():
    clock, out = _Clock(), io.StringIO()
    lines = LogLines("train", 1000, begin=500, interval=0.0, stream=out, clock=clock)
    clock.t += 3600.0 + 61.0  # 1:01:01 for 100 steps past the resume point: 400 left take 4:04:04
    lines.update(600)
    assert out.getvalue() == "train:  60.0% (600/1,000), 1:01:01 elapsed, 4:04:04 left\n"


def test_lines_exactly_where_rich_bar_is_not_live(monkeypatch):
    """rich's rule: a bar redraws on a terminal that is not dumb, and in Jupyter; in a file it does not."""
    xterm, dumb = {"TERM": "xterm"}, {"TERM": "dumb"}
    assert bar_is_live(Console(file=_Tty(), _environ=xterm))
    assert not bar_is_live(Console(file=io.StringIO(), _environ=xterm))  # a file or a pipe
    assert not bar_is_live(Console(file=_Tty(), _environ=dumb))
    assert not bar_is_live(Console(file=io.StringIO(), force_terminal=False, _environ=xterm))
    assert bar_is_live(Console(file=io.StringIO(), force_jupyter=True, _environ=xterm))
    for var in ("FORCE_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE"):  # each would make rich call it a terminal
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("TERM", "xterm")
    assert LogLines("x", 10, stream=io.StringIO()).enabled  # the default: a StringIO is no terminal
    assert not LogLines("x", 10, stream=_Tty()).enabled


def test_silent_where_the_bar_is_live_and_unknown_eta_before_progress():
    tty = _Tty()
    live = bar_is_live(Console(file=tty, _environ={"TERM": "xterm"}))
    assert not LogLines("x", 10, stream=tty, interval=0.0, enabled=not live).update(5, force=True)
    assert tty.getvalue() == ""
    clock, out = _Clock(), io.StringIO()
    LogLines("x", 10, interval=0.0, stream=out, clock=clock).update(0)
    assert out.getvalue() == "x:   0.0% (0/10), 0:00:00 elapsed, ? left\n"


def test_stages_print_one_line_per_stage_with_its_count_and_the_time_so_far():
    import io

    from ampkit.log_lines import Stages

    t = iter([0.0, 5.0, 75.0])
    out = io.StringIO()
    with Stages("eval runs/x", 2, stream=out, clock=lambda: next(t)) as s:
        s.begin("resets")
        s.begin("clip episodes")
    assert out.getvalue() == ("eval runs/x: 1/2 resets (0:00:05 elapsed)\n"
                              "eval runs/x: 2/2 clip episodes (0:01:15 elapsed)\n")  # fmt: skip
    quiet = io.StringIO()
    with Stages("eval", 1, enabled=False, stream=quiet) as s:
        s.begin("resets")
    assert quiet.getvalue() == "" and s.started == 1
