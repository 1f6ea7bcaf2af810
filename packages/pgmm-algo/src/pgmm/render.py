"""``pgmm render``: videos of archived policies acting deterministically, each frame captioned.

Every policy runs its own episodes in its own physics env (``gymnasium.make(env_id)``), acting
with the Gaussian's mean on observations normalised by its frozen moments, exactly as
:func:`pgmm.evaluation.evaluate` measures ``F(π)``: for an env without reset noise, the return
a video ends with is the policy's archived objective vector. One off-screen render env (its own
model, ``render_mode="rgb_array"``, the robot's ``track`` camera, which follows it) draws every
policy's state in turn, so however many policies a video shows there is one OpenGL context.

Frames are taken after reset (``t = 0``), every ``every`` env steps, and at the last step of each
episode, so an episode of ``T`` steps gives ``T // every + 1 + (T % every > 0)`` frames. With
``layout="side-by-side"`` the policies play at once in a grid (a policy whose episodes are over
keeps its last frame) and the video has as many frames as the longest policy; with
``layout="sequence"`` they play one after another. A panel is ``width × (height + caption)``
pixels; a grid puts ``PANEL_GAP`` pixels between panels, and an mp4 is padded to multiples of 16
(the H.264 macroblock). Each panel has a caption strip above the
picture: the policy's archive id, its preference ω, the step, and the return of every objective
so far. Playback is real time: ``fps = 1 / (every · dt)``; by default ``every`` is the smallest
stride that keeps fps at or below 25 (GIF players round frame delays to 10 ms and treat very
short ones as 100 ms).

GIFs are written with Pillow (a dependency of matplotlib) on one palette taken from the first
frame; mp4 (H.264) needs the ``video`` extra, ``pip install 'pgmm-algo[video]'``
(imageio-ffmpeg, which ships its own ffmpeg). Headless machines render with ``MUJOCO_GL=egl``
(or ``osmesa``). Shadows are off unless asked for: with software OpenGL they cost about 6x.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol, runtime_checkable

import numpy as np

from pgmm.archive import ArchiveEntry, ParetoArchive
from pgmm.runs import RunFolder
from pgmm.settings import Settings

__all__ = [
    "PolicyClip",
    "RenderResult",
    "caption_height",
    "choose_policies",
    "frames_per_episode",
    "render_policies",
    "render_run",
    "spread_indices",
]

LAYOUTS = ("side-by-side", "sequence")
MAX_FPS = 25.0
PANEL_GAP = 4  # pixels between the panels of a side-by-side grid
_BACKGROUND = (24, 24, 28)
_CAPTION_TEXT = (240, 240, 240)
_CAPTION_DIM = (150, 150, 160)


class RenderError(ValueError):
    """Rendering could not start (no OpenGL context, no video encoder, ...)."""


# --- which policies -------------------------------------------------------------------------------


def spread_indices(objectives: Any, count: int) -> np.ndarray:
    """Indices of ``count`` points spread along a front, ordered by the first objective (desc).

    Farthest-point sampling on the objectives scaled to [0, 1] per objective: it starts from the
    point best in the first objective and repeatedly adds the point farthest from those chosen,
    so the extremes of a 2-D front come first and the rest fill the largest gaps.

    Examples
    --------
    >>> spread_indices([[0, 9], [1, 8], [2, 6], [3, 4], [4, 2], [5, 1], [6, 0]], 3).tolist()
    [6, 3, 0]
    """
    points = np.asarray(objectives, dtype=np.float64)
    if points.ndim != 2 or points.shape[0] == 0:
        raise ValueError(f"objectives: expected a non-empty (n, m) array, got {points.shape}")
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count <= 0:
        raise ValueError(f"count: expected a positive integer, got {count!r}")
    n = points.shape[0]
    if count >= n:
        chosen = list(range(n))
    else:
        span = points.max(axis=0) - points.min(axis=0)
        scaled = (points - points.min(axis=0)) / np.where(span > 0, span, 1.0)
        chosen = [int(np.argmax(points[:, 0]))]
        distance = np.linalg.norm(scaled - scaled[chosen[0]], axis=1)
        while len(chosen) < count:
            nxt = int(np.argmax(distance))
            chosen.append(nxt)
            distance = np.minimum(distance, np.linalg.norm(scaled - scaled[nxt], axis=1))
    return np.array(sorted(chosen, key=lambda i: (-points[i, 0], i)), dtype=np.int64)


def choose_policies(
    archive: ParetoArchive,
    *,
    ids: Sequence[int] | None = None,
    weights: Sequence[Any] | None = None,
    count: int = 5,
) -> list[int]:
    """Positions in ``archive.entries`` of the policies to show.

    ``ids``: the archive ids given (as ``pgmm report`` and ``archive.json`` show them).
    ``weights``: for each preference, the archived policy trained for the nearest one (Euclidean).
    Neither: ``count`` policies spread along the front (:func:`spread_indices`).
    """
    if len(archive) == 0:
        raise ValueError("run: expected an archive with a policy to show, got an empty archive")
    if ids is not None and weights is not None:
        raise ValueError("policy: expected policy ids or preference weights, got both")
    if ids is not None:
        by_id = {entry.id: i for i, entry in enumerate(archive.entries)}
        missing = [i for i in ids if i not in by_id]
        if missing or not ids:
            raise ValueError(
                f"policy: expected ids of archived policies ({sorted(by_id)}), got {list(ids)}"
            )
        return [by_id[i] for i in ids]
    if weights is not None:
        from pgmm._validation import preference_matrix

        if len(weights) == 0:
            raise ValueError("weights: expected at least one preference, got none")
        wanted = preference_matrix(weights, "weights", archive.reward_dim)
        gaps = np.linalg.norm(archive.preferences[None] - wanted[:, None], axis=2)
        return [int(np.argmin(row)) for row in gaps]
    return spread_indices(archive.objectives, count).tolist()


def frames_per_episode(length: int, every: int) -> int:
    """Frames of an episode of ``length`` steps sampled every ``every`` steps (see the module).

    Examples
    --------
    >>> frames_per_episode(500, 1), frames_per_episode(500, 5), frames_per_episode(7, 3)
    (501, 101, 4)
    """
    return length // every + 1 + (length % every > 0)


# --- recording ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PolicyClip:
    """What was recorded of one policy."""

    entry_id: int
    preference: np.ndarray
    returns: np.ndarray
    """[episodes, m] raw undiscounted return of each episode."""
    lengths: np.ndarray
    """[episodes] its length in env steps."""


@dataclass(frozen=True)
class RenderResult:
    """Outcome of :func:`render_policies`."""

    path: Path | None
    frames: int
    size: tuple[int, int]
    """(width, height) of the video's frames."""
    fps: float
    clips: list[PolicyClip]


@dataclass
class _Snapshot:
    qpos: np.ndarray
    qvel: np.ndarray
    t: int
    returns: np.ndarray
    episode: int
    final: bool  # the last frame of the policy's last episode


class _Actor:
    """One policy's deterministic episodes in its own physics env, as a stream of snapshots."""

    def __init__(
        self,
        env_id: str,
        entry: ArchiveEntry,
        *,
        normalize_obs: bool,
        obs_clip: float | None,
        episodes: int,
        every: int,
        max_steps: int | None,
        seed: int,
    ) -> None:
        import gymnasium
        from gymnasium.spaces import Box

        from pgmm.nets import StackedPolicy

        if entry.policy_state is None:
            raise ValueError(
                f"policy: expected the weights of archived policy #{entry.id} in policies.pt, "
                "got none"
            )
        self.entry = entry
        self.policy = StackedPolicy.from_states(
            [entry.policy_state], normalize_obs=normalize_obs, obs_clip=obs_clip
        )
        horizon = gymnasium.registry[env_id].max_episode_steps
        if max_steps is not None and (horizon is None or max_steps < horizon):
            self.env = gymnasium.make(env_id, max_episode_steps=max_steps)
        else:
            self.env = gymnasium.make(env_id)
        space = self.env.action_space
        if not isinstance(space, Box):
            self.env.close()
            raise ValueError(f"env_id: expected a Box action space, got {space} for {env_id!r}")
        self.low = np.asarray(space.low, dtype=np.float32)
        self.high = np.asarray(space.high, dtype=np.float32)
        self.episodes, self.every, self.seed = episodes, every, seed
        m = entry.objectives.shape[0]
        self.returns = np.zeros((episodes, m))
        self.lengths = np.zeros(episodes, dtype=np.int64)

    def snapshots(self) -> Iterator[_Snapshot]:
        raw = self.env.unwrapped
        obs_dim = self.policy.obs_dim
        for episode in range(self.episodes):
            obs, _ = self.env.reset(seed=self.seed + episode)
            ret = np.zeros_like(self.returns[episode])
            t, done = 0, False
            last = episode == self.episodes - 1
            yield self._snap(raw, t, ret, episode, final=False)
            while not done:
                x = np.asarray(obs, dtype=np.float64).reshape(1, 1, obs_dim)
                action = self.policy.act(x, deterministic=True)[0][0, 0]
                obs, reward, terminated, truncated, _ = self.env.step(
                    np.clip(action, self.low, self.high)
                )
                ret += np.asarray(reward, dtype=np.float64)
                t += 1
                done = bool(terminated or truncated)
                if done:
                    self.returns[episode], self.lengths[episode] = ret, t
                if done or t % self.every == 0:
                    yield self._snap(raw, t, ret, episode, final=done and last)

    @staticmethod
    def _snap(raw: Any, t: int, ret: np.ndarray, episode: int, *, final: bool) -> _Snapshot:
        return _Snapshot(raw.data.qpos.copy(), raw.data.qvel.copy(), t, ret.copy(), episode, final)

    def clip(self) -> PolicyClip:
        return PolicyClip(
            self.entry.id, self.entry.preference.copy(), self.returns.copy(), self.lengths.copy()
        )

    def close(self) -> None:
        self.env.close()


@runtime_checkable
class _MujocoScene(Protocol):
    """What the painter needs of the unwrapped env (gymnasium's MuJoCo envs have it too)."""

    @property
    def model(self) -> Any: ...  # a mujoco.MjModel (the bindings are untyped)

    @property
    def dt(self) -> float: ...

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None: ...

    def render(self) -> Any: ...


class _Painter:
    """Draws snapshots into captioned panels with one off-screen render env."""

    def __init__(
        self,
        env_id: str,
        *,
        width: int,
        height: int,
        camera: str | None,
        shadows: bool,
        objective_names: Sequence[str],
        episodes: int,
    ) -> None:
        import gymnasium

        kwargs: dict[str, Any] = {"render_mode": "rgb_array", "width": width, "height": height}
        if camera is not None:
            kwargs["camera_name"] = camera
        self.env = gymnasium.make(env_id, **kwargs)
        raw = self.env.unwrapped
        if not isinstance(raw, _MujocoScene):
            self.env.close()
            raise ValueError(
                f"env_id: expected a MuJoCo environment (model, dt, set_state), got {env_id!r} "
                f"({type(raw).__name__})"
            )
        self.raw = raw
        if not shadows:
            self.raw.model.light_castshadow[:] = 0
        self.width, self.height = width, height
        self.names = list(objective_names)
        self.episodes = episodes
        self.font = _font(_font_size(width))
        self.line = _line_height(width)
        self.caption = caption_height(width)
        try:
            self.env.reset(seed=0)
            self.raw.render()
        except Exception as exc:  # GL context creation: say what to do about it
            self.env.close()
            backend = os.environ.get("MUJOCO_GL", "unset")
            raise RenderError(
                f"render: could not render {env_id} off-screen (MUJOCO_GL={backend}): {exc}; "
                "set MUJOCO_GL=egl (GPU or Mesa EGL) or MUJOCO_GL=osmesa (software)"
            ) from exc

    @property
    def panel_size(self) -> tuple[int, int]:
        return self.width, self.height + self.caption

    def panel(self, entry: ArchiveEntry, snap: _Snapshot) -> np.ndarray:
        from PIL import Image, ImageDraw

        self.raw.set_state(snap.qpos, snap.qvel)
        picture = self.raw.render()
        assert isinstance(picture, np.ndarray)  # render_mode="rgb_array"
        image = Image.new("RGB", self.panel_size, _BACKGROUND)
        image.paste(Image.fromarray(picture), (0, self.caption))
        draw = ImageDraw.Draw(image)
        weights = ", ".join(f"{w:.2f}" for w in entry.preference)
        head = f"#{entry.id}  ω=({weights})  t={snap.t}"
        if self.episodes > 1:
            head += f"  ep {snap.episode + 1}/{self.episodes}"
        values = "  ".join(
            f"{name} {value:.1f}" for name, value in zip(self.names, snap.returns, strict=True)
        )
        draw.text((4, 3), head, font=self.font, fill=_CAPTION_TEXT)
        draw.text((4, 3 + self.line), values, font=self.font, fill=_CAPTION_TEXT)
        return np.asarray(image)

    def close(self) -> None:
        self.env.close()


def _font_size(width: int) -> int:
    return max(9, min(16, width // 24))


def _line_height(width: int) -> int:
    return int(_font_size(width) * 1.3)


def caption_height(width: int) -> int:
    """Height in pixels of the two-line caption strip of a panel ``width`` pixels wide.

    Examples
    --------
    >>> caption_height(256)
    32
    """
    return 2 * _line_height(width) + 6


def _font(size: int) -> Any:
    """DejaVu Sans from matplotlib's own files (no font lookup, no system fonts needed)."""
    from PIL import ImageFont

    try:
        import matplotlib

        path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
        return ImageFont.truetype(str(path), size)
    except (ImportError, OSError):
        return ImageFont.load_default()


# --- writing --------------------------------------------------------------------------------------


class _GifWriter:
    """Frames quantised on the first frame's palette as they come; one GIF at close."""

    def __init__(self, target: str | Path | IO[bytes], fps: float) -> None:
        self.target, self.duration = target, max(20, round(1000.0 / fps / 10) * 10)
        self.frames: list[Any] = []
        self.palette: Any = None

    def append(self, frame: np.ndarray) -> None:
        from PIL import Image

        image = Image.fromarray(frame)
        if self.palette is None:
            self.palette = image.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
            self.frames.append(self.palette)
        else:
            self.frames.append(image.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self) -> None:
        first, *rest = self.frames
        first.save(
            self.target,
            format="GIF",
            save_all=True,
            append_images=rest,
            duration=self.duration,
            loop=0,
        )


class _Mp4Writer:
    def __init__(self, target: Path, fps: float) -> None:
        import imageio.v2 as imageio

        self.writer = imageio.get_writer(
            str(target),
            format="FFMPEG",
            mode="I",
            fps=fps,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=16,
            quality=7,
            ffmpeg_log_level="error",
        )

    def append(self, frame: np.ndarray) -> None:
        self.writer.append_data(frame)

    def close(self) -> None:
        self.writer.close()


def _video_format(out: str | Path) -> str:
    suffix = Path(out).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"out: expected a .mp4 or .gif file, got {str(out)!r}")
    if suffix == ".mp4":
        try:
            import imageio.v2  # noqa: F401
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise RenderError(
                "out: writing .mp4 needs the video extra (pip install 'pgmm-algo[video]'); "
                "a .gif needs nothing more"
            ) from None
    return suffix[1:]


def _pad16(frame: np.ndarray) -> np.ndarray:
    h, w = frame.shape[:2]
    ph, pw = -h % 16, -w % 16
    if not (ph or pw):
        return frame
    return np.pad(frame, ((0, ph), (0, pw), (0, 0)), constant_values=_BACKGROUND[0])


def default_every(dt: float) -> int:
    """The smallest frame stride that keeps real-time playback at or below 25 fps."""
    return max(1, math.ceil(1.0 / (dt * MAX_FPS) - 1e-9))


# --- the video ------------------------------------------------------------------------------------


def render_policies(
    env_id: str,
    entries: Sequence[ArchiveEntry],
    out: str | Path | IO[bytes],
    *,
    objective_names: Sequence[str] | None = None,
    normalize_obs: bool = True,
    obs_clip: float | None = 10.0,
    episodes: int = 1,
    layout: str = "side-by-side",
    columns: int | None = None,
    width: int = 256,
    height: int = 192,
    every: int | None = None,
    max_steps: int | None = None,
    seed: int = 0,
    camera: str | None = "track",
    shadows: bool = False,
    video_format: str | None = None,
) -> RenderResult:
    """Record deterministic episodes of archived policies into a GIF or mp4 (see the module).

    Parameters
    ----------
    env_id : str
        The environment the policies were trained on.
    entries : sequence of ArchiveEntry
        The policies, each with its ``policy_state``.
    out : path or binary file
        ``.gif`` or ``.mp4`` path; a file object needs ``video_format="gif"``.
    objective_names : sequence of str, optional
        Names in the captions (default: the env's).
    normalize_obs, obs_clip
        The run's observation normalisation (``PPOConfig``), as the policies were trained.
    episodes : int
        Episodes per policy, one after another (env reset with ``seed + episode``).
    layout : {"side-by-side", "sequence"}
        All policies at once in a grid, or one after another.
    columns : int, optional
        Grid columns for side by side (default: up to 5 in one row).
    width, height : int
        Size of each picture (the caption strip comes on top of it).
    every : int, optional
        Frame stride in env steps (default: real time at no more than 25 fps).
    max_steps : int, optional
        Cut episodes to this many steps (default: the env's time limit).
    seed : int
        Reset seed of the first episode.
    camera : str or None
        Model camera to render from (default ``"track"``, which follows the robot); None for
        gymnasium's free camera.
    shadows : bool
        Draw shadows (slower with software OpenGL).
    video_format : {"gif", "mp4"}, optional
        Default: from the suffix of ``out``.
    """
    from pgmm.envs import env_dims

    if not entries:
        raise ValueError("entries: expected at least one archived policy, got none")
    if layout not in LAYOUTS:
        raise ValueError(f"layout: expected one of {list(LAYOUTS)}, got {layout!r}")
    for name, value in (("episodes", episodes), ("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
            raise ValueError(f"{name}: expected a positive integer, got {value!r}")
    for name, option in (("every", every), ("max_steps", max_steps), ("columns", columns)):
        if option is not None and (not isinstance(option, int | np.integer) or option <= 0):
            raise ValueError(f"{name}: expected a positive integer, got {option!r}")
    if video_format is None:
        if not isinstance(out, str | os.PathLike):
            raise ValueError("video_format: expected 'gif' or 'mp4' when out is a file object")
        video_format = _video_format(out)
    elif video_format not in ("gif", "mp4"):
        raise ValueError(f"video_format: expected 'gif' or 'mp4', got {video_format!r}")
    if video_format == "mp4" and not isinstance(out, str | os.PathLike):
        raise ValueError("out: expected a path for an mp4, got a file object")
    names = list(objective_names) if objective_names else list(env_dims(env_id).objective_names)

    painter = _Painter(
        env_id,
        width=int(width),
        height=int(height),
        camera=camera,
        shadows=shadows,
        objective_names=names,
        episodes=episodes,
    )
    actors: list[_Actor] = []
    try:
        dt = float(painter.raw.dt)
        every = default_every(dt) if every is None else int(every)
        fps = 1.0 / (every * dt)
        for entry in entries:
            actors.append(
                _Actor(
                    env_id,
                    entry,
                    normalize_obs=normalize_obs,
                    obs_clip=obs_clip,
                    episodes=int(episodes),
                    every=every,
                    max_steps=max_steps,
                    seed=seed,
                )
            )
        writer: _GifWriter | _Mp4Writer
        if video_format == "gif":
            writer = _GifWriter(out, fps)
        else:
            assert isinstance(out, str | os.PathLike)  # checked above: an mp4 needs a path
            writer = _Mp4Writer(Path(out), fps)
        count, size = 0, (0, 0)
        try:
            for frame in _frames(painter, actors, layout, columns):
                if video_format == "mp4":
                    frame = _pad16(frame)
                writer.append(frame)
                count, size = count + 1, (frame.shape[1], frame.shape[0])
        finally:
            if count:
                writer.close()
        clips = [actor.clip() for actor in actors]
    finally:
        for actor in actors:
            actor.close()
        painter.close()
    path = Path(out) if isinstance(out, str | os.PathLike) else None
    return RenderResult(path=path, frames=count, size=size, fps=fps, clips=clips)


def _frames(
    painter: _Painter, actors: Sequence[_Actor], layout: str, columns: int | None
) -> Iterator[np.ndarray]:
    if layout == "sequence":
        for actor in actors:
            for snap in actor.snapshots():
                yield painter.panel(actor.entry, snap)
        return
    cols = min(len(actors), columns or 5)
    rows = -(-len(actors) // cols)
    pw, ph = painter.panel_size
    gap = PANEL_GAP
    streams = [actor.snapshots() for actor in actors]
    last: list[np.ndarray | None] = [None] * len(actors)
    live = [True] * len(actors)
    while True:
        for i, stream in enumerate(streams):
            if not live[i]:
                continue
            shown = next(stream, None)
            if shown is None:
                live[i] = False
            else:
                last[i] = painter.panel(actors[i].entry, shown)
        if not any(live):
            return
        canvas = np.empty((rows * ph + (rows - 1) * gap, cols * pw + (cols - 1) * gap, 3), np.uint8)
        canvas[:] = _BACKGROUND
        for i, panel in enumerate(last):
            r, c = divmod(i, cols)
            if panel is not None:
                y, x = r * (ph + gap), c * (pw + gap)
                canvas[y : y + ph, x : x + pw] = panel
        yield canvas


def render_run(
    run: RunFolder,
    out: str | Path | IO[bytes],
    *,
    ids: Sequence[int] | None = None,
    weights: Sequence[Any] | None = None,
    count: int = 5,
    **options: Any,
) -> RenderResult:
    """:func:`render_policies` of a run folder's archived policies (:func:`choose_policies`).

    ``options`` are those of :func:`render_policies` but the network settings, which come from
    the run's configuration.
    """
    settings = Settings.from_dict(run.config())
    states = run.load_policies().get("archive", [])
    archive = ParetoArchive.from_json_dict(run.load_archive(), policy_states=states)
    picked = choose_policies(archive, ids=ids, weights=weights, count=count)
    return render_policies(
        settings.run.env_id,
        [archive.entries[i] for i in picked],
        out,
        normalize_obs=settings.ppo.normalize_obs,
        obs_clip=settings.ppo.obs_clip,
        **options,
    )


def gif_bytes(env_id: str, entry: ArchiveEntry, **options: Any) -> tuple[bytes, RenderResult]:
    """One policy's clip as GIF bytes (for embedding)."""
    buffer = io.BytesIO()
    result = render_policies(env_id, [entry], buffer, video_format="gif", **options)
    return buffer.getvalue(), result


def use_headless_gl() -> None:
    """Render off-screen with EGL unless the user chose a backend (``MUJOCO_GL``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
