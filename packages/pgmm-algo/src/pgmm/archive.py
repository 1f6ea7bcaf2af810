"""The Pareto archive P of PG-Meta-MORL (Algorithm 2 line 14, Algorithm 3 line 8).

The archive holds exactly the non-dominated set of every policy offered to it so far (objectives
are maximised), each with the preference it was trained for, the env steps used when it was found,
the iteration, a label of where it came from and an opaque policy state that is never inspected.

Rules, each chosen so that the archive is a pure function of the sequence of entries offered:

* **Dominance.** An offered entry is kept if no entry in the archive or earlier in the same batch
  dominates it; the entries it dominates are removed.
* **Duplicates.** An entry whose objective vector equals (exactly) that of an entry already kept
  is rejected: the older policy stays, so the step at which a point was first reached is kept.
* **Order.** Entries are kept in insertion order; :attr:`ParetoArchive.objectives` follows it.
* **Size.** Unbounded, as PGMORL's external Pareto archive.
* **Negative objectives.** As in PGMORL, objective vectors with a negative entry may be excluded
  from the front the hypervolume and sparsity are measured on (``positive_only=True``); they are
  never dropped from the archive itself.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import mo_metrics
from pgmm._validation import check_non_negative_int, check_reward_dim, finite_vector

__all__ = ["ArchiveEntry", "ParetoArchive"]


@dataclass(frozen=True, eq=False)
class ArchiveEntry:
    """One policy offered to the archive.

    Attributes
    ----------
    objectives : numpy.ndarray, shape (m,)
        Objective vector ``F(π)`` (maximised); stored as a read-only copy.
    preference : numpy.ndarray, shape (m,)
        Preference ``ω`` the policy was trained for; stored as a read-only copy.
    step : int
        Env steps used for learning when the policy was found.
    iteration : int
        Training iteration in which the policy was found.
    origin : str
        Where the policy came from, e.g. ``"adapted"``, ``"augment"``, ``"meta"``.
    policy_state : object, optional
        The policy's weights (e.g. a dict of tensors); never inspected, never serialised here.
    id : int
        Running number given by the archive to every entry offered to it (``-1`` before).

    Examples
    --------
    >>> from pgmm.archive import ArchiveEntry
    >>> entry = ArchiveEntry([3.0, 1.0], [0.7, 0.3], step=2048, iteration=1, origin="adapted")
    >>> entry.objectives, entry.id
    (array([3., 1.]), -1)
    """

    objectives: NDArray[np.float64]
    preference: NDArray[np.float64]
    step: int
    iteration: int
    origin: str = "adapted"
    policy_state: Any = dataclasses.field(default=None, repr=False)
    id: int = -1

    def __post_init__(self) -> None:
        objectives = finite_vector(self.objectives, "objectives")
        preference = finite_vector(self.preference, "preference", objectives.shape[0])
        for array in (objectives, preference):
            array.flags.writeable = False
        object.__setattr__(self, "objectives", objectives)
        object.__setattr__(self, "preference", preference)
        object.__setattr__(self, "step", check_non_negative_int(self.step, "step"))
        object.__setattr__(self, "iteration", check_non_negative_int(self.iteration, "iteration"))
        if not isinstance(self.origin, str):
            raise ValueError(f"origin: expected a string, got {self.origin!r}")
        if isinstance(self.id, bool) or not isinstance(self.id, int | np.integer):
            raise ValueError(f"id: expected an integer, got {self.id!r}")
        object.__setattr__(self, "id", int(self.id))

    def to_json_dict(self) -> dict[str, Any]:
        """Everything but the policy state, JSON-serialisable (floats round-trip exactly)."""
        return {
            "id": self.id,
            "objectives": self.objectives.tolist(),
            "preference": self.preference.tolist(),
            "step": self.step,
            "iteration": self.iteration,
            "origin": self.origin,
        }


class ParetoArchive:
    """The non-dominated set of all policies offered so far (objectives maximised).

    Parameters
    ----------
    reward_dim : int
        Number of objectives ``m`` (at least 2).
    ref_point : array_like, shape (m,), optional
        Reference point of the hypervolume; default the origin, as in PGMORL.

    Examples
    --------
    >>> from pgmm.archive import ArchiveEntry, ParetoArchive
    >>> archive = ParetoArchive(2)
    >>> archive.add([
    ...     ArchiveEntry([1.0, 3.0], [0.2, 0.8], step=100, iteration=0),
    ...     ArchiveEntry([3.0, 1.0], [0.8, 0.2], step=100, iteration=0),
    ...     ArchiveEntry([0.5, 0.5], [0.5, 0.5], step=100, iteration=0),  # dominated
    ... ])
    [True, True, False]
    >>> archive.add([ArchiveEntry([2.0, 2.0], [0.5, 0.5], step=200, iteration=1)])
    [True]
    >>> archive.objectives
    array([[1., 3.],
           [3., 1.],
           [2., 2.]])
    >>> archive.hypervolume(), archive.sparsity()
    (6.0, 2.0)
    >>> ParetoArchive.from_json_dict(archive.to_json_dict()).objectives.shape
    (3, 2)
    """

    def __init__(self, reward_dim: int, *, ref_point: ArrayLike | None = None) -> None:
        self._m = check_reward_dim(reward_dim)
        if ref_point is None:
            ref = np.zeros(self._m)
        else:
            ref = finite_vector(ref_point, "ref_point", self._m)
        ref.flags.writeable = False
        self._ref = ref
        self._entries: list[ArchiveEntry] = []
        self._objectives = np.empty((0, self._m))
        self._next_id = 0

    @property
    def reward_dim(self) -> int:
        """Number of objectives ``m``."""
        return self._m

    @property
    def ref_point(self) -> NDArray[np.float64]:
        """Reference point of :meth:`hypervolume` (read-only)."""
        return self._ref

    @property
    def entries(self) -> tuple[ArchiveEntry, ...]:
        """The kept entries in insertion order."""
        return tuple(self._entries)

    @property
    def objectives(self) -> NDArray[np.float64]:
        """Objective vectors of the entries, shape ``[n, m]``, insertion order (a copy)."""
        return self._objectives.copy()

    @property
    def preferences(self) -> NDArray[np.float64]:
        """Preferences of the entries, shape ``[n, m]``, insertion order."""
        if not self._entries:
            return np.empty((0, self._m))
        return np.stack([entry.preference for entry in self._entries])

    def __len__(self) -> int:
        return len(self._entries)

    def __iter__(self) -> Iterator[ArchiveEntry]:
        return iter(tuple(self._entries))

    def __repr__(self) -> str:
        return f"ParetoArchive(reward_dim={self._m}, len={len(self)})"

    def add(self, entries: ArchiveEntry | Iterable[ArchiveEntry]) -> list[bool]:
        """Offer entries to the archive and keep the non-dominated set.

        Parameters
        ----------
        entries : ArchiveEntry or iterable of ArchiveEntry
            Candidates, in order (earlier ones win exact ties). Each gets the next running
            :attr:`ArchiveEntry.id`, kept or not.

        Returns
        -------
        list of bool
            For each offered entry, whether it is in the archive after the update.

        Raises
        ------
        ValueError
            If an entry is not an :class:`ArchiveEntry` or its vectors are not of length ``m``;
            nothing is added then.
        """
        batch = [entries] if isinstance(entries, ArchiveEntry) else list(entries)
        for k, entry in enumerate(batch):
            if not isinstance(entry, ArchiveEntry):
                raise ValueError(
                    f"entries[{k}]: expected an ArchiveEntry, got {type(entry).__name__}"
                )
            if entry.objectives.shape[0] != self._m:
                raise ValueError(
                    f"entries[{k}].objectives: expected length {self._m}, "
                    f"got {entry.objectives.shape[0]}"
                )
        if not batch:
            return []
        batch = [dataclasses.replace(entry, id=self._next_id + k) for k, entry in enumerate(batch)]
        self._next_id += len(batch)

        candidates = self._entries + batch
        points = np.concatenate([self._objectives, np.stack([e.objectives for e in batch])])
        keep = _first_of_nondominated(points)
        self._entries = [entry for entry, kept in zip(candidates, keep, strict=True) if kept]
        self._objectives = points[keep]
        return keep[len(candidates) - len(batch) :].tolist()

    def _front(self, positive_only: bool) -> NDArray[np.float64]:
        points = self._objectives
        if positive_only:
            points = points[(points >= 0).all(axis=1)]
        return points

    def hypervolume(self, *, positive_only: bool = False) -> float:
        """Hypervolume of the archive w.r.t. :attr:`ref_point` (0.0 when empty).

        With ``positive_only``, objective vectors with a negative entry are left out, as PGMORL
        does (with the default origin reference point this changes nothing).
        """
        points = self._front(positive_only)
        if points.shape[0] == 0:
            return 0.0
        return float(mo_metrics.hypervolume(points, ref=self._ref))

    def sparsity(self, *, positive_only: bool = False) -> float:
        """Sparsity (paper Def. 2) of the archive's front; 0.0 for fewer than two points.

        With ``positive_only``, objective vectors with a negative entry are left out, as PGMORL
        does.
        """
        points = self._front(positive_only)
        if points.shape[0] < 2:
            return 0.0
        return float(mo_metrics.sparsity(points))

    def to_json_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict of the archive without policy states."""
        return {
            "format": "pgmm.ParetoArchive",
            "version": 1,
            "reward_dim": self._m,
            "ref_point": self._ref.tolist(),
            "next_id": self._next_id,
            "entries": [entry.to_json_dict() for entry in self._entries],
        }

    @classmethod
    def from_json_dict(
        cls, data: dict[str, Any], *, policy_states: Sequence[Any] | None = None
    ) -> ParetoArchive:
        """Rebuild an archive from :meth:`to_json_dict` output.

        Parameters
        ----------
        data : dict
            Output of :meth:`to_json_dict` (possibly through ``json.dumps``/``json.loads``).
        policy_states : sequence, optional
            One policy state per stored entry, in the stored order (e.g. saved separately with
            ``torch.save``); default None for every entry.

        Raises
        ------
        ValueError
            If ``data`` is malformed, its entries are not mutually non-dominated, or
            ``policy_states`` has the wrong length.
        """
        if not isinstance(data, dict) or data.get("format") != "pgmm.ParetoArchive":
            raise ValueError("data: expected a dict written by ParetoArchive.to_json_dict")
        if data.get("version") != 1:
            raise ValueError(f"data: expected version 1, got {data.get('version')!r}")
        if data.get("max_size") is not None:  # older files say "max_size": null
            size = data["max_size"]
            raise ValueError(f"data: expected an unbounded archive, got max_size {size!r}")
        try:
            archive = cls(data["reward_dim"], ref_point=data["ref_point"])
            entries = [ArchiveEntry(**item) for item in data["entries"]]
            next_id = check_non_negative_int(data["next_id"], "next_id")
        except (KeyError, TypeError) as error:
            raise ValueError(f"data: malformed ParetoArchive data ({error!r})") from None
        points = np.stack([e.objectives for e in entries]) if entries else archive._objectives
        if points.shape[1] != archive.reward_dim:
            raise ValueError(
                f"data: expected objectives of length {archive.reward_dim}, "
                f"got length {points.shape[1]}"
            )
        kept = _first_of_nondominated(points)
        if not kept.all():
            raise ValueError(
                "data: expected mutually non-dominated entries, "
                f"got {int(np.count_nonzero(~kept))} dominated or repeated"
            )
        if policy_states is not None:
            if len(policy_states) != len(entries):
                raise ValueError(
                    f"policy_states: expected {len(entries)} states (one per entry), "
                    f"got {len(policy_states)}"
                )
            entries = [
                dataclasses.replace(entry, policy_state=state)
                for entry, state in zip(entries, policy_states, strict=True)
            ]
        archive._entries = entries
        archive._objectives = points.copy()
        archive._next_id = next_id
        return archive


def _first_of_nondominated(points: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Mask of the non-dominated rows, keeping only the first row of each exact duplicate."""
    keep = np.asarray(mo_metrics.is_nondominated(points, keep_duplicates=True), dtype=bool)
    kept = np.flatnonzero(keep)
    _, first = np.unique(points[kept], axis=0, return_index=True)
    unique = np.zeros_like(keep)
    unique[kept[first]] = True
    return unique
