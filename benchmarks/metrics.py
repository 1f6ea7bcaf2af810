"""Time per call of mo_metrics against moocore (and pymoo when installed), in one process.

Run: python benchmarks/metrics.py [--budget SECONDS] [--before SRC] [--only TEXT ...]

Prints one table row per case with the best-of-repeats time per call and the ratio to moocore
next to its target. Inputs are random non-dominated fronts on the positive unit sphere (a
concave front, maximised, reference point at the origin) for the hypervolume, its
contributions and the reference-set indicators (front against a second random front), and
uniform random points in the unit cube for the non-dominance filter and the Pareto ranks.
Every result is checked against moocore before it is timed.

``--before SRC`` also times another copy of mo_metrics (SRC is the directory holding its
``mo_metrics`` package, for example an export of an older commit's ``packages/mo-metrics/src``)
in a child process started by this run, and prints its ratio to moocore in a ``before`` column:
both ratios come from the same invocation, each measured against moocore in its own process.
Cases the older copy lacks show ``-``. ``--only TEXT`` keeps the cases whose name contains
TEXT (repeatable; for example ``--only "hypervolume 4-D"``), in both processes.

This is a report, not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import timeit
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import mo_metrics

try:
    import moocore
except ImportError:  # pragma: no cover - the table needs the baseline
    raise SystemExit("this benchmark compares against moocore: pip install moocore") from None

try:
    from pymoo.indicators.hv import HV as PymooHV
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting
except ImportError:
    PymooHV = NonDominatedSorting = None

# (m, n, target ratio ours / moocore or None)
HV_CASES = [
    (2, 100, 2),
    (2, 1000, 2),
    (2, 10000, 2),
    (3, 100, 5),
    (3, 1000, 5),
    (3, 5000, None),
    (4, 50, None),
    (4, 200, 10),
    (5, 50, None),
    (5, 200, 50),
]
ND_CASES = [(2, 10000, 3), (3, 10000, 3)]
CONTRIBUTION_CASES = [(3, 500, None), (3, 1000, 10), (4, 200, None), (5, 100, None)]
RANK_CASES = [(2, 10000, None), (3, 2000, None), (4, 1000, None)]
REFERENCE_CASES = [(2, 1000, None), (3, 1000, None), (5, 300, None)]


@dataclass
class Case:
    """One table row: our call, moocore's, optionally pymoo's, and a check run before timing."""

    name: str
    n: int
    target: float | None
    ours: Callable[[], object]
    theirs: Callable[[], object]
    check: Callable[[], None]
    pymoo: Callable[[], object] | None = None

    @property
    def key(self) -> str:
        return f"{self.name}|{self.n}"


def sphere_front(rng: np.random.Generator, n: int, m: int) -> np.ndarray:
    points = np.abs(rng.standard_normal((n, m)))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


def seconds_per_call(fn: Callable[[], object], budget: float) -> float:
    """Best of five repeats of the mean time per call, each repeat lasting about budget / 5."""
    timer = timeit.Timer(fn)
    once = timer.timeit(1)
    number = max(1, int(budget / 5 / max(once, 1e-7)))
    return min(timer.repeat(repeat=5, number=number)) / number


def hypervolume_cases(rng: np.random.Generator) -> list[Case]:
    cases = []
    for m, n, target in HV_CASES:
        points = sphere_front(rng, n, m)
        ref = np.zeros(m)

        def check(p=points, r=ref) -> None:
            expected = moocore.hypervolume(p, ref=r, maximise=True)
            got = mo_metrics.hypervolume(p, ref=r)
            assert abs(got - expected) <= 1e-9 * expected, (got, expected)

        pymoo = None
        if PymooHV is not None:  # pymoo minimises
            indicator = PymooHV(ref_point=-ref)
            pymoo = lambda f=-points, i=indicator: i(f)  # noqa: E731
        cases.append(
            Case(
                f"hypervolume {m}-D",
                n,
                target,
                lambda p=points, r=ref: mo_metrics.hypervolume(p, ref=r),
                lambda p=points, r=ref: moocore.hypervolume(p, ref=r, maximise=True),
                check,
                pymoo,
            )
        )
    return cases


def nondominated_cases(rng: np.random.Generator) -> list[Case]:
    cases = []
    for m, n, target in ND_CASES:
        points = rng.random((n, m))

        def check(p=points) -> None:
            expected = moocore.is_nondominated(p, maximise=True)
            assert np.array_equal(mo_metrics.is_nondominated(p), expected)

        pymoo = None
        if NonDominatedSorting is not None:
            sorter = NonDominatedSorting()
            pymoo = lambda f=-points, s=sorter: s.do(f, only_non_dominated_front=True)  # noqa: E731
        cases.append(
            Case(
                f"is_nondominated {m}-D",
                n,
                target,
                lambda p=points: mo_metrics.is_nondominated(p),
                lambda p=points: moocore.is_nondominated(p, maximise=True),
                check,
                pymoo,
            )
        )
    return cases


def contribution_cases(rng: np.random.Generator) -> list[Case]:
    cases = []
    for m, n, target in CONTRIBUTION_CASES:  # on a front moocore's definition is ours
        points = sphere_front(rng, n, m)
        ref = np.zeros(m)

        def check(p=points, r=ref) -> None:
            expected = moocore.hv_contributions(p, ref=r, maximise=True)
            got = mo_metrics.hypervolume_contributions(p, ref=r)
            total = moocore.hypervolume(p, ref=r, maximise=True)
            # moocore 0.3.2's hv_contributions returns 0 for some tiny 5-D contributions that
            # its own HV(P) - HV(P without p) does not: where the two disagree, use the latter.
            for i in np.flatnonzero(~np.isclose(got, expected, rtol=1e-9, atol=1e-9 * total)):
                rest = np.delete(p, i, axis=0)
                expected[i] = total - moocore.hypervolume(rest, ref=r, maximise=True)
            assert np.allclose(got, expected, rtol=1e-6, atol=1e-9 * total)

        cases.append(
            Case(
                f"hv_contributions {m}-D",
                n,
                target,
                lambda p=points, r=ref: mo_metrics.hypervolume_contributions(p, ref=r),
                lambda p=points, r=ref: moocore.hv_contributions(p, ref=r, maximise=True),
                check,
            )
        )
    return cases


def rank_cases(rng: np.random.Generator) -> list[Case]:
    cases = []
    if not hasattr(mo_metrics, "pareto_rank"):
        return cases
    for m, n, target in RANK_CASES:
        points = rng.random((n, m))

        def check(p=points) -> None:
            expected = moocore.pareto_rank(p, maximise=True)
            assert np.array_equal(mo_metrics.pareto_rank(p), expected)

        pymoo = None
        if NonDominatedSorting is not None:
            sorter = NonDominatedSorting()
            pymoo = lambda f=-points, s=sorter: s.do(f, return_rank=True)  # noqa: E731
        cases.append(
            Case(
                f"pareto_rank {m}-D",
                n,
                target,
                lambda p=points: mo_metrics.pareto_rank(p),
                lambda p=points: moocore.pareto_rank(p, maximise=True),
                check,
                pymoo,
            )
        )
    return cases


def reference_cases(rng: np.random.Generator) -> list[Case]:
    cases = []
    if not hasattr(mo_metrics, "igd_plus"):
        return cases
    pairs = [
        ("igd_plus", mo_metrics.igd_plus, moocore.igd_plus),
        ("epsilon_additive", mo_metrics.epsilon_additive, moocore.epsilon_additive),
        ("epsilon_multiplicative", mo_metrics.epsilon_multiplicative, moocore.epsilon_mult),
    ]
    for m, n, target in REFERENCE_CASES:
        front = 0.05 + sphere_front(rng, n, m)
        reference = 0.05 + sphere_front(rng, n, m)
        for name, ours, theirs in pairs:

            def check(f=front, r=reference, a=ours, b=theirs) -> None:
                expected = b(f, ref=r, maximise=True)
                assert abs(a(f, r) - expected) <= 1e-12 * abs(expected), (a(f, r), expected)

            cases.append(
                Case(
                    f"{name} {m}-D",
                    n,
                    target,
                    lambda f=front, r=reference, a=ours: a(f, r),
                    lambda f=front, r=reference, b=theirs: b(f, ref=r, maximise=True),
                    check,
                )
            )
    return cases


def all_cases() -> list[Case]:
    rng = np.random.default_rng(2024)
    groups = [hypervolume_cases, nondominated_cases, contribution_cases]
    groups += [rank_cases, reference_cases]
    return [case for group in groups for case in group(rng)]


def measure(cases: list[Case], budget: float) -> dict[str, tuple[float, float, float | None]]:
    results = {}
    for case in cases:
        case.check()
        ours = seconds_per_call(case.ours, budget)
        theirs = seconds_per_call(case.theirs, budget)
        pymoo = None if case.pymoo is None else seconds_per_call(case.pymoo, budget)
        results[case.key] = (ours, theirs, pymoo)
    return results


def measure_before(source: str, budget: float, only: list[str]) -> dict[str, float]:
    """Ratios to moocore of the mo_metrics found in ``source``, timed in a child process."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([source, os.environ.get("PYTHONPATH", "")]))
    command = [sys.executable, __file__, "--budget", str(budget), "--json"]
    for text in only:
        command += ["--only", text]
    output = subprocess.run(command, env=env, capture_output=True, text=True)
    if output.returncode:
        raise SystemExit(f"--before {source}: the child process failed:\n{output.stderr}")
    measured = json.loads(output.stdout)
    return {key: ours / theirs for key, (ours, theirs, _) in measured.items()}


def print_table(
    cases: list[Case],
    results: dict[str, tuple[float, float, float | None]],
    before: dict[str, float] | None,
) -> None:
    before_header = "" if before is None else f" {'before':>7}"
    print(
        f"{'case':<28} {'n':>6} {'ours ms':>10} {'moocore ms':>10} {'pymoo ms':>10}"
        f"{before_header} {'ratio':>7} {'target':>6}"
    )
    for case in cases:
        ours, theirs, pymoo = results[case.key]
        ratio = ours / theirs
        target = case.target
        verdict = "" if target is None else ("ok" if ratio <= target else "MISSED")
        pymoo_text = "-" if pymoo is None else f"{pymoo * 1e3:10.3f}"
        target_text = "-" if target is None else f"<= {target}"
        before_text = ""
        if before is not None:
            old = before.get(case.key)
            before_text = f" {'-' if old is None else f'{old:.1f}':>7}"
        print(
            f"{case.name:<28} {case.n:>6} {ours * 1e3:10.3f} {theirs * 1e3:10.3f}"
            f" {pymoo_text:>10}{before_text} {ratio:7.1f} {target_text:>6} {verdict}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=float, default=0.25, help="seconds per measurement")
    parser.add_argument(
        "--before", metavar="SRC", help="also time the mo_metrics package found in SRC"
    )
    parser.add_argument(
        "--only",
        metavar="TEXT",
        action="append",
        default=[],
        help="keep only the cases whose name contains TEXT (repeatable)",
    )
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    cases = all_cases()
    if args.only:
        cases = [case for case in cases if any(text in case.name for text in args.only)]
    if args.json:  # the child process of --before
        print(json.dumps(measure(cases, args.budget)))
        return
    before = None
    if args.before:
        before = measure_before(os.path.abspath(args.before), args.budget, args.only)
    print(f"mo_metrics {mo_metrics.__version__}, moocore {moocore.__version__}")
    print_table(cases, measure(cases, args.budget), before)
    if PymooHV is not None:
        print(
            "note: pymoo's HV indicator delegates to moocore; its column is moocore plus overhead"
        )


if __name__ == "__main__":
    main()
