"""``pgmm report``: one self-contained HTML page about a run folder or a benchmark folder.

Everything the page shows is inside the file (figures as PNG data URIs, animations as GIF data
URIs, styles inline, no scripts), so it opens from disk, offline, and can be mailed or attached.

A **run** page: the summary (algorithm, environment, budget used, wall time, H and S of the final
archive), the front with every policy labelled by its archive id, a short animation of each of
the policies spread along the front (:func:`pgmm.render.spread_indices`) beside a small front
marking its point, hypervolume and sparsity over learning steps (``metrics.csv``), the table of
front policies, and the settings and package versions.

A **benchmark** page (the folder ``pgmm bench --out`` writes): the table of ``table.csv`` with
every algorithm's rank per row and the average ranks, the fronts of every environment (the union
of each algorithm's seeds, re-read from ``runs/<env>/<algo>/s<seed>``), Fig. 5 where
``adaptation_<env>.png`` exists, and every run's own H and S.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import time
from collections.abc import Callable, Iterable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from pgmm.algorithms import algorithm_label
from pgmm.runs import RunFolder, RunFolderError, atomic_write_text
from pgmm.settings import Settings

__all__ = ["bench_report", "is_bench_folder", "run_report", "write_report"]


def is_bench_folder(path: str | Path) -> bool:
    """Whether ``path`` looks like the output of ``pgmm bench`` (``table.csv`` and ``runs/``)."""
    folder = Path(path)
    return (folder / "table.csv").is_file() and (folder / "runs").is_dir()


def write_report(
    source: str | Path,
    out: str | Path,
    *,
    animations: int = 5,
    animation_steps: int = 150,
    animation_size: tuple[int, int] = (240, 180),
    seed: int = 0,
) -> Path:
    """Write the HTML report of a run folder or a benchmark folder to ``out``.

    Parameters
    ----------
    source : path
        A run folder (``pgmm train --out``) or a benchmark folder (``pgmm bench --out``).
    out : path
        The ``.html`` file to write.
    animations : int
        Run pages: number of policies spread along the front to animate (0: none).
    animation_steps : int
        Env steps of each animation (cut from the start of a deterministic episode).
    animation_size : (int, int)
        Width and height of each animation's picture.
    seed : int
        Reset seed of the animated episodes.
    """
    folder, target = Path(source), Path(out)
    if target.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"out: expected an .html file, got {str(out)!r}")
    if isinstance(animations, bool) or not isinstance(animations, int) or animations < 0:
        raise ValueError(f"animations: expected a non-negative integer, got {animations!r}")
    if is_bench_folder(folder):
        page = bench_report(folder)
    elif (folder / "config.json").is_file():
        page = run_report(
            RunFolder.open(folder),
            animations=animations,
            animation_steps=animation_steps,
            animation_size=animation_size,
            seed=seed,
        )
    elif not folder.is_dir():
        raise RunFolderError(f"run: {folder} is not a folder")
    else:
        raise RunFolderError(
            f"run: {folder} is neither a run folder (config.json) nor a benchmark folder "
            "(table.csv and runs/)"
        )
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(target, page)
    target.chmod(0o644)  # a page to share, unlike the private temporary file it was written as
    return target


# --- HTML pieces ----------------------------------------------------------------------------------

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0;
       color: #1d1d1f; background: #f6f6f8; }
main { max-width: 1180px; margin: 0 auto; padding: 24px 28px 48px; }
h1 { font-size: 1.6em; margin: 0 0 4px; }
h2 { font-size: 1.2em; margin: 32px 0 10px; border-bottom: 1px solid #ddd; padding-bottom: 4px; }
.sub { color: #666; margin: 0 0 18px; font-size: 0.92em; }
.cards { display: flex; flex-wrap: wrap; gap: 10px; }
.stat { background: #fff; border: 1px solid #e2e2e6; border-radius: 8px; padding: 6px 12px;
        min-width: 96px; }
.stat b { display: block; font-size: 1.05em; }
.stat span { color: #666; font-size: 0.8em; }
figure { margin: 0; }
img.fig { max-width: 100%; background: #fff; border: 1px solid #e2e2e6; border-radius: 6px; }
.note { color: #555; font-size: 0.88em; }
.policies { display: flex; flex-wrap: wrap; gap: 14px; }
.policy { background: #fff; border: 1px solid #e2e2e6; border-radius: 8px; padding: 8px;
          display: flex; gap: 8px; align-items: flex-start; }
.policy img.anim { border-radius: 4px; display: block; }
.policy img.mini { width: 200px; display: block; }
.policy h3 { font-size: 0.95em; margin: 2px 0 4px; }
.policy .facts { font-size: 0.8em; color: #333; line-height: 1.45; }
table { border-collapse: collapse; background: #fff; font-size: 0.86em; }
th, td { border: 1px solid #e0e0e4; padding: 3px 8px; text-align: right; }
th { background: #efeff3; }
td.l, th.l { text-align: left; }
tr.shown td { background: #fff4e5; }
td.best { font-weight: bold; }
details pre { background: #fff; border: 1px solid #e2e2e6; padding: 8px; font-size: 0.8em;
              overflow-x: auto; }
"""


def _esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _img(data: bytes, mime: str, alt: str, css: str = "fig") -> str:
    return f'<img class="{css}" alt="{_esc(alt)}" src="{_data_uri(data, mime)}">'


def _page(title: str, subtitle: str, body: Iterable[str]) -> str:
    made = time.strftime("%Y-%m-%d %H:%M")
    try:
        version = metadata.version("pgmm-algo")
    except metadata.PackageNotFoundError:
        version = "?"
    return "\n".join(
        [
            "<!DOCTYPE html>",
            '<html lang="en">',
            "<head>",
            '<meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f"<title>{_esc(title)}</title>",
            f"<style>{_STYLE}</style>",
            "</head>",
            "<body><main>",
            f"<h1>{_esc(title)}</h1>",
            f'<p class="sub">{subtitle} · report made {made} by pgmm {_esc(version)}</p>',
            *body,
            "</main></body>",
            "</html>",
            "",
        ]
    )


def _stats(items: Sequence[tuple[str, str]]) -> str:
    cells = "".join(
        f'<div class="stat"><b>{_esc(value)}</b><span>{_esc(label)}</span></div>'
        for label, value in items
    )
    return f'<div class="cards">{cells}</div>'


def _table(header: Sequence[str], rows: Iterable[str], left: int = 0) -> str:
    head = "".join(
        f'<th class="l">{_esc(h)}</th>' if i < left else f"<th>{_esc(h)}</th>"
        for i, h in enumerate(header)
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def _g(value: float, digits: int = 5) -> str:
    return f"{value:.{digits}g}"


def _duration(seconds: float) -> str:
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h {m:02d}m" if h else (f"{m}m {s:02d}s" if m else f"{s}s")


# --- a run ----------------------------------------------------------------------------------------


def run_report(
    run: RunFolder,
    *,
    animations: int = 5,
    animation_steps: int = 150,
    animation_size: tuple[int, int] = (240, 180),
    seed: int = 0,
) -> str:
    """The HTML page of a run folder (see the module docstring)."""
    from pgmm.archive import ParetoArchive
    from pgmm.envs import env_dims
    from pgmm.plotting import figure_png, front_figure, quality_figure

    settings = Settings.from_dict(run.config())
    env_id = settings.run.env_id
    names = list(env_dims(env_id).objective_names)
    record = run.load_archive()
    archive = ParetoArchive.from_json_dict(record)
    metrics = run.load_metrics()
    positive = settings.run.positive_front_only
    label = algorithm_label(settings.algo)
    objectives = archive.objectives
    order = [int(i) for i in np.argsort(-objectives[:, 0], kind="stable")] if len(archive) else []

    shown: list[int] = []
    if animations and len(archive):
        from pgmm.render import spread_indices

        shown = spread_indices(objectives, animations).tolist()

    last = metrics[-1] if metrics else {}
    summary = [
        (
            "learning steps",
            f"{int(last.get('learning_steps', 0)):,} / {settings.run.total_steps:,}",
        ),
        ("evaluation steps", f"{int(last.get('eval_steps', 0)):,}"),
        ("wall time", _duration(last.get("wall_seconds", 0.0))),
        ("learning steps / s", f"{last.get('steps_per_second', 0.0):,.0f}"),
        ("policies on the front", str(len(archive))),
        ("hypervolume H", _g(archive.hypervolume(positive_only=positive))),
        ("sparsity S", _g(archive.sparsity(positive_only=positive))),
    ]
    ref = ", ".join(f"{v:g}" for v in archive.ref_point)
    rule = (
        "objective vectors with a negative entry are left out of the front H and S are computed on"
        if positive
        else "every archived objective vector counts"
    )
    body = [
        _stats(summary),
        f'<p class="note">H: reference point ({ref}); {rule}. '
        "Objective vectors are raw undiscounted returns of deterministic episodes.</p>",
        "<h2>Pareto front</h2>",
    ]
    if len(archive):
        labels = [f"#{e.id}" for e in archive.entries]
        fig = front_figure(
            objectives,
            names,
            labels,
            highlight=shown,
            title=f"{label} on {env_id}: {len(archive)} policies",
        )
        body.append(f"<figure>{_img(figure_png(fig), 'image/png', 'the Pareto front')}</figure>")
        if shown:
            body.append(
                '<p class="note">Labels are archive ids (<code>pgmm render --policy ID</code>); '
                "orange: the policies animated below.</p>"
            )
    else:
        body.append('<p class="note">The archive is empty.</p>')

    if shown:
        body.append("<h2>Policies along the front</h2>")
        body.append(
            _animations(
                run,
                settings,
                record,
                shown,
                names,
                steps=animation_steps,
                size=animation_size,
                seed=seed,
            )
        )

    body.append("<h2>Quality over training</h2>")
    body.append(
        f"<figure>{_img(figure_png(quality_figure(metrics)), 'image/png', 'H and S')}</figure>"
    )

    body.append("<h2>Front policies</h2>")
    header = ["id", *(f"ω {n}" for n in names), *names, "found at step", "iteration", "origin"]
    rows = []
    for i in order:
        e = archive.entries[i]
        css = ' class="shown"' if i in shown else ""
        ident = f'<a href="#policy-{e.id}">#{e.id}</a>' if i in shown else f"#{e.id}"
        cells = [
            f'<td class="l">{ident}</td>',
            *(f"<td>{w:.3f}</td>" for w in e.preference),
            *(f"<td>{f:.2f}</td>" for f in e.objectives),
            f"<td>{e.step:,}</td>",
            f"<td>{e.iteration}</td>",
            f'<td class="l">{_esc(e.origin)}</td>',
        ]
        rows.append(f'<tr data-policy-id="{e.id}"{css}>{"".join(cells)}</tr>')
    body.append(_table(header, rows, left=1))
    body.append(
        '<p class="note">Sorted by the first objective; highlighted rows are animated above.</p>'
    )

    config_text = json.dumps(run.config(), indent=2, sort_keys=True)
    versions = json.loads((run.path / "config.json").read_text(encoding="utf-8")).get(
        "versions", {}
    )
    body.append("<h2>Settings</h2>")
    body.append(
        f"<details><summary>configuration (config.json)</summary><pre>{_esc(config_text)}</pre>"
        "</details>"
    )
    body.append(
        "<details><summary>package versions of the run</summary><pre>"
        + _esc(json.dumps(versions, indent=2, sort_keys=True))
        + "</pre></details>"
    )
    subtitle = f"run folder <code>{_esc(run.path.resolve())}</code> · seed {settings.run.seed}"
    return _page(f"{label} on {env_id}", subtitle, body)


def _animations(
    run: RunFolder,
    settings: Settings,
    record: dict[str, Any],
    shown: Sequence[int],
    names: Sequence[str],
    *,
    steps: int,
    size: tuple[int, int],
    seed: int,
) -> str:
    from pgmm.archive import ParetoArchive
    from pgmm.plotting import figure_png, point_figure
    from pgmm.render import gif_bytes

    states = run.load_policies().get("archive", [])
    archive = ParetoArchive.from_json_dict(record, policy_states=states)
    width, height = size
    cards = []
    for i in shown:
        entry = archive.entries[i]
        gif, result = gif_bytes(
            settings.run.env_id,
            entry,
            objective_names=names,
            normalize_obs=settings.ppo.normalize_obs,
            obs_clip=settings.ppo.obs_clip,
            width=width,
            height=height,
            max_steps=steps,
            seed=seed,
        )
        clip = result.clips[0]
        point = figure_png(point_figure(archive.objectives, i, names))
        weights = ", ".join(f"{w:.3f}" for w in entry.preference)
        values = "<br>".join(
            f"{_esc(n)}: {f:.2f}" for n, f in zip(names, entry.objectives, strict=True)
        )
        cards.append(
            f'<div class="policy" id="policy-{entry.id}">'
            f"{_img(gif, 'image/gif', f'policy #{entry.id} acting', css='anim')}"
            f"<div><h3>#{entry.id}</h3>{_img(point, 'image/png', 'its point', css='mini')}"
            f'<div class="facts">ω = ({weights})<br>{values}<br>'
            f"clip: first {int(clip.lengths[0])} steps, {result.fps:.0f} fps</div></div></div>"
        )
    return (
        '<div class="policies">' + "".join(cards) + "</div>"
        '<p class="note">Deterministic episodes (the Gaussian\'s mean); captions: archive id, '
        "preference ω, step t, and each objective's return so far. The facts beside each "
        "clip are the policy's archived objective vector, measured on whole episodes.</p>"
    )


# --- a benchmark ----------------------------------------------------------------------------------


def _bench_layout(folder: Path) -> tuple[list[str], list[str], list[int]]:
    plan_file = folder / "plan.json"
    if plan_file.is_file():
        plan = json.loads(plan_file.read_text(encoding="utf-8"))
        return list(plan["envs"]), list(plan["algos"]), [int(s) for s in plan["seeds"]]
    runs = folder / "runs"
    envs = sorted(p.name for p in runs.iterdir() if p.is_dir())
    algos = sorted({p.name for env in envs for p in (runs / env).iterdir() if p.is_dir()})
    seeds = sorted(
        {
            int(p.name[1:])
            for env in envs
            for algo in algos
            if (runs / env / algo).is_dir()
            for p in (runs / env / algo).iterdir()
            if p.name.startswith("s") and p.name[1:].isdigit()
        }
    )
    return envs, algos, seeds


def _read_table(folder: Path) -> list[dict[str, str]]:
    with (folder / "table.csv").open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    needed = {"env", "metric", "algo", "mean", "std", "runs", "rank"}
    if rows and not needed <= set(rows[0]):
        raise RunFolderError(
            f"run: {folder / 'table.csv'} lacks columns {sorted(needed - set(rows[0]))}"
        )
    return rows


def bench_report(folder: str | Path) -> str:
    """The HTML page of a ``pgmm bench`` folder (see the module docstring)."""
    from pgmm.bench import DONE_FILE, _exponent, _front_of_runs
    from pgmm.envs import env_dims
    from pgmm.plotting import figure_png, fronts_figure

    folder = Path(folder)
    envs, algos, seeds = _bench_layout(folder)
    rows = _read_table(folder)
    labels = {a: algorithm_label(a) for a in algos}
    body = [
        _stats(
            [
                ("environments", str(len(envs))),
                ("algorithms", str(len(algos))),
                ("seeds", str(len(seeds))),
            ]
        ),
        "<h2>Table: hypervolume H and sparsity S, with ranks</h2>",
    ]
    note = folder / "table.md"
    if note.is_file():
        first = note.read_text(encoding="utf-8").splitlines()[0]
        body.append(f'<p class="note">{_esc(first)}</p>')
    body.append(_rank_table(rows, envs, algos, labels, _exponent))

    body.append("<h2>Fronts</h2>")
    for env in envs:
        names = list(env_dims(env).objective_names)
        fronts = {
            labels[a]: _front_of_runs(
                [folder / "runs" / env / a / f"s{s}" for s in seeds], positive_only=True
            )
            for a in algos
        }
        fig = fronts_figure(fronts, names, f"{env}: non-dominated objective vectors")
        body.append(f"<figure>{_img(figure_png(fig), 'image/png', f'fronts on {env}')}</figure>")
        adaptation = folder / f"adaptation_{env}.png"
        if adaptation.is_file():
            body.append(
                f"<figure>{_img(adaptation.read_bytes(), 'image/png', f'adaptation on {env}')}"
                "</figure>"
            )
    body.append(
        '<p class="note">Each algorithm: the union of its seeds\' final archives, non-negative '
        "vectors, non-dominated.</p>"
    )

    body.append("<h2>Runs</h2>")
    run_rows = []
    for env in envs:
        for a in algos:
            for s in seeds:
                path = folder / "runs" / env / a / f"s{s}"
                done = path / DONE_FILE
                if done.is_file():
                    summary = json.loads(done.read_text(encoding="utf-8"))
                    cells = [
                        _g(float(summary["hypervolume"])),
                        _g(float(summary["sparsity"])),
                        str(summary["archive_size"]),
                        f"{int(summary['learning_steps']):,}",
                    ]
                else:
                    state = "unfinished" if path.is_dir() else "not started"
                    cells = [state, "", "", ""]
                run_rows.append(
                    f'<tr><td class="l">{_esc(env)}</td><td class="l">{_esc(labels[a])}</td>'
                    f"<td>{s}</td>" + "".join(f"<td>{_esc(c)}</td>" for c in cells) + "</tr>"
                )
    body.append(
        _table(
            ["environment", "algorithm", "seed", "H", "S", "archive", "learning steps"],
            run_rows,
            left=2,
        )
    )
    subtitle = f"benchmark folder <code>{_esc(folder.resolve())}</code>"
    return _page(f"Benchmark: {folder.resolve().name}", subtitle, body)


def _rank_table(
    rows: Sequence[dict[str, str]],
    envs: Sequence[str],
    algos: Sequence[str],
    labels: dict[str, str],
    exponent: Callable[[Sequence[float]], int],
) -> str:
    from pgmm.bench import _complete

    cells: dict[tuple[str, str, str], dict[str, str]] = {
        (r["env"], r["metric"], r["algo"]): r for r in rows
    }
    out = []
    for env in [*envs, "average"]:
        learning = _complete([cells.get((env, "learning_steps", a)) for a in algos])
        evaluation = _complete([cells.get((env, "eval_steps", a)) for a in algos])
        if learning is not None and evaluation is not None:
            tds = "".join(
                f"<td>{float(lc['mean']) / 1e6:.3g} + {float(ec['mean']) / 1e6:.3g}</td>"
                for lc, ec in zip(learning, evaluation, strict=True)
            )
            out.append(
                f'<tr><td class="l">{_esc(env)}</td><td class="l">steps: learning + '
                f"evaluation (×10<sup>6</sup>)</td>{tds}</tr>"
            )
        for metric in ("H", "S"):
            row = _complete([cells.get((env, metric, a)) for a in algos])
            if env == "average":
                if row is None:
                    continue
                ranks = [float(c["rank"]) for c in row]
                best = min(ranks)
                tds = "".join(
                    f'<td class="best">{r:.2f}</td>' if r == best else f"<td>{r:.2f}</td>"
                    for r in ranks
                )
                out.append(
                    f'<tr><td class="l">average rank</td><td class="l">{metric}</td>{tds}</tr>'
                )
                continue
            if row is None:
                tds = "".join("<td>—</td>" for _ in algos)
                out.append(
                    f'<tr><td class="l">{_esc(env)}</td><td class="l">{metric}</td>{tds}</tr>'
                )
                continue
            means = [float(c["mean"]) for c in row]
            exp = exponent(means)
            scale = 10.0**exp
            ranks = [float(c["rank"]) for c in row]
            best = min(ranks)
            tds_list: list[str] = []
            for c, r in zip(row, ranks, strict=True):
                rank = str(int(r)) if r.is_integer() else f"{r:.1f}"
                text = f"{float(c['mean']) / scale:.2f} ± {float(c['std']) / scale:.2f} ({rank})"
                css = ' class="best"' if r == best else ""
                tds_list.append(f"<td{css}>{_esc(text)}</td>")
            out.append(
                f'<tr><td class="l">{_esc(env)}</td><td class="l">{metric} (×10<sup>{exp}'
                f"</sup>)</td>{''.join(tds_list)}</tr>"
            )
    return _table(["environment", "metric", *(labels[a] for a in algos)], out, left=2)
