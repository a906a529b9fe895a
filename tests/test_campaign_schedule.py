"""A batch's runs start longest first, by the run times the store holds (refdem.campaign.schedule)."""
from __future__ import annotations

import heapq

import pytest

import campaign_standin
from refdem.campaign import RunStore, Task, run_tasks
from refdem.campaign.schedule import RunTimes, longest_first, run_times


def task(seed=1, **kw) -> Task:
    exp = campaign_standin.Parabola(**kw)
    return Task(key=exp.key("numpy", seed), arguments=exp.to_dict(), backend="numpy", seed=seed,
                modules=("campaign_standin",))


def test_estimates_come_from_the_condition_then_the_experiment():
    times = RunTimes()
    for s in (3.0, 5.0, 4.0):
        times.add("numpy", task(x=1.0).arguments, s)
    times.add("numpy", task(x=2.0).arguments, 10.0)
    times.add("numba", task(x=3.0).arguments, 99.0)       # another backend: not this one's
    times.add("numpy", task(x=1.0).arguments, float("nan"))   # not a time: ignored
    assert times.estimate("numpy", task(x=1.0, seed=7).arguments) == 4.0   # the condition's median
    assert times.estimate("numpy", task(x=3.0).arguments) == 4.5           # the experiment's
    assert times.estimate("liggghts", task(x=1.0).arguments) is None


def test_longest_first_puts_the_unknown_first_and_keeps_ties_in_order():
    times = RunTimes()
    times.add("numpy", task(x=1.0).arguments, 2.0)
    times.add("numpy", task(x=2.0).arguments, 9.0)
    given = [task(x=1.0, seed=1), task(x=2.0, seed=1), task(x=1.0, seed=2), task(x=2.0, seed=2)]
    assert longest_first(given, times) == [given[1], given[3], given[0], given[2]]
    assert longest_first(given, RunTimes()) == given          # nothing known: as given
    # another backend has no estimate of its own here: it starts first
    other = Task(key="k", arguments=given[0].arguments, backend="liggghts", seed=1)
    assert longest_first([*given, other], times)[0] is other


def test_the_rule_shortens_a_batch_that_ends_with_its_long_runs():
    """The case it is for: the three-test data set's median run times (s, by condition, from
    docs/diagnosis/dem_three_tests/runs.sqlite), three seeds each, asked test by test, the
    drum last; list scheduling on 2 and 8 workers."""
    med = [24.1, 9.9, 3.6, 13.7, 22.6, 29.4, 10.1]
    durs = [d for d in med for _ in range(3)]

    def makespan(ds, w):
        free = [0.0] * w
        for d in ds:
            heapq.heappush(free, heapq.heappop(free) + d)
        return max(free)

    for w in (2, 8):
        lpt = makespan(sorted(durs, reverse=True), w)
        assert lpt < makespan(durs, w)
        assert lpt <= 4 / 3 * max(sum(durs) / w, max(durs))    # Graham's bound


def _starts(log):
    return [line.split()[1] for line in log.read_text().splitlines() if line.startswith("start")]


@pytest.mark.parametrize("order", ["longest-first", "given"])
def test_run_tasks_starts_the_longest_known_runs_first(tmp_path, order):
    log = tmp_path / "log.txt"
    with RunStore(tmp_path / "runs.sqlite") as store:
        first = [task(seed=1, sleep=s, log=str(log)) for s in (0.0, 0.2, 0.05)]
        run_tasks(first, store, "serial", name="b", progress=False, order=order)
        assert _starts(log) == [t.key for t in first]           # nothing known yet: as asked
        log.unlink()
        again = [task(seed=2, sleep=s, log=str(log)) for s in (0.0, 0.2, 0.05)]
        run_tasks(again, store, "serial", name="b", progress=False, order=order)
        want = [again[1], again[2], again[0]] if order == "longest-first" else again
        assert _starts(log) == [t.key for t in want]
    with RunStore(tmp_path / "runs.sqlite") as store:   # read back from the store when reopened
        assert run_times(store).estimate("numpy", task(sleep=0.2, log=str(log)).arguments) >= 0.2


def test_an_unknown_order_is_refused(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        with pytest.raises(ValueError, match=r"valid: \['longest-first', 'given'\]"):
            run_tasks([task()], store, "serial", name="b", progress=False, order="shortest")
