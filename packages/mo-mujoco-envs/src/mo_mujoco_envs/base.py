"""What the seven environments share: a robot is a model plus a few pure, batched functions.

A robot (one subclass of :class:`MOMujocoEnv` per module) declares its MuJoCo model, frame
skip, objectives and bounds as class attributes, and its dynamics-dependent parts as static
functions over *batches*: every array argument has leading batch axes ``...``. The single env
calls them without a batch axis, on views of its ``MjData``;
:class:`mo_mujoco_envs.vector.MOMujocoVectorEnv` calls the very same functions with a batch
axis of length N, on N simulations at once, so the two agree by construction. The functions
pick state components as ``after.T[i]``: a numpy scalar in the single env, whose arithmetic
costs a fraction of an operation on a 1-element array, and an ``(N,)`` column in the batch.

The functions receive ``fields``, a mapping from the ``MjData`` field names listed in
``cls.fields`` to arrays of shape ``(..., *data.<field>.shape)``:

* ``observe(fields) -> (..., obs_dim)``: the observation.
* ``snapshot(fields) -> (..., k)``: a fresh array of what the objectives compare before and
  after a step; ``qpos`` by default.
* ``objectives(before, after, action, dt) -> (objectives, info)``: a tuple of the m objective
  values, each of the batch shape (the callers stack them into the ``(..., m)`` reward), and a
  dict ``info`` of values of the batch shape (or plain floats, for constant terms): the reward
  terms (``cls.reward_terms`` lists, per objective, the terms that add up to it, in that
  order) and state diagnostics.
* ``terminated(fields) -> (...) bool``.

Robots with keyword options (Humanoid's ``contact_forces``) apply them in
``bind_fields(fields, **options)``, which both envs call on their bound arrays, so that the
single env and the vector env take the same options.

Each robot also overrides :meth:`MOMujocoEnv._outcome`, the single env's step outcome, with a
version on Python floats, and :meth:`MOMujocoEnv._reference`, the part of a snapshot that
version compares the next step against (the x position, say). Between two physics steps a
numpy call costs 0.3 to 1 µs (the interpreter and numpy run with caches that the simulation
has just cooled), as much as the cheaper robots' whole Python step may take, so these versions
make as few as they can. ``tests/envs/test_objectives.py`` proves each of them bit-identical
to the batched functions.
"""

from __future__ import annotations

import math
from abc import ABCMeta, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np
from gymnasium.spaces import Box
from gymnasium.utils import EzPickle
from numpy.typing import ArrayLike

from mo_mujoco_envs.models import compile_model

__all__ = ["MOMujocoEnv", "check_bool", "check_noise_scale", "initial_state"]

Fields = Mapping[str, np.ndarray]
RewardTerms = dict[str, tuple[str, ...]]  # objective -> the info terms adding up to it, in order
RewardBounds = dict[str, tuple[float, float]]  # objective -> (low, high)

DEFAULT_SIZE = 480


def initial_state(
    init_qpos: np.ndarray, init_qvel: np.ndarray, scale: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The start state: the model's rest state plus uniform noise in ``[-scale, scale]``.

    Draws ``nq`` then ``nv`` numbers from ``rng``, as PGMORL's Humanoid does; draws nothing when
    ``scale`` is 0, so that noiseless envs leave their generator untouched.
    """
    if scale == 0.0:
        return init_qpos.copy(), init_qvel.copy()
    qpos = init_qpos + rng.uniform(-scale, scale, size=init_qpos.size)
    qvel = init_qvel + rng.uniform(-scale, scale, size=init_qvel.size)
    return qpos, qvel


def check_noise_scale(reset_noise_scale: float) -> float:
    scale = float(reset_noise_scale)
    if not (math.isfinite(scale) and scale >= 0.0):
        raise ValueError(
            f"reset_noise_scale: expected a finite number >= 0, got {reset_noise_scale!r}"
        )
    return scale


def check_bool(value: object, name: str) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name}: expected a bool, got {value!r}")
    return bool(value)


class MOMujocoEnv(gymnasium.Env, EzPickle, metaclass=ABCMeta):
    """Base class of the PGMORL environments; see the module docstring for the robot protocol.

    Parameters
    ----------
    render_mode : {None, "human", "rgb_array", "depth_array", "rgbd_tuple"}
        As in gymnasium's MuJoCo environments. Off-screen modes work headless with
        ``MUJOCO_GL=egl`` (GPU or Mesa EGL) or ``MUJOCO_GL=osmesa`` (software).
    width, height : int
        Size of rendered frames.
    camera_id, camera_name : int or str, optional
        Camera to render from; by default the model's ``track`` camera, which follows the
        robot (gymnasium 1.4's free camera ignores ``trackbodyid`` and loses a robot that
        moves away), or a free camera if the model has none.
    reset_noise_scale : float, optional
        Half-width of the uniform noise added to every ``qpos`` and ``qvel`` entry at reset.
        Defaults to the robot's ``default_reset_noise_scale`` (0 but for Humanoid: 0.01).

    **options
        The robot's own keyword options, if any (Humanoid: ``contact_forces``).

    Attributes
    ----------
    clip_actions : bool
        Class attribute: whether ``step`` clips the action to the action box before it reaches
        the simulation and the objectives (True but for Humanoid, whose energy objective
        penalises the action as given, as in PGMORL). Training code reads it to let the
        environment decide: an agent need not clip when the environment does, and must not
        when the environment penalises the unclipped action. The vector env has the same
        attribute.

    Notes
    -----
    ``step`` clips the action to the action box (if ``clip_actions``) and raises
    ``ValueError`` for an action of the wrong shape or containing NaN (or, unclipped,
    infinity), before it reaches the simulation. float64 and float32 actions (the action
    space's dtype) take the same fast path. The time limit comes from the registry's
    ``max_episode_steps`` (``gymnasium.make``), as for gymnasium's envs.
    """

    # --- the robot, declared by each subclass ---------------------------------------------
    model_spec: ClassVar[Callable[[], mujoco.MjSpec]]
    frame_skip: ClassVar[int]
    reward_terms: ClassVar[RewardTerms]
    reward_bounds: ClassVar[RewardBounds]
    clip_actions: ClassVar[bool] = True
    fields: ClassVar[tuple[str, ...]] = ("qpos", "qvel")
    # mj_forward after stepping makes derived fields (xipos, cinert, ...) describe the new state.
    forward_after_step: ClassVar[bool] = False
    default_reset_noise_scale: ClassVar[float] = 0.0
    default_max_episode_steps: ClassVar[int] = 500
    default_camera_config: ClassVar[dict[str, Any]] = {}

    # Every robot defines these two (see the module docstring), as static methods; a robot
    # class missing one cannot be instantiated (ABCMeta).
    @staticmethod
    @abstractmethod
    def observe(fields: Fields) -> np.ndarray:
        """The observation of each env from its fields."""

    @staticmethod
    @abstractmethod
    def objectives(
        before: np.ndarray, after: np.ndarray, action: np.ndarray, dt: float
    ) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
        """The objective vectors and the named reward terms of one step."""

    @staticmethod
    def snapshot(fields: Fields) -> np.ndarray:
        return fields["qpos"].copy()

    @staticmethod
    def terminated(fields: Fields) -> np.ndarray:
        return np.zeros(fields["qpos"].shape[:-1], dtype=bool)

    @classmethod
    def bind_fields(cls, fields: dict[str, np.ndarray], **options: Any) -> dict[str, np.ndarray]:
        """The arrays the robot's functions read: ``fields`` as bound to the simulation(s),
        changed by the robot's keyword ``options``; a robot without options takes none."""
        if options:
            name = next(iter(options))
            raise TypeError(f"{cls.__name__} got an unexpected keyword argument {name!r}")
        return fields

    # ----------------------------------------------------------------------------------------
    # Not a ClassVar: gymnasium.Env declares it an instance attribute, and __init__ sets it.
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"]
    }

    @classmethod
    def build_model(cls) -> mujoco.MjModel:
        """A fresh compiled model of this robot."""
        return compile_model(cls.model_spec())

    @classmethod
    def reward_names(cls) -> tuple[str, ...]:
        return tuple(cls.reward_terms)

    @classmethod
    def make_reward_space(cls) -> Box:
        low, high = zip(*(cls.reward_bounds[name] for name in cls.reward_terms), strict=True)
        return Box(np.array(low), np.array(high), dtype=np.float64)

    def __init__(
        self,
        *,
        render_mode: str | None = None,
        width: int = DEFAULT_SIZE,
        height: int = DEFAULT_SIZE,
        camera_id: int | None = None,
        camera_name: str | None = None,
        reset_noise_scale: float | None = None,
        **options: Any,
    ) -> None:
        EzPickle.__init__(
            self,
            render_mode=render_mode,
            width=width,
            height=height,
            camera_id=camera_id,
            camera_name=camera_name,
            reset_noise_scale=reset_noise_scale,
            **options,
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: expected one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        if reset_noise_scale is None:
            reset_noise_scale = self.default_reset_noise_scale
        self.reset_noise_scale = check_noise_scale(reset_noise_scale)

        self.model = self.build_model()
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, height)
        self.data = mujoco.MjData(self.model)
        self.init_qpos = self.data.qpos.copy()
        self.init_qvel = self.data.qvel.copy()
        self.dt = float(self.model.opt.timestep * self.frame_skip)
        self.metadata = {**type(self).metadata, "render_fps": int(np.round(1.0 / self.dt))}

        # Views of MjData's arrays, valid for the life of self.data: each access to an MjData
        # attribute builds a new view, which costs as much as a small copy.
        self._fields = self.bind_fields(
            {name: getattr(self.data, name) for name in self.fields}, **options
        )
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        mujoco.mj_forward(self.model, self.data)
        self._before = self._reference(self.snapshot(self._fields))

        obs_dim = self.observe(self._fields).shape[-1]
        self.observation_space = Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float64)
        low, high = self.model.actuator_ctrlrange.T
        self.action_space = Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._action_low, self._action_high = low.copy(), high.copy()
        self._action_shape = low.shape
        self._action = np.empty_like(low)  # the float64 action, checked before it reaches ctrl
        self.reward_space = self.make_reward_space()
        self.reward_dim = self.reward_space.shape[0]

        self.render_mode = render_mode
        if camera_id is None and camera_name is None and _has_camera(self.model, "track"):
            camera_name = "track"
        # Imported here: the renderer's import (glfw, OpenGL) costs more than the whole physics
        # stack, and the batched vector env and `pgmm envs` never render.
        from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

        self.mujoco_renderer = MujocoRenderer(
            self.model,
            self.data,
            self.default_camera_config,
            width,
            height,
            camera_id=camera_id,
            camera_name=camera_name,
        )

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        qpos, qvel = initial_state(
            self.init_qpos, self.init_qvel, self.reset_noise_scale, self.np_random
        )
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)
        self._before = self._reference(self.snapshot(self._fields))
        if self.render_mode == "human":
            self.render()
        return self.observe(self._fields), {}

    def set_state(self, qpos: ArrayLike, qvel: ArrayLike) -> None:
        """Set the joint positions and velocities, as gymnasium's ``MujocoEnv.set_state``.

        The next step's objectives compare against this state.
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        qvel = np.asarray(qvel, dtype=np.float64)
        for name, value, size in (("qpos", qpos, self.model.nq), ("qvel", qvel, self.model.nv)):
            if value.shape != (size,):
                raise ValueError(f"{name}: expected shape {(size,)}, got {value.shape}")
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)
        self._before = self._reference(self.snapshot(self._fields))

    def step(self, action: Any) -> tuple[np.ndarray, np.ndarray, bool, bool, dict[str, Any]]:
        # float64 and float32 arrays go straight into the clip below, which converts float32
        # exactly as np.asarray would; anything else is converted first.
        if type(action) is not np.ndarray or action.dtype.char not in "df":
            action = np.asarray(action, dtype=np.float64)
        if action.shape != self._action_shape:
            raise ValueError(f"action: expected shape {self._action_shape}, got {action.shape}")
        checked = self._action
        if self.clip_actions:
            action.clip(self._action_low, self._action_high, out=checked)  # np.clip's ufunc
            # The squared norm is an objective term of every robot, and of bounded numbers
            # only NaN makes it NaN: one reduction checks the action and prices it.
            sq = float(checked.dot(checked))
            if math.isnan(sq):
                raise ValueError(f"action: expected no NaN, got {action}")
        else:
            np.copyto(checked, action)
            sq = float(checked.dot(checked))
            # A finite sum of squares proves every entry finite; an infinite one may be an
            # overflow of finite entries, so only then look at each entry.
            if not math.isfinite(sq) and not np.isfinite(checked).all():
                raise ValueError(f"action: expected finite values, got {action}")
        ctrl = self._ctrl
        ctrl[:] = checked
        mujoco.mj_step(self.model, self.data, self.frame_skip)  # nstep; by keyword is slower
        if self.forward_after_step:
            mujoco.mj_forward(self.model, self.data)
        obs, reward, terminated, info = self._outcome(ctrl, sq)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    def _reference(self, snapshot: np.ndarray) -> Any:
        """What ``_outcome`` compares the next step against, from a ``snapshot``: the snapshot
        itself here; a robot's scalar ``_outcome`` keeps only what it reads."""
        return snapshot

    def _outcome(
        self, ctrl: np.ndarray, sq: float
    ) -> tuple[np.ndarray, np.ndarray, bool, dict[str, Any]]:
        """Observation, reward, termination and info of the step just simulated with controls
        ``ctrl`` (of squared norm ``sq``); stores the next step's reference in ``_before``.

        This calls the robot's batched functions without a batch axis. Every robot overrides
        it (and ``_reference``) with a scalar version (see the module docstring); this one is
        their reference.
        """
        fields = self._fields
        after = self.snapshot(fields)
        objectives, info = self.objectives(self._before, after, ctrl, self.dt)
        self._before = after
        return self.observe(fields), np.array(objectives), bool(self.terminated(fields)), info

    def render(self) -> Any:
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() was called without a render_mode; pass render_mode='rgb_array' "
                "(or another mode) to gymnasium.make"
            )
            return None
        return self.mujoco_renderer.render(self.render_mode)

    def close(self) -> None:
        self.mujoco_renderer.close()


def _has_camera(model: mujoco.MjModel, name: str) -> bool:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name) >= 0
