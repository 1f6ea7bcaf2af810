"""`pgmm report`: the HTML parses, every embedded image decodes, every front policy is listed."""

from __future__ import annotations

import base64
import csv
import io
import json
from html.parser import HTMLParser

import pytest
from PIL import Image

from pgmm.bench import make_plan, run_bench
from pgmm.cli import main
from pgmm.config import MOEADConfig, RAConfig
from pgmm.report import is_bench_folder, write_report

TINY_RA = [
    "--algo", "ra", "--num-tasks", "6", "--steps-per-task", "64", "--num-envs", "2",
    "--update-epochs", "1", "--num-minibatches", "2", "--no-tensorboard",
]  # flags beside their values  # fmt: skip


class _Page(HTMLParser):
    """Collects what the tests look at; fails on tags that do not nest."""

    VOID = frozenset({"img", "meta", "br", "link", "input", "hr"})

    def __init__(self):
        super().__init__()
        self.stack, self.images, self.links, self.rows = [], [], [], []
        self.tables = 0
        self.text = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs)
        if tag in ("a", "link", "script"):
            self.links.append((tag, attrs))
        if tag == "tr" and "data-policy-id" in attrs:
            self.rows.append(int(attrs["data-policy-id"]))
        if tag == "table":
            self.tables += 1
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack, f"</{tag}> without an open tag"
        assert self.stack[-1] == tag, f"</{tag}> closes <{self.stack[-1]}>"
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def _parse(path):
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    assert page.stack == [], f"unclosed tags: {page.stack}"
    return page


def _decode(img):
    src = img["src"]
    head, _, data = src.partition(",")
    assert head in ("data:image/png;base64", "data:image/gif;base64"), head[:40]
    image = Image.open(io.BytesIO(base64.b64decode(data, validate=True)))
    image.load()
    frames = getattr(image, "n_frames", 1)
    return head.split("/")[1].split(";")[0], image.size, frames


def _self_contained(page):
    for tag, attrs in page.links:
        assert tag == "a", f"<{tag}> in a self-contained page"
        assert attrs.get("href", "").startswith("#"), attrs
    for img in page.images:
        assert img["src"].startswith("data:")


@pytest.fixture(scope="module")
def cheetah_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "run"
    argv = ["train", "--env", "mo-HalfCheetah-v2", "--total-steps", "768", "--out", str(out),
            "--quiet", *TINY_RA]  # flags beside their values  # fmt: skip
    assert main(argv) == 0
    return out


def test_run_report_embeds_decodable_figures_and_animations_and_lists_the_front(
    cheetah_run, tmp_path
):
    out = write_report(
        cheetah_run, tmp_path / "r.html", animations=2, animation_steps=6, animation_size=(48, 36)
    )
    page = _parse(out)
    _self_contained(page)
    decoded = [_decode(img) for img in page.images]
    gifs = [d for d in decoded if d[0] == "gif"]
    pngs = [d for d in decoded if d[0] == "png"]
    assert len(gifs) == 2
    for _, (w, _), frames in gifs:
        assert w == 48
        assert frames == 7  # t = 0..6 at 20 fps (every step)
    assert len(pngs) == 2 + 2  # front, quality; one small front beside each animation
    archive = json.loads((cheetah_run / "archive.json").read_text())
    ids = [e["id"] for e in archive["entries"]]
    assert sorted(page.rows) == sorted(ids)  # every front policy once in the table
    text = " ".join(page.text)
    assert "RA on mo-HalfCheetah-v2" in text
    for name in ("run", "energy"):
        assert f"ω {name}" in text
    # the animated policies are linked from the table to their clip
    anchors = [a["href"] for tag, a in page.links if tag == "a"]
    assert len(anchors) == 2
    assert all(f'id="{href[1:]}"' in out.read_text() for href in anchors)


def test_run_report_without_animations_and_from_the_cli(cheetah_run, capsys):
    assert main(["report", str(cheetah_run), "--animations", "0"]) == 0
    out = cheetah_run / "report.html"
    assert f"wrote {out}" in capsys.readouterr().out
    page = _parse(out)
    assert [_decode(img)[0] for img in page.images] == ["png", "png"]
    assert len(page.rows) == len(json.loads((cheetah_run / "archive.json").read_text())["entries"])
    assert out.stat().st_mode & 0o777 == 0o644


def test_bench_report_has_the_ranked_table_and_the_fronts_of_every_env(tmp_path):
    plan = make_plan(
        envs=["mo-ToyPointMass-v0", "mo-ToyPointMass3-v0"],
        algos=["ra", "moead"],
        seeds=1,
        total_steps=384,
        ppo_overrides={
            "steps_per_task": 64,
            "num_envs": 2,
            "update_epochs": 1,
            "num_minibatches": 2,
        },
        algorithm_configs={
            "ra": RAConfig(num_tasks=3),
            "moead": MOEADConfig(num_tasks=3, neighbourhood=2, share_interval=1),
        },
    )
    run_bench(plan, tmp_path / "bench", log=lambda _: None)
    assert is_bench_folder(tmp_path / "bench")
    out = write_report(tmp_path / "bench", tmp_path / "bench.html")
    page = _parse(out)
    _self_contained(page)
    alts = [img["alt"] for img in page.images]
    assert alts == ["fronts on mo-ToyPointMass-v0", "fronts on mo-ToyPointMass3-v0"]
    sizes = [_decode(img)[1] for img in page.images]
    assert sizes[1][0] > sizes[0][0]  # three objectives: three pairwise projections
    html = out.read_text()
    with (tmp_path / "bench" / "table.csv").open() as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        if row["metric"] == "H" and row["env"] != "average":
            rank = float(row["rank"])
            assert f"({int(rank) if rank.is_integer() else rank})" in html
    assert html.count("average rank") == 2  # H and S
    assert page.tables == 2  # the ranked table and the runs
    assert html.count("<td>0</td>") >= 4  # every run (seed 0) is listed


def test_report_refuses_what_it_cannot_read(tmp_path, capsys):
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "neither a run folder" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "empty"), "--out", str(tmp_path / "r.pdf")]) == 2
    assert "out: expected an .html file" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "empty"), "--animations", "-1"]) == 2
    assert "--animations: expected a non-negative number" in capsys.readouterr().err


def test_three_objectives_show_every_pair_of_objectives(tmp_path):
    run = tmp_path / "run3"
    argv = ["train", "--env", "mo-ToyPointMass3-v0", "--total-steps", "384", "--out", str(run),
            "--quiet", *TINY_RA]  # flags beside their values  # fmt: skip
    assert main(argv) == 0
    page = _parse(write_report(run, tmp_path / "r3.html", animations=0))
    front_w, front_h = _decode(page.images[0])[1]
    assert front_w > 2 * front_h  # three projections side by side
    header = " ".join(page.text)
    for name in ("ω F1", "ω F2", "ω F3"):
        assert name in header
    assert sorted(page.rows) == sorted(
        e["id"] for e in json.loads((run / "archive.json").read_text())["entries"]
    )
