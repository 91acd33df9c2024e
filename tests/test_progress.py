"""The progress bar of ``servoctc run``: shown (rich, with ETA) only when the run is
predicted to take more than about 2 s, never with ``-q`` or off a terminal."""

from __future__ import annotations

import io

import pytest

from servoctc.cli import main
from servoctc.cli import run as run_cmd
from servoctc.cli.run import progress_bar_wanted


@pytest.mark.parametrize(
    ("done", "total", "elapsed", "wanted"),
    [
        # measured (servoctc run on a terminal, load ~4): the paper scenario, compiled,
        # 601 rows in ~15 ms: no bar
        (102, 601, 0.0026, False),
        # the paper scenario on the VM for 20 s: 2001 rows at 0.25 ms (0.50 s): no bar
        (102, 2001, 0.026, False),
        # paper_bounded on the VM (the QP in Python) for 30 s: 3001 rows, 1.64 s: no bar
        (102, 3001, 0.056, False),
        # ... for 100 s: 10001 rows, 6.25 s: the bar
        (102, 10001, 0.064, True),
        # the same, still in the probe (50 steps, 0.03 s): undecided, so no bar yet
        (50, 10001, 0.03, False),
        # a slow plant: 20 steps took 0.3 s (past the 0.2-s probe), 601 rows -> 9 s: bar
        (20, 601, 0.3, True),
        # predicted 2.4 s but 95 % done: the rest (0.12 s) is not worth a bar
        (571, 601, 2.28, False),
        # predicted 1.8 s: under the 2-s threshold
        (300, 601, 0.9, False),
        (300, 601, 1.1, True),  # 2.2 s
        (0, 601, 0.0, False),
        (601, 601, 5.0, False),  # finished
    ],
)
def test_progress_bar_gating(done, total, elapsed, wanted):
    assert progress_bar_wanted(done, total, elapsed) is wanted


def test_gating_threshold_is_the_predicted_run_time():
    # 1 ms a step after the probe: the bar shows from 2001 rows on (2.001 s > 2 s)
    assert not progress_bar_wanted(200, 2000, 0.2)
    assert progress_bar_wanted(200, 2001, 0.2)
    assert not progress_bar_wanted(200, 2001, 0.2, threshold_s=2.5)


def _bar_output(monkeypatch, tmp_path, *extra: str) -> tuple[int, str]:
    """Run a short VM run as if on a terminal, with the threshold lowered so that any run
    gets the bar; returns the exit code and what the bar's console received."""
    buf = io.StringIO()

    def console():
        from rich.console import Console

        return Console(file=buf, force_terminal=True, width=100)

    monkeypatch.setattr(run_cmd, "_progress_console", console)
    monkeypatch.setattr(run_cmd, "_interactive", lambda: True)
    monkeypatch.setattr(
        run_cmd,
        "progress_bar_wanted",
        lambda d, t, e: progress_bar_wanted(d, t, e, threshold_s=0.0, probe_steps=1),
    )
    args = ["run", "--t-final", "0.3", "--backend", "vm", "--no-figure", "--out", str(tmp_path)]
    rc = main([*args, *extra])
    return rc, buf.getvalue()


def test_run_shows_the_bar_on_a_terminal(monkeypatch, tmp_path, capsys):
    rc, text = _bar_output(monkeypatch, tmp_path / "a")
    assert rc == 0
    assert "simulating paper" in text and "/31 steps" in text  # 31 rows of 10 ms
    assert "steps" not in capsys.readouterr().err


def test_quiet_run_prints_nothing_of_the_bar(monkeypatch, tmp_path, capsys):
    rc, text = _bar_output(monkeypatch, tmp_path / "b", "-q")
    assert rc == 0 and text == ""
    cap = capsys.readouterr()
    assert cap.out == "" and "steps" not in cap.err
