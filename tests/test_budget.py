"""Long commands say what they will cost before they start: over the budget (work or memory)
they ask for --force in one line; a worker killed under a sweep is one line; simulate shows
how far it is."""

from __future__ import annotations

import os

import pytest

from app import budget
from app.cli import main
from app.experiments.pool import WorkerLost, run_pool
from app.scenario.builtins import BUILTINS
from dynamics.simulate import simulate


@pytest.mark.parametrize(
    "args, said",
    [
        (
            ["sweep", "demo", "--grid", "1000", "--t-end", "10000"],
            "sweep demo --grid 1000 --headings 1 would take about",
        ),
        (["sweep", "keep-out", "--grid", "300", "--headings", "11"], "GiB of memory"),
        (["simulate", "swarm", "--t-end", "10000"], "simulate swarm to 10000 s would take"),
        (
            ["record", "demo", "--t-end", "10000", "--fps", "60", "--out", "x.html"],
            "record demo to 10000 s would take about",
        ),
        (
            ["study", "park", "--vary", "K_star=1:8:100", "--starts", "5000", "--t-end", "300"],
            "study park would take about",
        ),
    ],
)
def test_a_run_beyond_the_budget_asks_for_force_before_it_starts(args, said, capsys, tmp_path):
    os.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert said in err and "pass --force to run it anyway" in err and "\n" not in err
    assert list(tmp_path.iterdir()) == []  # nothing started, nothing written


def test_force_lets_a_run_beyond_the_budget_start():
    big = budget.batch_cost("sweep x", 1e6, 1e6)
    with pytest.raises(budget.BudgetError):
        budget.check(big, force=False)
    budget.check(big, force=True)
    budget.check(budget.batch_cost("sweep x", 100, 100), force=False)  # within: no word


def test_a_worker_killed_under_a_sweep_is_one_line():
    with pytest.raises(WorkerLost) as e:
        run_pool(os._exit, [9, 9, 9], jobs=2)  # each worker dies, as the OOM killer kills it
    said = str(e.value)
    assert "a worker process died after 0 of 3 tasks" in said and "memory" in said
    assert "\n" not in said


def test_simulate_tells_how_far_it_is_without_changing_a_step():
    s = BUILTINS["keep-out"]
    told: list[float] = []
    with_bar = simulate(
        s.vehicle, s.strategy_object(), s.initial_state(), 60.0, 0.1, progress=told.append
    )
    plain = simulate(s.vehicle, s.strategy_object(), s.initial_state(), 60.0, 0.1)
    assert told and told == sorted(told) and 0 < told[-1] <= 60.0
    assert (with_bar.y == plain.y).all()
