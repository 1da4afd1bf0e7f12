"""An exploration strategy of your own: random babbling at a share of the amplitude.

    python examples/slow_babbling.py

Importing this module registers it: ``LearningParams(exploration="slow", slow=0.5)`` then
learns with it in `learn`, the experiments and the explorer, and ``surereach --plugin
slow_babbling learn --exploration slow --slow 0.5`` on the command line.
"""

from __future__ import annotations

from dataclasses import dataclass

from surereach.exploration import Strategy, register
from surereach.exploration.random import Babbler
from surereach.params import Params, param
from surereach.validation import Interval


@dataclass(frozen=True)
class SlowParams(Params):
    """The slow strategy's own parameters (refused for any other strategy)."""

    slow: float = param(0.5, Interval(0.0, 1.0, "right"))
    """The share of babble_amplitude its random commands span."""


class SlowBabbler(Babbler):
    """Random babbling (its streams, its state) with commands uniform in +-slow * amplitude."""

    def __init__(self, arm, params, seed: int) -> None:
        super().__init__(arm, params.replace(babble_amplitude=params.babble_amplitude * params.slow), seed)


STRATEGY = register(Strategy("slow", SlowBabbler, SlowParams, "random babbling at a share of the amplitude"))


if __name__ == "__main__":
    import surereach as sr

    for name, params in (("random (the paper's)", sr.LearningParams()),
                         ("slow, 0.5", sr.LearningParams(exploration="slow", slow=0.5))):
        model = sr.learn(steps=100_000, seed=0, params=params, progress=False)
        r = sr.evaluate(model, "STD")
        print(f"{name:>20}: {model.posture_net.n_nodes} posture nodes, {r['reached']:.0f} of 702 reached, "
              f"QoP {r['qop']:.2f}")
