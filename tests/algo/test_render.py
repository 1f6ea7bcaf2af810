"""`pgmm render`: which policies, and real videos of real MuJoCo episodes read back from disk."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image, ImageSequence

from pgmm.archive import ArchiveEntry, ParetoArchive
from pgmm.cli import main
from pgmm.render import (
    PANEL_GAP,
    caption_height,
    choose_policies,
    frames_per_episode,
    render_run,
    spread_indices,
)
from pgmm.runs import RunFolder

TINY_RA = [
    "--algo", "ra", "--num-tasks", "6", "--steps-per-task", "64", "--num-envs", "2",
    "--update-epochs", "1", "--num-minibatches", "2", "--no-tensorboard",
]  # flags beside their values  # fmt: skip


@pytest.fixture(scope="module")
def cheetah_run(tmp_path_factory):
    """A real mo-HalfCheetah-v2 run folder with a few archived policies."""
    out = tmp_path_factory.mktemp("render") / "run"
    argv = ["train", "--env", "mo-HalfCheetah-v2", "--total-steps", "768", "--out", str(out),
            "--quiet", *TINY_RA]  # flags beside their values  # fmt: skip
    assert main(argv) == 0
    return out


def _archive(points, preferences=None):
    archive = ParetoArchive(len(points[0]))
    prefs = preferences or [np.full(len(p), 1 / len(p)) for p in points]
    archive.add(
        [ArchiveEntry(p, w, step=1, iteration=0) for p, w in zip(points, prefs, strict=True)]
    )
    return archive


# --- which policies -------------------------------------------------------------------------------


def test_spread_starts_from_both_extremes_and_fills_the_largest_gap():
    front = [[float(i), 10.0 - i] for i in range(11)]
    assert spread_indices(front, 2).tolist() == [10, 0]
    assert spread_indices(front, 3).tolist() == [10, 5, 0]
    assert spread_indices(front, 20).tolist() == list(range(10, -1, -1))  # all, best F1 first


def test_spread_scales_each_objective_so_that_units_do_not_matter():
    # F2 spans 1000x F1's range: unscaled, the middle pick would be decided by F2 alone
    front = np.array([[0.0, 3000.0], [0.1, 2000.0], [0.9, 1900.0], [1.0, 0.0]])
    assert sorted(spread_indices(front, 3).tolist()) == [0, 2, 3]


def test_spread_in_three_objectives_picks_the_corners():
    corners = np.eye(3) * 5.0
    points = np.vstack([corners, [[1.6, 1.7, 1.7], [1.7, 1.6, 1.7]]])
    assert sorted(spread_indices(points, 3).tolist()) == [0, 1, 2]


@pytest.mark.parametrize(
    ("objectives", "count", "message"),
    [
        (np.zeros((0, 2)), 2, "objectives: expected a non-empty"),
        ([[1.0, 2.0]], 0, "count: expected a positive integer, got 0"),
        ([[1.0, 2.0]], True, "count: expected a positive integer"),
    ],
)
def test_spread_refuses_bad_input(objectives, count, message):
    with pytest.raises(ValueError, match=message):
        spread_indices(objectives, count)


def test_choose_by_id_by_nearest_preference_or_spread():
    archive = _archive([[3.0, 0.0], [2.0, 2.0], [0.0, 3.0]], [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]])
    ids = [e.id for e in archive.entries]
    assert choose_policies(archive, ids=[ids[2], ids[0]]) == [2, 0]
    assert choose_policies(archive, weights=[[0.6, 0.4], [0.0, 1.0]]) == [1, 2]
    assert choose_policies(archive, count=2) == [0, 2]
    with pytest.raises(ValueError, match=r"policy: expected ids of archived policies"):
        choose_policies(archive, ids=[99])
    with pytest.raises(ValueError, match="got both"):
        choose_policies(archive, ids=[ids[0]], weights=[[0.5, 0.5]])
    with pytest.raises(ValueError, match="weights: expected non-negative weights summing to 1"):
        choose_policies(archive, weights=[[0.5, 0.6]])
    with pytest.raises(ValueError, match=r"in every row, got row 1: \[0.5, 0.6\] \(sum 1.1\)"):
        choose_policies(archive, weights=[[0.5, 0.5], [0.5, 0.6]])
    with pytest.raises(ValueError, match="got an empty archive"):
        choose_policies(ParetoArchive(2))


# --- real videos ----------------------------------------------------------------------------------


def _gif_frames(path):
    with Image.open(path) as image:
        frames = [np.asarray(frame.convert("RGB")) for frame in ImageSequence.Iterator(image)]
        return frames, image.size, image.info.get("duration")


def test_side_by_side_gif_has_the_frames_and_size_the_episodes_give(cheetah_run, tmp_path):
    run = RunFolder.open(cheetah_run)
    out = tmp_path / "side.gif"
    width, height, every, steps = 64, 48, 5, 12
    result = render_run(run, out, count=3, width=width, height=height, every=every, max_steps=steps)
    k = len(result.clips)
    assert k == 3
    expected = frames_per_episode(steps, every)  # t = 0, 5, 10, 12
    assert expected == 4
    frames, size, duration = _gif_frames(out)
    assert len(frames) == result.frames == expected
    panel_h = height + caption_height(width)
    assert size == result.size == (k * width + (k - 1) * PANEL_GAP, panel_h)
    dt = 0.05  # HalfCheetah: 5 MuJoCo steps of 0.01 s
    assert result.fps == pytest.approx(1 / (every * dt))
    assert duration == 250  # ms per frame: real time
    for clip in result.clips:
        assert clip.lengths.tolist() == [steps]
    # the caption changes with t and the returns; the picture is not blank
    caption = [f[: caption_height(width), :width] for f in frames]
    assert not np.array_equal(caption[0], caption[-1])
    assert frames[-1][caption_height(width) :].std() > 10


def test_a_whole_episode_ends_on_the_archived_objective_vector(cheetah_run, tmp_path):
    run = RunFolder.open(cheetah_run)
    record = json.loads((cheetah_run / "archive.json").read_text())
    entry = record["entries"][0]
    result = render_run(
        run, tmp_path / "one.gif", ids=[entry["id"]], width=32, height=24, every=100
    )
    (clip,) = result.clips
    assert clip.lengths.tolist() == [500]
    assert result.frames == frames_per_episode(500, 100) == 6
    # the same deterministic episode as the run's evaluation (no reset noise in HalfCheetah)
    np.testing.assert_allclose(clip.returns[0], entry["objectives"], rtol=1e-9)


def test_sequence_layout_and_several_episodes_count_every_frame(cheetah_run, tmp_path):
    run = RunFolder.open(cheetah_run)
    out = tmp_path / "seq.gif"
    result = render_run(
        run,
        out,
        count=2,
        episodes=2,
        layout="sequence",
        width=48,
        height=32,
        every=4,
        max_steps=9,
    )
    frames, size, _ = _gif_frames(out)
    assert len(frames) == result.frames == 2 * 2 * frames_per_episode(9, 4)
    assert size == (48, 32 + caption_height(48))
    for clip in result.clips:
        assert clip.returns.shape == (2, 2)
        np.testing.assert_array_equal(clip.returns[0], clip.returns[1])  # deterministic


def test_mp4_has_the_frames_and_a_macroblock_aligned_size(cheetah_run, tmp_path):
    ffmpeg = pytest.importorskip("imageio_ffmpeg")
    run = RunFolder.open(cheetah_run)
    out = tmp_path / "grid.mp4"
    result = render_run(run, out, count=3, columns=2, width=64, height=48, every=3, max_steps=10)
    raw_w = 2 * 64 + PANEL_GAP
    raw_h = 2 * (48 + caption_height(64)) + PANEL_GAP
    assert result.size == (-(-raw_w // 16) * 16, -(-raw_h // 16) * 16)
    frames, _ = ffmpeg.count_frames_and_secs(str(out))
    assert frames == result.frames == frames_per_episode(10, 3)
    reader = ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert tuple(meta["size"]) == result.size
    reader.close()


def test_cli_render(cheetah_run, tmp_path, capsys):
    out = tmp_path / "cli.gif"
    argv = ["render", str(cheetah_run), "--count", "2", "--size", "40x30", "--max-steps", "6",
            "--every", "3", "--out", str(out)]  # flags beside their values  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert f"wrote {out} (3 frames" in text
    assert text.count(" over 6 steps") == 2
    assert _gif_frames(out)[1] == (2 * 40 + PANEL_GAP, 30 + caption_height(40))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--out", "x.avi"], "out: expected a .mp4 or .gif file, got 'x.avi'"),
        (["--out", "x.gif", "--policy", "9999"], "policy: expected ids of archived policies"),
        (["--out", "x.gif", "--policy", "a"], "--policy: expected comma-separated ids"),
        (["--out", "x.gif", "--weights", "0.5,0.6"], "--weights: expected non-negative weights"),
        (["--out", "x.gif", "--size", "10"], "--size: expected WIDTHxHEIGHT"),
        (["--out", "x.gif", "--episodes", "0"], "--episodes: expected a positive number"),
        (["--out", "x.gif", "--layout", "sequence", "--every", "0"], "every: expected a pos"),
    ],
)
def test_cli_render_refuses_bad_input(cheetah_run, tmp_path, extra, message, capsys):
    extra = [str(tmp_path / a) if a.startswith("x.") else a for a in extra]
    assert main(["render", str(cheetah_run), *extra]) == 2
    assert message in capsys.readouterr().err.replace(str(tmp_path) + "/", "")
