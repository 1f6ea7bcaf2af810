"""Time per call of mo_metrics against moocore (and pymoo when installed), in one process.

Run: python benchmarks/metrics.py [--budget SECONDS]

Prints one table row per case with the best-of-repeats time per call and the ratio to moocore
next to its target. Inputs are random non-dominated fronts on the positive unit sphere (a
concave front, maximised, reference point at the origin) for the hypervolume and its
contributions, and uniform random points in the unit cube for the non-dominance filter. Every
result is checked against moocore before it is timed. This is a report, not a test: numbers
depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import timeit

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
    (4, 200, 50),
    (5, 50, None),
    (5, 200, 50),
]
ND_CASES = [(2, 10000, 3), (3, 10000, 3)]
CONTRIBUTION_CASES = [(3, 500, None), (4, 200, None), (5, 100, None)]


def sphere_front(rng: np.random.Generator, n: int, m: int) -> np.ndarray:
    points = np.abs(rng.standard_normal((n, m)))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


def seconds_per_call(fn, budget: float) -> float:
    """Best of five repeats of the mean time per call, each repeat lasting about budget / 5."""
    timer = timeit.Timer(fn)
    once = timer.timeit(1)
    number = max(1, int(budget / 5 / max(once, 1e-7)))
    return min(timer.repeat(repeat=5, number=number)) / number


def row(case, n, ours, theirs, pymoo, target):
    ratio = ours / theirs
    verdict = "" if target is None else ("ok" if ratio <= target else "MISSED")
    pymoo_text = "-" if pymoo is None else f"{pymoo * 1e3:10.3f}"
    target_text = "-" if target is None else f"<= {target}"
    print(
        f"{case:<22} {n:>6} {ours * 1e3:10.3f} {theirs * 1e3:10.3f} {pymoo_text:>10}"
        f" {ratio:7.1f} {target_text:>6} {verdict}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=float, default=0.25, help="seconds per measurement")
    args = parser.parse_args()
    rng = np.random.default_rng(2024)
    print(f"mo_metrics {mo_metrics.__version__}, moocore {moocore.__version__}")
    print(
        f"{'case':<22} {'n':>6} {'ours ms':>10} {'moocore ms':>10} {'pymoo ms':>10}"
        f" {'ratio':>7} {'target':>6}"
    )
    for m, n, target in HV_CASES:
        points = sphere_front(rng, n, m)
        ref = np.zeros(m)
        expected = moocore.hypervolume(points, ref=ref, maximise=True)
        got = mo_metrics.hypervolume(points, ref=ref)
        assert abs(got - expected) <= 1e-9 * expected, (m, n, got, expected)
        ours = seconds_per_call(
            lambda p=points, r=ref: mo_metrics.hypervolume(p, ref=r), args.budget
        )
        theirs = seconds_per_call(
            lambda p=points, r=ref: moocore.hypervolume(p, ref=r, maximise=True), args.budget
        )
        pymoo = None
        if PymooHV is not None:  # pymoo minimises
            indicator = PymooHV(ref_point=-ref)
            pymoo = seconds_per_call(lambda f=-points, i=indicator: i(f), args.budget)
        row(f"hypervolume {m}-D", n, ours, theirs, pymoo, target)
    for m, n, target in ND_CASES:
        points = rng.random((n, m))
        expected = moocore.is_nondominated(points, maximise=True)
        assert np.array_equal(mo_metrics.is_nondominated(points), expected)
        ours = seconds_per_call(lambda p=points: mo_metrics.is_nondominated(p), args.budget)
        theirs = seconds_per_call(
            lambda p=points: moocore.is_nondominated(p, maximise=True), args.budget
        )
        pymoo = None
        if NonDominatedSorting is not None:
            sorter = NonDominatedSorting()
            pymoo = seconds_per_call(
                lambda f=-points, s=sorter: s.do(f, only_non_dominated_front=True), args.budget
            )
        row(f"is_nondominated {m}-D", n, ours, theirs, pymoo, target)
    for m, n, target in CONTRIBUTION_CASES:  # on a front moocore's definition is ours
        points = sphere_front(rng, n, m)
        ref = np.zeros(m)
        expected = moocore.hv_contributions(points, ref=ref, maximise=True)
        got = mo_metrics.hypervolume_contributions(points, ref=ref)
        scale = 1e-9 * moocore.hypervolume(points, ref=ref, maximise=True)
        assert np.allclose(got, expected, rtol=1e-9, atol=scale), (m, n)
        ours = seconds_per_call(
            lambda p=points, r=ref: mo_metrics.hypervolume_contributions(p, ref=r), args.budget
        )
        theirs = seconds_per_call(
            lambda p=points, r=ref: moocore.hv_contributions(p, ref=r, maximise=True),
            args.budget,
        )
        row(f"hv_contributions {m}-D", n, ours, theirs, None, target)
    if PymooHV is not None:
        print(
            "note: pymoo's HV indicator delegates to moocore; its column is moocore plus overhead"
        )


if __name__ == "__main__":
    main()
