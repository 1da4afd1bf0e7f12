"""A Gymnasium environment over the planar arm: `surereach/PlanarReach-v0`.

Importing this module registers the environment, so after ``import surereach.env``::

    import gymnasium as gym
    env = gym.make("surereach/PlanarReach-v0", render_mode="rgb_array")

and, without that import, ``gym.make("surereach.env:surereach/PlanarReach-v0")``. The
package also declares a ``gymnasium.envs`` entry point (name ``surereach``, value
``surereach.env:register_envs``): Gymnasium 0.26 to 0.29 call it on ``import gymnasium``;
Gymnasium 1.0 removed that plugin mechanism, so there the import (or the ``module:id``
form) is what registers it.

The task (one episode): the arm starts in a posture and its hand should reach a target.

- **Observation** (float32, finite bounds): the joint angles (n_joints, within the
  joint limits), the hand position (2) and the target position (2), each coordinate
  within +-reach. :meth:`PlanarReachEnv.split` takes one apart.
- **Action** (float32 in [-1, 1] per joint): a motor command as a fraction of the arm's
  maximum step, so the joint-angle change is ``action * arm.max_step`` (clipped to
  [-1, 1] first). The arm executes it as the simulator does (`PlanarArm.step`): motor
  noise is added (drawn from ``self.np_random``), the change is clipped to the maximum
  step and the posture to the joint limits.
- **Reward**: minus the distance from the hand to the target after the step.
- **Termination**: the hand is within ``tolerance`` (default 0.2, ReachParams'
  tolerance) of the target (``info["is_success"]``), or a movement ran into an obstacle.
- **Truncation**: after ``max_steps`` steps (default 200) the episode is truncated. The
  limit is the environment's own, so ``env.unwrapped`` truncates too; it is not also
  registered as ``max_episode_steps`` (that would add a second, independent limit).
- **Obstacles**: axis-aligned rectangles (x0, y0, x1, y1) or :class:`surereach.Obstacle`,
  given to the constructor (every episode) or per episode through
  ``reset(options={"obstacles": [...]})``. As in the reaching simulator
  (`surereach.control`), a movement that would make any segment of the arm meet an
  obstacle is **refused**: the arm stays where it was, the episode ends
  (``terminated=True``, ``info["collision"] = True``) and no observed posture ever
  touches an obstacle. So that crashing is never a way to stop collecting negative
  rewards, the reward of that last step is, by default, what the agent would have
  collected by standing still until the step limit: ``-distance * (steps left + 1)``;
  pass ``collision_penalty=c`` for ``-distance - c`` instead.
- **Reset options**: ``"target"`` (x, y) inside the reach; ``"start"`` a start posture
  within the joint limits; ``"obstacles"`` as above (for this episode only; ``[]`` for
  none). What is not given is drawn from ``self.np_random``: a start posture uniform
  within the joint limits and a target that is the hand of another uniform posture,
  farther than the tolerance from the start hand; with obstacles, both postures are
  redrawn until no segment touches one.
- **Rendering**: ``render_mode="rgb_array"`` returns an (H, W, 3) uint8 image of the
  arm, its hand trace this episode, the target with its tolerance circle and the
  obstacles (Okabe-Ito colours; Matplotlib's Agg canvas).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.core import Env
from gymnasium.envs.registration import register, registry

from .arms import PlanarArm, obstacles_array
from .arms.kinematics import arm_hits, arm_points
from .errors import SurereachError
from .simulator import plant_move
from .validation import Interval, check_int, check_target

__all__ = ["PlanarReachEnv", "ENV_ID", "register_envs"]

ENV_ID = "surereach/PlanarReach-v0"


class PlanarReachEnv(Env):
    """Reach a hand target with a planar arm (see the module docstring for the task).

    Parameters
    ----------
    arm : PlanarArm, optional
        The arm (default ``PlanarArm()``: the calibrated default arm).
    tolerance : float
        The episode terminates when the hand is this close to the target (default 0.2).
    max_steps : int
        The episode is truncated after this many steps (default 200).
    obstacles : list of Obstacle or (x0, y0, x1, y1)
        Obstacles of every episode (reset options override them for one episode).
    collision_penalty : float, optional
        Reward of a refused movement is ``-distance - collision_penalty``; the default
        None makes it ``-distance * (steps left + 1)``.
    render_mode : None or "rgb_array"
    render_size : int
        Width and height of a rendered frame in pixels (default 400).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, arm: PlanarArm | None = None, tolerance: float = 0.2, max_steps: int = 200,
                 obstacles=(), collision_penalty: float | None = None, render_mode: str | None = None,
                 render_size: int = 400) -> None:
        if arm is None:
            arm = PlanarArm()
        if not isinstance(arm, PlanarArm):
            raise SurereachError(f"arm must be a PlanarArm, got {type(arm).__name__}")
        tolerance = Interval(0.0, math.inf, "neither").check("tolerance", tolerance)
        max_steps = check_int("max_steps", max_steps, 1)
        if collision_penalty is not None:
            collision_penalty = Interval(0.0, math.inf, "left").check("collision_penalty", collision_penalty)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise SurereachError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                                 f"got {render_mode!r}")
        render_size = Interval(32, 4096, integer=True, hint=" (pixels)").check("render_size", render_size)
        self.arm = arm
        self.tolerance = float(tolerance)
        self.max_steps = int(max_steps)
        self.collision_penalty = None if collision_penalty is None else float(collision_penalty)
        self.render_mode = render_mode
        self.render_size = int(render_size)
        self.default_obstacles = obstacles_array(obstacles)

        nj = arm.n_joints
        self._spec = arm.spec()
        self._max_step = self._spec.max_step
        r = arm.reach
        low = np.concatenate([self._spec.lo, [-r, -r, -r, -r]]).astype(np.float32)
        high = np.concatenate([self._spec.hi, [r, r, r, r]]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(nj,), dtype=np.float32)

        self._q = np.zeros(nj)
        self._qp = np.zeros(nj)
        self._pts = np.zeros((nj, 2))
        self._noise = np.zeros(nj)
        self._target = np.zeros(2)
        self._rects = self.default_obstacles
        self._steps = 0
        self._trace: list[np.ndarray] = []
        self._collided = False
        self._fig = None

    # -- layout of an observation ---------------------------------------------------------
    def split(self, obs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(joint angles, hand position, target position) of an observation."""
        obs = np.asarray(obs)
        nj = self.arm.n_joints
        return obs[..., :nj], obs[..., nj:nj + 2], obs[..., nj + 2:nj + 4]

    @property
    def posture(self) -> np.ndarray:
        """The arm's current posture (float64, a copy)."""
        return self._q.copy()

    @property
    def target(self) -> np.ndarray:
        """The current target (a copy)."""
        return self._target.copy()

    @property
    def obstacles(self) -> np.ndarray:
        """This episode's obstacles as an (n, 4) array (x0, y0, x1, y1)."""
        return self._rects.copy()

    # -- the episode ------------------------------------------------------------------------
    def _hand_distance(self) -> float:
        h = self._pts[-1]
        return math.hypot(h[0] - self._target[0], h[1] - self._target[1])

    def _obs(self) -> np.ndarray:
        return np.concatenate([self._q, self._pts[-1], self._target]).astype(np.float32)

    def _info(self, distance: float) -> dict[str, Any]:
        return {"distance": distance, "is_success": distance <= self.tolerance,
                "collision": self._collided, "steps": self._steps}

    def _free(self, q: np.ndarray) -> bool:
        if self._rects.shape[0] == 0:
            return True
        pts = np.empty((self.arm.n_points, self.arm.dim))
        arm_points(q, self._spec, pts)
        return not arm_hits(pts, self._spec.base, self._rects)

    def _draw_free_posture(self, what: str) -> np.ndarray:
        r = self._rects
        if r.shape[0] and np.any((r[:, 0] <= 0) & (r[:, 2] >= 0) & (r[:, 1] <= 0) & (r[:, 3] >= 0)):
            raise SurereachError("an obstacle covers the arm's base (0, 0), so it touches every posture: "
                                 "move it away from the base")
        for _ in range(10_000):
            q = self.arm.random_postures(1, self.np_random)[0]
            if self._free(q):
                return q
        raise SurereachError(f"could not draw a {what} posture that touches no obstacle in 10,000 tries: "
                             "the obstacles cover almost every posture; make them smaller")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new episode: a random start posture and target (options "start", "target" and
        "obstacles" fix them); returns (observation, info)."""
        super().reset(seed=seed)
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise SurereachError(f"options must be a dict, got {type(options).__name__}")
        unknown = set(options) - {"obstacles", "target", "start"}
        if unknown:
            raise SurereachError(f"unknown reset option(s) {sorted(unknown)}: the options are "
                                 "'obstacles', 'target' and 'start'")
        self._rects = (obstacles_array(options["obstacles"]) if options.get("obstacles") is not None
                       else self.default_obstacles)
        if options.get("start") is not None:
            q = self.arm.check_postures(options["start"], "start posture")
            if q.shape != (self.arm.n_joints,):
                raise SurereachError(f"start posture must be {self.arm.n_joints} joint angles, got shape {q.shape}")
            if not self._free(q):
                raise SurereachError(f"an obstacle covers the start posture {np.round(q, 4).tolist()}: "
                                     "move the obstacle or choose another start")
        else:
            q = self._draw_free_posture("start")
        self._q = np.array(q, dtype=np.float64)
        arm_points(self._q, self._spec, self._pts)
        if options.get("target") is not None:
            t = check_target(self.arm.reach, options["target"], inner=self.arm.inner_reach)
            self._target = t
        else:
            for _ in range(1000):
                self._target = self.arm.hand(self._draw_free_posture("goal"))
                if self._hand_distance() > self.tolerance:
                    break
        self._steps = 0
        self._collided = False
        self._trace = [self._pts[-1].copy()]
        return self._obs(), self._info(self._hand_distance())

    def step(self, action):
        """Move by `action` (joint-angle changes as fractions of the maximum step, in [-1, 1]);
        returns (observation, reward, terminated, truncated, info)."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (self.arm.n_joints,):
            raise SurereachError(f"action must have {self.arm.n_joints} components, got shape {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise SurereachError(f"action must be finite, got {action!r}")
        command = np.clip(a, -1.0, 1.0) * self._max_step
        if self.arm.noise > 0:
            self._noise = self.np_random.standard_normal(self.arm.n_joints) * self.arm.noise
        self._steps += 1
        terminated = False
        # The plant of surereach's own reaching loop: a movement into an obstacle is
        # refused (the arm stays where it was) and the episode ends.
        if plant_move(self._q, self._qp, command, self._noise, self._spec, self._rects, self._pts):
            self._collided = True
            terminated = True
        d = self._hand_distance()
        if self._collided:
            left = self.max_steps - self._steps
            reward = -d - self.collision_penalty if self.collision_penalty is not None else -d * (left + 1)
        else:
            reward = -d
            terminated = d <= self.tolerance
            self._trace.append(self._pts[-1].copy())
        truncated = not terminated and self._steps >= self.max_steps
        return self._obs(), float(reward), bool(terminated), bool(truncated), self._info(d)

    # -- rendering --------------------------------------------------------------------------
    def render(self):
        """The arm and the target as an RGB array (render_mode "rgb_array"), else None."""
        if self.render_mode is None:
            return None
        return self._render_rgb()

    def _render_rgb(self) -> np.ndarray:
        from matplotlib.figure import Figure
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.patches import Circle, Rectangle

        from .plots import OKABE_ITO

        if self._fig is None:
            dpi = 100
            self._fig = Figure(figsize=(self.render_size / dpi, self.render_size / dpi), dpi=dpi)
            FigureCanvasAgg(self._fig)
        fig = self._fig
        fig.clear()
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        r = self.arm.reach * 1.08
        ax.set_xlim(-r, r)
        ax.set_ylim(-r, r)
        ax.set_aspect("equal")
        ax.axis("off")
        t = np.linspace(0.0, 2.0 * np.pi, 200)
        ax.plot(self.arm.reach * np.cos(t), self.arm.reach * np.sin(t), "--", color=OKABE_ITO["grey"], lw=0.8)
        for x0, y0, x1, y1 in self._rects:
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color=OKABE_ITO["black"], alpha=0.6))
        ax.add_patch(Circle(tuple(self._target), self.tolerance, fill=False, ls=":", lw=1.2,
                            color=OKABE_ITO["vermillion"]))
        ax.plot(*self._target, "o", color=OKABE_ITO["vermillion"], ms=7)
        trace = np.array(self._trace)
        ax.plot(trace[:, 0], trace[:, 1], "-", color=OKABE_ITO["black"], lw=1.0)
        chain = np.vstack([[0.0, 0.0], self._pts])
        colour = OKABE_ITO["orange"] if self._collided else OKABE_ITO["blue"]
        ax.plot(chain[:, 0], chain[:, 1], "-o", color=colour, lw=3, ms=5)
        ax.plot([0.0], [0.0], "s", color=OKABE_ITO["black"], ms=7)
        d = self._hand_distance()
        status = (" - movement refused: obstacle" if self._collided
                  else " - reached" if d <= self.tolerance else "")
        ax.text(0.02, 0.98, f"step {self._steps}, distance {d:.2f}{status}", transform=ax.transAxes,
                ha="left", va="top", fontsize=max(6, self.render_size // 45), color=OKABE_ITO["black"])
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])

    def close(self) -> None:
        """Release the rendering figure."""
        self._fig = None


def register_envs() -> None:
    """Register `surereach/PlanarReach-v0` with Gymnasium (idempotent)."""
    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="surereach.env:PlanarReachEnv")


register_envs()
