"""Curiosity-driven goal babbling (ours, beyond the paper; Oudeyer, Kaplan & Hafner 2007):
LearningParams(exploration="curiosity").

Goal babbling (surereach.exploration.goal) whose targets are drawn by the learning progress of
the region each hand location node stands for: the fall of the hand prediction error there,
slow running mean minus fast; a share `curiosity_mix` of the targets is drawn uniformly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SurereachError
from ..params import param
from ..validation import Interval
from .goal import GoalBabbler, GoalParams

__all__ = ["CuriosityParams", "CuriosityBabbler", "CURIOSITY_FAST", "CURIOSITY_SLOW", "STRATEGY"]

CURIOSITY_FAST, CURIOSITY_SLOW = 0.5, 0.125
"""Rates of the fast and the slow running mean of a region's prediction error per refresh:
learning progress is slow - fast, positive while the error falls."""


@dataclass(frozen=True)
class CuriosityParams(GoalParams):
    """Curiosity's own parameters: goal babbling's and the share of uniform targets."""

    curiosity_mix: float = param(0.2, Interval(0.0, 1.0), optional=True)
    """The share of targets drawn uniformly over the regions, not by learning progress (ours)."""


class CuriosityBabbler(GoalBabbler):
    """Goal babbling with targets drawn by learning progress. Per hand location node (region)
    it keeps this refresh's error sum and count and the fast and slow running means of its
    errors (NaN: never visited), in its state."""

    def __init__(self, arm, params, seed: int) -> None:
        self.region = {"sum": np.zeros(0), "count": np.zeros(0), "fast": np.zeros(0), "slow": np.zeros(0)}
        super().__init__(arm, params, seed)

    def _weights(self) -> np.ndarray:
        m = self.snapshot.targets.shape[0]
        w = np.full(m, 1.0 / max(m, 1))
        if m:
            progress = np.zeros(m)
            k = min(m, self.region["fast"].size)
            seen = np.isfinite(self.region["fast"][:k])
            progress[:k][seen] = np.maximum(self.region["slow"][:k][seen] - self.region["fast"][:k][seen], 0.0)
            # a region not visited yet promises as much as the most promising one
            progress[:k][~seen] = progress.max()
            progress[k:] = progress.max()
            if progress.sum() > 0:
                mix = self.params.curiosity_mix
                w = mix * w + (1.0 - mix) * progress / progress.sum()
        cum = np.cumsum(w)
        if m:
            cum[-1] = 1.0
        return cum

    def refresh(self, model) -> None:
        self._update_regions()
        super().refresh(model)

    def record(self, hand_winners: np.ndarray) -> None:
        """Add the last run's prediction errors to the regions (hand location winners, one per
        step) they were made in."""
        e = self._errors
        ok = np.isfinite(e)
        m = int(hand_winners.max()) + 1 if hand_winners.size else 0
        grow = m - self.region["sum"].size
        if grow > 0:
            for key, fill in (("sum", 0.0), ("count", 0.0), ("fast", np.nan), ("slow", np.nan)):
                self.region[key] = np.concatenate([self.region[key], np.full(grow, fill)])
        # summed step by step in order (not per chunk), so any chunking gives the same sums
        np.add.at(self.region["sum"], hand_winners[ok], e[ok])
        np.add.at(self.region["count"], hand_winners[ok], 1.0)

    def _update_regions(self) -> None:
        r = self.region
        visited = r["count"] > 0
        mean = np.where(visited, r["sum"] / np.maximum(r["count"], 1), np.nan)
        new = visited & ~np.isfinite(r["fast"])
        # a region's first errors start both means: the slow one at twice the error, so a
        # region entered now shows progress at once and is not left before it is learned
        r["fast"][new], r["slow"][new] = mean[new], 2.0 * mean[new]
        old = visited & ~new
        r["fast"][old] += CURIOSITY_FAST * (mean[old] - r["fast"][old])
        r["slow"][old] += CURIOSITY_SLOW * (mean[old] - r["slow"][old])
        r["sum"][:] = 0.0
        r["count"][:] = 0.0

    def state(self) -> dict[str, np.ndarray]:
        out = super().state()
        out.update({f"region/{k}": v.copy() for k, v in self.region.items()})
        return out

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        try:
            region = {k: np.array(state[f"region/{k}"], np.float64) for k in self.region}
        except KeyError as exc:
            raise SurereachError(f"the saved goal babbling state lacks {exc}") from exc
        if len({v.shape for v in region.values()}) != 1 or next(iter(region.values())).ndim != 1:
            raise SurereachError("the saved goal babbling state is invalid")
        self.region = region
        super().set_state(state)


def _strategy():
    from .base import Strategy
    return Strategy("curiosity", CuriosityBabbler, CuriosityParams,
                    "curiosity: goal babbling toward the regions where the learning progresses most (ours)")


STRATEGY = _strategy()
