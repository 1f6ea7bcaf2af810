"""K independent Gaussian actor-critics with stacked parameters.

Every algorithm in this package trains several policies side by side (one per preference, or
the meta-policy and its adapted copies). Running them one small network at a time costs far more
in per-call overhead than in arithmetic, so :class:`StackedPolicy` keeps the parameters of all
K policies in one ``[K, P]`` tensor and evaluates them with batched matrix products: one call
per layer whatever K is. The policies never interact: policy k's outputs depend only on row k
of the parameters, and so do its gradients.

Three ways through the same networks, all reading the same parameter memory: torch with
autograd (:meth:`StackedPolicy.evaluate_actions`, the flexible path), numpy
for acting (:meth:`StackedPolicy.act`: one env step's few observations cost far less per call
in numpy than in torch), and a numpy forward/backward pair for the PPO update
(:meth:`StackedPolicy.train_forward`, :meth:`StackedPolicy.train_backward`). The tests hold
them to each other.

Each policy is the PGMORL / CleanRL MuJoCo actor-critic: separate actor and critic MLPs (tanh),
orthogonal initialisation (gain √2 on hidden layers, 0.01 on the action mean, 1 on the value
head), a state-independent log-std, and a critic with one output per objective (the vectorised
value function of Section IV.B). Each policy owns its running observation normaliser and the
moments of its per-objective return scaler, as buffers, so copying a policy copies them too.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import nn

from pgmm.normalization import NORM_EPS, merge_moments_

if TYPE_CHECKING:
    from pgmm.config import PPOConfig

__all__ = ["StackedPolicy"]

_INITIAL_COUNT = 1e-4  # pseudo-count of the initial moments (mean 0, var 1), as baselines
LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_BUFFERS = ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count")


def _layer_shapes(name: str, sizes: Sequence[int]) -> list[tuple[str, tuple[int, ...], float]]:
    # (parameter name, per-policy shape, orthogonal gain; 0 means "zeros")
    shapes: list[tuple[str, tuple[int, ...], float]] = []
    last = len(sizes) - 2
    for i, (n_in, n_out) in enumerate(itertools.pairwise(sizes)):
        gain = math.sqrt(2.0) if i < last else {"actor": 0.01, "critic": 1.0}[name]
        shapes.append((f"{name}_w{i}", (n_in, n_out), gain))
        shapes.append((f"{name}_b{i}", (1, n_out), 0.0))
    return shapes


class StackedPolicy(nn.Module):
    """K independent Gaussian actor-critics evaluated together.

    Parameters
    ----------
    num_policies : int
        K, the number of independent policies in the stack.
    obs_dim, act_dim, reward_dim : int
        Sizes of an observation, an action and a reward vector (m objectives).
    hidden_sizes : sequence of int, default (64, 64)
        Hidden widths of both the actor and the critic MLP.
    init_log_std : float, default 0.0
        Initial value of the state-independent log-std of every action dimension.
    normalize_obs : bool, default True
        Normalise observations with the running mean and variance held in the buffers
        ``obs_mean``/``obs_var``. If False, observations go to the networks unchanged.
    obs_clip : float or None, default 10.0
        Clip normalised observations to ±this (ignored when ``normalize_obs`` is False).
    generator : torch.Generator, optional
        Source of randomness for the orthogonal initialisation.

    Notes
    -----
    All inputs are batched by policy: observations are ``[K, B, obs_dim]`` raw (unnormalised)
    observations, row k going to policy k. Parameters are float32. The module's parameters
    are views into one ``[K, P]`` tensor, :attr:`flat_parameters`; they must be changed in
    place (``load_state_dict``, :meth:`load_policy_state`, an optimiser step on
    :attr:`flat_parameters`), never replaced, so do not call ``.to(dtype)`` on a stack.

    Examples
    --------
    >>> import numpy as np, torch
    >>> policy = StackedPolicy(2, 3, 2, 2, generator=torch.Generator().manual_seed(0))
    >>> actions, log_prob, values = policy.act(np.zeros((2, 5, 3)))
    >>> actions.shape, log_prob.shape, values.shape
    ((2, 5, 2), (2, 5), (2, 5, 2))
    >>> policy.select([1, 1, 0]).num_policies
    3
    """

    # Registered in __init__; declared here because nn.Module.__getattr__ types every
    # registered attribute as Tensor | Module.
    log_std: nn.Parameter
    obs_mean: torch.Tensor
    obs_var: torch.Tensor
    obs_count: torch.Tensor
    ret_mean: torch.Tensor
    ret_var: torch.Tensor
    ret_count: torch.Tensor

    def __init__(
        self,
        num_policies: int,
        obs_dim: int,
        act_dim: int,
        reward_dim: int,
        *,
        hidden_sizes: Sequence[int] = (64, 64),
        init_log_std: float = 0.0,
        normalize_obs: bool = True,
        obs_clip: float | None = 10.0,
        generator: torch.Generator | None = None,
        _initialise: bool = True,
    ) -> None:
        super().__init__()
        for name, value in (
            ("num_policies", num_policies),
            ("obs_dim", obs_dim),
            ("act_dim", act_dim),
            ("reward_dim", reward_dim),
        ):
            if not isinstance(value, int | np.integer) or value <= 0:
                raise ValueError(f"{name}: expected a positive integer, got {value!r}")
        hidden_sizes = tuple(int(h) for h in hidden_sizes)
        if not hidden_sizes or min(hidden_sizes) <= 0:
            raise ValueError(
                f"hidden_sizes: expected one or more positive widths, got {hidden_sizes}"
            )
        if obs_clip is not None and not obs_clip > 0:
            raise ValueError(f"obs_clip: expected a positive value or None, got {obs_clip!r}")
        self._k = int(num_policies)
        self._obs_dim, self._act_dim, self._reward_dim = int(obs_dim), int(act_dim), int(reward_dim)
        self._hidden_sizes = hidden_sizes
        self.normalize_obs = bool(normalize_obs)
        self.obs_clip = None if obs_clip is None else float(obs_clip)

        shapes = _layer_shapes("actor", (obs_dim, *hidden_sizes, act_dim))
        shapes.append(("log_std", (act_dim,), float("nan")))
        shapes += _layer_shapes("critic", (obs_dim, *hidden_sizes, reward_dim))
        self._param_names = [name for name, _, _ in shapes]
        self._param_shapes = [shape for _, shape, _ in shapes]
        total = sum(math.prod(shape) for shape in self._param_shapes)
        # All parameters live in one [K, P] tensor (and their gradients in another): the
        # module's parameters are views of it, one Adam parameter per policy is a row of it.
        self._flat = torch.zeros(self._k, total)
        self._flat_grad = torch.zeros(self._k, total)
        self._rows = [self._flat[k] for k in range(self._k)]
        self._attach_gradients()
        for (name, shape, gain), view in zip(shapes, self._views(self._flat).values(), strict=True):
            self.register_parameter(name, nn.Parameter(view))
            if not _initialise:  # from_states overwrites every parameter right away
                continue
            with torch.no_grad():
                if name == "log_std":
                    view.fill_(init_log_std)
                elif gain > 0:
                    for k in range(self._k):
                        # Initialise the [out, in] matrix as nn.Linear would, stored transposed.
                        weight = torch.empty(shape[1], shape[0])
                        nn.init.orthogonal_(weight, gain=gain, generator=generator)
                        view[k].copy_(weight.T)
        self._actor_layers = self._layers("actor")
        self._critic_layers = self._layers("critic")
        # numpy views of the same memory, for act() and the training engine
        self._np_actor = [(w.detach().numpy(), b.detach().numpy()) for w, b in self._actor_layers]
        self._np_critic = [(w.detach().numpy(), b.detach().numpy()) for w, b in self._critic_layers]
        self._np_log_std = self.log_std.detach().numpy()
        grads = {name: view.numpy() for name, view in self._views(self._flat_grad).items()}
        n_layers = len(self._actor_layers)
        self._np_actor_grads = [
            (grads[f"actor_w{i}"], grads[f"actor_b{i}"]) for i in range(n_layers)
        ]
        self._np_critic_grads = [
            (grads[f"critic_w{i}"], grads[f"critic_b{i}"]) for i in range(n_layers)
        ]
        self._np_log_std_grad = grads["log_std"]
        # The actor's and the critic's hidden layers have the same shapes and sit the same
        # distance apart in every row of the flat parameters, so each pair is one strided
        # [K, 2, ...] view: one matmul, one bias add and one tanh per hidden layer serve both
        # networks, the same per-slice BLAS calls and elementwise operations as two passes.
        self._np_pairs = [
            (_pair_view(wa, wc), _pair_view(ba, bc))
            for (wa, ba), (wc, bc) in zip(self._np_actor[:-1], self._np_critic[:-1], strict=True)
        ]
        self._np_pair_grads = [
            (_pair_view(wa, wc), _pair_view(ba, bc))
            for (wa, ba), (wc, bc) in zip(
                self._np_actor_grads[:-1], self._np_critic_grads[:-1], strict=True
            )
        ]
        self._workspaces: dict[tuple[int, bool], _Workspace] = {}

        k, f64 = self._k, torch.float64
        self.register_buffer("obs_mean", torch.zeros(k, obs_dim, dtype=f64))
        self.register_buffer("obs_var", torch.ones(k, obs_dim, dtype=f64))
        self.register_buffer("obs_count", torch.full((k,), _INITIAL_COUNT, dtype=f64))
        self.register_buffer("ret_mean", torch.zeros(k, reward_dim, dtype=f64))
        self.register_buffer("ret_var", torch.ones(k, reward_dim, dtype=f64))
        self.register_buffer("ret_count", torch.full((k,), _INITIAL_COUNT, dtype=f64))

    @classmethod
    def from_config(
        cls,
        num_policies: int,
        obs_dim: int,
        act_dim: int,
        reward_dim: int,
        config: PPOConfig,
        *,
        generator: torch.Generator | None = None,
    ) -> StackedPolicy:
        """A fresh stack with the network settings of a :class:`~pgmm.config.PPOConfig`."""
        return cls(
            num_policies,
            obs_dim,
            act_dim,
            reward_dim,
            hidden_sizes=config.hidden_sizes,
            init_log_std=config.init_log_std,
            normalize_obs=config.normalize_obs,
            obs_clip=config.obs_clip,
            generator=generator,
        )

    def _views(self, flat: torch.Tensor) -> dict[str, torch.Tensor]:
        # per-parameter views of a [K, P] tensor laid out like the parameters
        views, offset = {}, 0
        for name, shape in zip(self._param_names, self._param_shapes, strict=True):
            size = math.prod(shape)
            views[name] = flat[:, offset : offset + size].view(self._k, *shape)
            offset += size
        return views

    def _layers(self, name: str) -> list[tuple[torch.Tensor, torch.Tensor]]:
        n = len(self._hidden_sizes) + 1
        return [(getattr(self, f"{name}_w{i}"), getattr(self, f"{name}_b{i}")) for i in range(n)]

    # ----------------------------------------------------------------------------- properties
    @property
    def num_policies(self) -> int:
        """K, the number of policies in the stack."""
        return self._k

    @property
    def obs_dim(self) -> int:
        """Size of one observation."""
        return self._obs_dim

    @property
    def act_dim(self) -> int:
        """Size of one action."""
        return self._act_dim

    @property
    def reward_dim(self) -> int:
        """Number of objectives m (outputs of each critic)."""
        return self._reward_dim

    @property
    def hidden_sizes(self) -> tuple[int, ...]:
        """Hidden widths of the actor and critic MLPs."""
        return self._hidden_sizes

    @property
    def flat_parameters(self) -> torch.Tensor:
        """All parameters as one ``[K, P]`` tensor; row k is policy k (a live view, not a copy)."""
        return self._flat

    @property
    def flat_gradients(self) -> torch.Tensor:
        """The ``[K, P]`` gradient buffer that :meth:`train_backward` fills (a live view); the
        module's parameters, in ``parameters()`` order, are laid out in its columns."""
        return self._flat_grad

    @property
    def policy_parameters(self) -> list[torch.Tensor]:
        """K tensors ``[P]``, the rows of :attr:`flat_parameters`, each with the matching row
        of :attr:`flat_gradients` as ``.grad``: the parameters to give an optimiser, which then
        keeps its state (e.g. Adam's step count) per policy."""
        return self._rows

    def _attach_gradients(self) -> None:
        for row, grad in zip(self._rows, self._flat_grad, strict=True):
            row.grad = grad

    # ------------------------------------------------------------------------------- networks
    def normalize_observations(self, obs: torch.Tensor | np.ndarray) -> torch.Tensor:
        """Normalise and clip raw observations ``[K, B, obs_dim]`` with each policy's moments.

        Returns a float32 tensor; the moments are not updated.
        """
        obs = self._check_obs(obs)
        if not self.normalize_obs:
            return obs.to(torch.float32)
        x = (obs - self.obs_mean[:, None]) / torch.sqrt(self.obs_var + NORM_EPS)[:, None]
        if self.obs_clip is not None:
            x = x.clamp_(-self.obs_clip, self.obs_clip)
        return x.to(torch.float32)

    def act(
        self,
        obs: np.ndarray,
        *,
        deterministic: bool = False,
        rng: np.random.Generator | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample actions for raw observations ``[K, B, obs_dim]``; numpy in, numpy out.

        The acting path of rollouts and evaluation. It computes exactly the networks of
        :meth:`evaluate_actions`, but in numpy on views of the same parameters, because for the
        few observations of one env step numpy's per-call cost is a fraction of torch's.

        Parameters
        ----------
        obs : ndarray [K, B, obs_dim]
            Raw observations; row k goes to policy k.
        deterministic : bool, default False
            Return the Gaussian's mean instead of a sample.
        rng : numpy.random.Generator, optional
            Source of the Gaussian noise (a fresh unseeded one if omitted).

        Returns
        -------
        actions : ndarray [K, B, act_dim] float32
            Unclipped samples (the mean if ``deterministic``).
        log_prob : ndarray [K, B] float32
            Log-density of ``actions`` under each policy.
        values : ndarray [K, B, m] float32
            Vector value estimates, in the units of the scaled rewards.
        """
        x = self._normalize_numpy(obs)
        mean, values = (a.copy() for a in self.forward_numpy(x))
        log_std = self._np_log_std
        log_norm = (log_std.sum(-1) + np.float32(self._act_dim * LOG_SQRT_2PI))[:, None]
        if deterministic:
            return mean, np.repeat(-log_norm, mean.shape[1], axis=1), values
        if rng is None:
            rng = np.random.default_rng()
        noise = rng.standard_normal(mean.shape, dtype=np.float32)
        actions = mean + noise * np.exp(log_std)[:, None]
        log_prob = np.float32(-0.5) * np.square(noise).sum(-1) - log_norm
        return actions, log_prob, values

    def forward_numpy(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Action means ``[K, B, act_dim]`` and values ``[K, B, m]`` (float32) of normalised
        observations ``x [K, B, obs_dim]`` float32: the networks of :meth:`act` without the
        sampling, for the rollout and evaluation loops.

        The results live in buffers this stack reuses at its next call with the same B: copy
        them to keep them.
        """
        ws = self._workspace(x.shape[1], training=False)
        _forward_pairs(x, self._np_pairs, self._np_actor[-1], self._np_critic[-1], ws)
        return ws.mean, ws.values

    def _workspace(self, batch: int, *, training: bool) -> _Workspace:
        key = (int(batch), training)
        ws = self._workspaces.get(key)
        if ws is None:
            ws = self._workspaces[key] = _Workspace(
                self._k, int(batch), self._hidden_sizes, self._act_dim, self._reward_dim, training
            )
        return ws

    def values(self, obs: np.ndarray) -> np.ndarray:
        """The critic part of :meth:`act`: values ``[K, B, m]`` float32 for raw observations."""
        return self.critic_numpy(self._normalize_numpy(obs))

    def critic_numpy(self, x: np.ndarray) -> np.ndarray:
        """Values ``[K, B, m]`` float32 of normalised observations ``x [K, B, obs_dim]``."""
        return _mlp_numpy(x, self._np_critic)[0]

    def _normalize_numpy(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim != 3 or obs.shape[0] != self._k or obs.shape[2] != self._obs_dim:
            raise ValueError(
                f"obs: expected shape [K={self._k}, B, obs_dim={self._obs_dim}], "
                f"got {list(obs.shape)}"
            )
        if not self.normalize_obs:
            return obs.astype(np.float32)
        mean, var = self.obs_mean.numpy(), self.obs_var.numpy()
        x = (obs - mean[:, None]) / np.sqrt(var + NORM_EPS)[:, None]
        if self.obs_clip is not None:
            np.clip(x, -self.obs_clip, self.obs_clip, out=x)
        return x.astype(np.float32)

    def evaluate_actions(
        self, obs: torch.Tensor | np.ndarray, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Log-probabilities ``[K, B]``, entropies ``[K, B]`` and values ``[K, B, m]``.

        Differentiable with respect to the parameters; ``obs`` are raw observations.
        """
        x = self.normalize_observations(obs)
        mean = _mlp(x, self._actor_layers)
        log_std = self.log_std
        z = (actions - mean) * torch.exp(-log_std)[:, None]
        log_std_sum = log_std.sum(-1)
        log_prob = -0.5 * z.square().sum(-1) - (log_std_sum + self._act_dim * LOG_SQRT_2PI)[:, None]
        entropy = log_std_sum + self._act_dim * (0.5 + LOG_SQRT_2PI)
        return log_prob, entropy[:, None].expand(log_prob.shape), _mlp(x, self._critic_layers)

    def train_forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[Any, ...]]:
        """Action means ``[K, B, act_dim]`` and values ``[K, B, m]`` of normalised observations,
        plus what :meth:`train_backward` needs (numpy, float32). The outputs live in buffers
        reused by the next call with the same B.

        The training engine of :func:`pgmm.ppo.ppo_update`: a forward and a hand-written
        backward pass in numpy cost a fraction of autograd's per-operation overhead for these
        small networks. :meth:`evaluate_actions` is the same function with autograd.
        """
        ws = self._workspace(x.shape[1], training=True)
        _forward_pairs(x, self._np_pairs, self._np_actor[-1], self._np_critic[-1], ws)
        return ws.mean, ws.values, (x, ws)

    def train_backward(
        self,
        cache: tuple[Any, ...],
        grad_mean: np.ndarray,
        grad_log_std: np.ndarray,
        grad_values: np.ndarray,
    ) -> torch.Tensor:
        """Backpropagate loss gradients w.r.t. the outputs of :meth:`train_forward` (and the
        log-std ``[K, act_dim]``) into :attr:`flat_gradients`, which is returned."""
        if self._rows[0].grad is None:  # an optimiser's zero_grad() detached the buffer
            self._attach_gradients()
        x, ws = cache
        _backward_pairs(
            x,
            ws,
            self._np_pairs,
            (self._np_actor[-1][0], self._np_critic[-1][0]),
            grad_mean,
            grad_values,
            self._np_pair_grads,
            (self._np_actor_grads[-1], self._np_critic_grads[-1]),
        )
        np.copyto(self._np_log_std_grad, grad_log_std)
        return self._flat_grad

    def _check_obs(self, obs: torch.Tensor | np.ndarray) -> torch.Tensor:
        obs = torch.as_tensor(obs)
        if obs.ndim != 3 or obs.shape[0] != self._k or obs.shape[2] != self._obs_dim:
            raise ValueError(
                f"obs: expected shape [K={self._k}, B, obs_dim={self._obs_dim}], "
                f"got {list(obs.shape)}"
            )
        return obs

    # ----------------------------------------------------------------------------- normaliser
    def update_obs_normalizer(self, obs: torch.Tensor | np.ndarray) -> None:
        """Merge a batch of raw observations ``[K, B, obs_dim]`` into each policy's moments."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 3 or obs.shape[0] != self._k or obs.shape[2] != self._obs_dim:
            raise ValueError(
                f"obs: expected shape [K={self._k}, B, obs_dim={self._obs_dim}], "
                f"got {list(obs.shape)}"
            )
        merge_moments_(self.obs_mean.numpy(), self.obs_var.numpy(), self.obs_count.numpy(), obs)

    # --------------------------------------------------------------------------------- copies
    def policy_state(self, k: int) -> dict[str, torch.Tensor]:
        """A detached copy of policy ``k``: its parameters and normaliser buffers.

        The result holds only tensors, so it round-trips through :func:`torch.save` and
        ``torch.load(weights_only=True)``.
        """
        k = self._check_index(k)
        state = {name: getattr(self, name)[k].detach().clone() for name in self._param_names}
        state.update({name: getattr(self, name)[k].clone() for name in _BUFFERS})
        return state

    def load_policy_state(self, k: int, state: Mapping[str, torch.Tensor]) -> None:
        """Overwrite policy ``k`` (parameters and buffers) with a :meth:`policy_state`."""
        k = self._check_index(k)
        expected = set(self._param_names) | set(_BUFFERS)
        if set(state) != expected:
            missing, extra = sorted(expected - set(state)), sorted(set(state) - expected)
            raise ValueError(
                f"state: expected the keys of this stack, got {missing} missing and {extra} extra"
            )
        with torch.no_grad():
            for name in (*self._param_names, *_BUFFERS):
                target = getattr(self, name)[k]
                value = torch.as_tensor(state[name])
                if value.shape != target.shape:
                    raise ValueError(
                        f"state[{name!r}]: expected shape {list(target.shape)}, "
                        f"got {list(value.shape)}"
                    )
                target.copy_(value)

    @classmethod
    def from_states(
        cls,
        states: Sequence[Mapping[str, torch.Tensor]],
        *,
        normalize_obs: bool = True,
        obs_clip: float | None = 10.0,
    ) -> StackedPolicy:
        """A stack of ``len(states)`` policies from :meth:`policy_state` dictionaries.

        Sizes are read from the first state; every state must have the same shapes.
        """
        if len(states) == 0:
            raise ValueError("states: expected at least one policy state, got none")
        first = states[0]
        if "actor_w0" not in first or "log_std" not in first:
            raise ValueError("states: expected policy_state() dictionaries")
        n_layers = sum(1 for name in first if name.startswith("actor_w"))
        hidden = tuple(int(first[f"actor_w{i}"].shape[1]) for i in range(n_layers - 1))
        policy = cls(
            len(states),
            int(first["actor_w0"].shape[0]),
            int(first["log_std"].shape[0]),
            int(first[f"critic_w{n_layers - 1}"].shape[1]),
            hidden_sizes=hidden,
            normalize_obs=normalize_obs,
            obs_clip=obs_clip,
            _initialise=False,
        )
        for k, state in enumerate(states):
            policy.load_policy_state(k, state)
        return policy

    @classmethod
    def concatenate(cls, stacks: Sequence[StackedPolicy]) -> StackedPolicy:
        """One stack of copies of all the policies of ``stacks``, in order (parameters and
        normaliser buffers); the stacks must have the same sizes and settings."""
        if len(stacks) == 0:
            raise ValueError("stacks: expected at least one stack, got none")
        first = stacks[0]
        settings = (first.obs_dim, first.act_dim, first.reward_dim, first.hidden_sizes)
        for stack in stacks[1:]:
            other = (stack.obs_dim, stack.act_dim, stack.reward_dim, stack.hidden_sizes)
            flags = (stack.normalize_obs, stack.obs_clip)
            if other != settings or flags != (first.normalize_obs, first.obs_clip):
                raise ValueError(
                    "stacks: expected stacks of the same sizes and settings "
                    f"(obs, act, reward, hidden) = {settings}, got {other}"
                )
        policy = cls(
            sum(stack.num_policies for stack in stacks),
            first.obs_dim,
            first.act_dim,
            first.reward_dim,
            hidden_sizes=first.hidden_sizes,
            normalize_obs=first.normalize_obs,
            obs_clip=first.obs_clip,
            _initialise=False,
        )
        with torch.no_grad():
            policy._flat.copy_(torch.cat([stack.flat_parameters for stack in stacks]))
            for name in _BUFFERS:
                getattr(policy, name).copy_(torch.cat([getattr(s, name) for s in stacks]))
        return policy

    def select(self, indices: Sequence[int]) -> StackedPolicy:
        """A new stack holding copies of the policies at ``indices`` (repeats allowed)."""
        indices = [self._check_index(k) for k in indices]
        if not indices:
            raise ValueError("indices: expected at least one policy index, got none")
        states = [self.policy_state(k) for k in indices]
        return self.from_states(states, normalize_obs=self.normalize_obs, obs_clip=self.obs_clip)

    def replicate(self, num: int) -> StackedPolicy:
        """A stack of ``K * num`` copies: copy j of policy k sits at index ``k * num + j``."""
        if not isinstance(num, int | np.integer) or num <= 0:
            raise ValueError(f"num: expected a positive integer, got {num!r}")
        return self.select([k for k in range(self._k) for _ in range(num)])

    def copy(self) -> StackedPolicy:
        """An independent copy of the whole stack (``copy.deepcopy`` does the same)."""
        return self.select(range(self._k))

    def __deepcopy__(self, memo: dict[int, Any]) -> StackedPolicy:
        # The default deepcopy would not keep the parameters as views of one flat tensor.
        return self.copy()

    def _check_index(self, k: int) -> int:
        if not isinstance(k, int | np.integer) or not -self._k <= k < self._k:
            raise ValueError(f"k: expected a policy index in [0, {self._k}), got {k!r}")
        return int(k) % self._k

    def extra_repr(self) -> str:
        return (
            f"num_policies={self._k}, obs_dim={self._obs_dim}, act_dim={self._act_dim}, "
            f"reward_dim={self._reward_dim}, hidden_sizes={self._hidden_sizes}"
        )


def _mlp_numpy(
    x: np.ndarray, layers: Sequence[tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, list[np.ndarray]]:
    # The MLP's output and its hidden activations (kept for the backward pass).
    hidden = []
    for weight, bias in layers[:-1]:
        x = np.matmul(x, weight)
        x += bias
        np.tanh(x, out=x)
        hidden.append(x)
    weight, bias = layers[-1]
    return np.matmul(x, weight) + bias, hidden


def _pair_view(actor: np.ndarray, critic: np.ndarray) -> np.ndarray:
    # [K, 2, ...]: the actor's and the critic's copy of a layer, views of the same flat rows
    offset = critic.ctypes.data - actor.ctypes.data
    assert actor.shape == critic.shape
    assert actor.strides == critic.strides
    assert offset % actor.itemsize == 0
    shape = (actor.shape[0], 2, *actor.shape[1:])
    strides = (actor.strides[0], offset, *actor.strides[1:])
    return np.lib.stride_tricks.as_strided(actor, shape=shape, strides=strides)


class _Workspace:
    """Preallocated float32 buffers of one batch size B for the numpy forward/backward passes
    (fresh allocations of these sizes cost page faults at every call)."""

    def __init__(
        self, k: int, b: int, hidden: Sequence[int], act_dim: int, reward_dim: int, training: bool
    ) -> None:
        f32 = np.float32
        self.hidden = [np.empty((k, 2, b, h), f32) for h in hidden]
        self.mean = np.empty((k, b, act_dim), f32)
        self.values = np.empty((k, b, reward_dim), f32)
        if not training:
            return
        self.grad_hidden = [np.empty((k, 2, b, h), f32) for h in hidden]
        self.tanh_grad = [np.empty((k, 2, b, h), f32) for h in hidden]
        self.ones = np.ones((1, 1, b), f32)
        last = hidden[-1]
        self.head_t = (np.empty((k, act_dim, last), f32), np.empty((k, reward_dim, last), f32))
        self.pair_t = [None] + [
            np.empty((k, 2, h_out, h_in), f32) for h_in, h_out in itertools.pairwise(hidden)
        ]


def _forward_pairs(
    x: np.ndarray,
    pairs: Sequence[tuple[np.ndarray, np.ndarray]],
    actor_head: tuple[np.ndarray, np.ndarray],
    critic_head: tuple[np.ndarray, np.ndarray],
    ws: _Workspace,
) -> None:
    # tanh(x W + b) through the paired hidden layers, then each network's linear head;
    # writes ws.hidden, ws.mean and ws.values.
    h: np.ndarray = x[:, None]
    for (weight, bias), out in zip(pairs, ws.hidden, strict=True):
        np.matmul(h, weight, out=out)
        out += bias
        np.tanh(out, out=out)
        h = out
    for j, ((weight, bias), head) in enumerate(((actor_head, ws.mean), (critic_head, ws.values))):
        np.matmul(h[:, j], weight, out=head)
        head += bias


def _backward_pairs(
    x: np.ndarray,
    ws: _Workspace,
    pairs: Sequence[tuple[np.ndarray, np.ndarray]],
    head_weights: tuple[np.ndarray, np.ndarray],
    grad_mean: np.ndarray,
    grad_values: np.ndarray,
    pair_grads: Sequence[tuple[np.ndarray, np.ndarray]],
    head_grads: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
) -> None:
    # Reverse mode through the network of _forward_pairs; writes dL/dW and dL/db into the
    # gradient views. (Bias sums as a product with ones and W.T made contiguous first: both
    # measured faster.)
    last = len(pairs) - 1
    h = ws.hidden[last]
    grad = ws.grad_hidden[last]
    for j, (grad_out, weight, (grad_weight, grad_bias), weight_t) in enumerate(
        zip((grad_mean, grad_values), head_weights, head_grads, ws.head_t, strict=True)
    ):
        np.matmul(h[:, j].transpose(0, 2, 1), grad_out, out=grad_weight)
        np.matmul(ws.ones, grad_out, out=grad_bias)
        np.copyto(weight_t, weight.transpose(0, 2, 1))
        np.matmul(grad_out, weight_t, out=grad[:, j])
    for i in range(last, -1, -1):
        h = ws.hidden[i]
        tanh_grad = ws.tanh_grad[i]
        np.multiply(h, h, out=tanh_grad)
        np.subtract(1.0, tanh_grad, out=tanh_grad)  # tanh' = 1 − tanh²
        grad *= tanh_grad
        inputs = ws.hidden[i - 1] if i else x[:, None]
        grad_weight, grad_bias = pair_grads[i]
        np.matmul(inputs.swapaxes(-1, -2), grad, out=grad_weight)
        np.matmul(ws.ones, grad, out=grad_bias)
        if i:
            pair_t = ws.pair_t[i]
            assert pair_t is not None  # every pair but the first has one
            np.copyto(pair_t, pairs[i][0].swapaxes(-1, -2))
            below = ws.grad_hidden[i - 1]
            np.matmul(grad, pair_t, out=below)
            grad = below


def _mlp(x: torch.Tensor, layers: Sequence[tuple[torch.Tensor, torch.Tensor]]) -> torch.Tensor:
    for weight, bias in layers[:-1]:
        x = torch.baddbmm(bias, x, weight).tanh_()  # in place: one large allocation fewer
    weight, bias = layers[-1]
    return torch.baddbmm(bias, x, weight)
