"""surereach: a planar arm that learns its own body model and reaches with it.

Implements Butz et al.'s SURE_REACH with learned population codes: Time Growing
Neural Gas networks for posture and location spaces, learned by random motor
babbling, linked by a Hebbian inverse kinematic mapping.
"""

from ._cache import clear_stale_numba_cache

clear_stale_numba_cache()

from .arms import Obstacle, PlanarArm  # noqa: E402
from .body import BodyModel, learn  # noqa: E402
from .modular import ModularBodyModel  # noqa: E402
from .constraints import Frozen, JointRange, PointRange  # noqa: E402
from .control import Trajectory  # noqa: E402
from .simulator import REASONS  # noqa: E402
from .evaluation import PAPER_TABLE1, evaluate, evaluate_all, start_goal_set  # noqa: E402
from .errors import SurereachError  # noqa: E402
from .params import MODES, LearningParams, ReachParams  # noqa: E402
from .parallel import threads  # noqa: E402
from .tgng import TGNG  # noqa: E402

__version__ = "0.2.0"
"""The package version."""

__all__ = ["BodyModel", "ModularBodyModel", "Frozen", "JointRange", "LearningParams", "MODES", "Obstacle", "PAPER_TABLE1", "PlanarArm",
           "PointRange", "REASONS",
           "ReachParams", "SurereachError", "TGNG", "Trajectory", "evaluate", "evaluate_all", "learn",
           "start_goal_set", "threads", "__version__"]
