"""A Gymnasium environment over any arm: `surereach/PlanarReach-v0` (the planar arm by
default) and `surereach/Reach-v0` (the same task; give it an arm, e.g. ``arm=surereach.arms.pusher()``).

Importing this module registers the environments, so after ``import surereach.env``::

    import gymnasium as gym
    env = gym.make("surereach/PlanarReach-v0", render_mode="rgb_array")
    env3 = gym.make("surereach/Reach-v0", arm=surereach.arms.pusher())

and, without that import, ``gym.make("surereach.env:surereach/PlanarReach-v0")``. The
package also declares a ``gymnasium.envs`` entry point (name ``surereach``, value
``surereach.env:register_envs``): Gymnasium 0.26 to 0.29 call it on ``import gymnasium``;
Gymnasium 1.0 removed that plugin mechanism, so there the import (or the ``module:id``
form) is what registers it.

The task (one episode): the arm starts in a posture and its hand should reach a target.

- **Observation** (float32): the joint angles (n_joints, within the joint limits; a
  continuous joint's unbounded), the hand position (dim: 2 for a planar arm, 3 in 3-D) and
  the target position (dim), each coordinate within reach of the arm's base.
  :meth:`ReachEnv.split` takes one apart.
- **Action** (float32 in [-1, 1] per joint): a motor command as a fraction of the arm's
  maximum step, so the joint-angle change is ``action * arm.max_step`` (clipped to
  [-1, 1] first). The arm executes it as the simulator does (`Arm.step`): motor
  noise is added (drawn from ``self.np_random``), the change is clipped to the maximum
  step and the posture to the joint limits.
- **Reward**: minus the distance from the hand to the target after the step.
- **Termination**: the hand is within ``tolerance`` (default 0.2, ReachParams'
  tolerance) of the target (``info["is_success"]``), or a movement ran into an obstacle.
- **Truncation**: after ``max_steps`` steps (default 200) the episode is truncated. The
  limit is the environment's own, so ``env.unwrapped`` truncates too; it is not also
  registered as ``max_episode_steps`` (that would add a second, independent limit).
- **Obstacles**: axis-aligned rectangles (x0, y0, x1, y1) of a planar arm, boxes
  (``Obstacle.box(lo, hi)``, or (x0, y0, z0, x1, y1, z1)) in 3-D, or :class:`surereach.Obstacle`,
  given to the constructor (every episode) or per episode through
  ``reset(options={"obstacles": [...]})``. As in the reaching simulator
  (`surereach.control`), a movement that would make any segment of the arm meet an
  obstacle is **refused**: the arm stays where it was, the episode ends
  (``terminated=True``, ``info["collision"] = True``) and no observed posture ever
  touches an obstacle. So that crashing is never a way to stop collecting negative
  rewards, the reward of that last step is, by default, what the agent would have
  collected by standing still until the step limit: ``-distance * (steps left + 1)``;
  pass ``collision_penalty=c`` for ``-distance - c`` instead.
- **Reset options**: ``"target"`` (x, y; x, y, z in 3-D) inside the reach; ``"start"`` a start posture
  within the joint limits; ``"obstacles"`` as above (for this episode only; ``[]`` for
  none). What is not given is drawn from ``self.np_random``: a start posture uniform
  within the joint limits and a target that is the hand of another uniform posture,
  farther than the tolerance from the start hand; with obstacles, both postures are
  redrawn until no segment touches one.
- **Rendering**: ``render_mode="rgb_array"`` returns an (H, W, 3) uint8 image of the
  arm, its hand trace this episode, the target with its tolerance circle and the
  obstacles (Okabe-Ito colours; Matplotlib's Agg canvas; an arm in 3-D in a 3-D view).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.core import Env
from gymnasium.envs.registration import register, registry

from .arms import Arm, PlanarArm
from .arms.kinematics import arm_hits, arm_points
from .errors import SurereachError
from .geometry import distances
from .params import TOLERANCE
from .simulator import plant_move
from .validation import Interval, check_int

__all__ = ["ReachEnv", "PlanarReachEnv", "ENV_ID", "ENV_ID_ANY", "register_envs"]

ENV_ID = "surereach/PlanarReach-v0"
ENV_ID_ANY = "surereach/Reach-v0"


class ReachEnv(Env):
    """Reach a hand target with an arm (see the module docstring for the task).

    Parameters
    ----------
    arm : Arm, optional
        The arm (default ``PlanarArm()``: the calibrated default arm; any
        :class:`surereach.arms.Arm`, e.g. ``surereach.arms.pusher()``).
    tolerance : float
        The episode terminates when the hand is this close to the target (default 0.2).
    max_steps : int
        The episode is truncated after this many steps (default 200).
    obstacles : list of Obstacle, (x0, y0, x1, y1) or (x0, y0, z0, x1, y1, z1)
        Obstacles of every episode (reset options override them for one episode).
    collision_penalty : float, optional
        Reward of a refused movement is ``-distance - collision_penalty``; the default
        None makes it ``-distance * (steps left + 1)``.
    render_mode : None or "rgb_array"
    render_size : int
        Width and height of a rendered frame in pixels (default 400).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, arm: Arm | None = None, tolerance: float = TOLERANCE, max_steps: int = 200,
                 obstacles=(), collision_penalty: float | None = None, render_mode: str | None = None,
                 render_size: int = 400) -> None:
        if arm is None:
            arm = PlanarArm()
        if not isinstance(arm, Arm):
            raise SurereachError(f"arm must be an arm (surereach.PlanarArm, surereach.arms.SerialArm, ...), "
                                 f"got {type(arm).__name__}")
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
        self.default_obstacles = arm.obstacles(obstacles)

        nj, dim = arm.n_joints, arm.dim
        self._spec = arm.spec()
        self._max_step = self._spec.max_step
        r, base = arm.reach, np.tile(arm.base, 2)
        low = np.concatenate([self._spec.lo, base - r]).astype(np.float32)
        high = np.concatenate([self._spec.hi, base + r]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(nj,), dtype=np.float32)

        self._q = np.zeros(nj)
        self._qp = np.zeros(nj)
        self._pts = np.zeros((arm.n_points, dim))
        self._noise = np.zeros(nj)
        self._target = np.zeros(dim)
        self._rects = self.default_obstacles
        self._steps = 0
        self._trace: list[np.ndarray] = []
        self._collided = False
        self._fig = None

    # -- layout of an observation ---------------------------------------------------------
    def split(self, obs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(joint angles, hand position, target position) of an observation."""
        obs = np.asarray(obs)
        nj, dim = self.arm.n_joints, self.arm.dim
        return obs[..., :nj], obs[..., nj:nj + dim], obs[..., nj + dim:nj + 2 * dim]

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
        """This episode's obstacles as an (n, 2 dim) array (x0, y0, x1, y1; lo, hi in 3-D)."""
        return self._rects.copy()

    # -- the episode ------------------------------------------------------------------------
    def _hand_distance(self) -> float:
        return float(distances(self._pts[-1], self._target))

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
        r, base, d = self._rects, self.arm.base, self.arm.dim
        if r.shape[0] and np.any(np.all((r[:, :d] <= base) & (r[:, d:] >= base), axis=1)):
            at = "(" + ", ".join(f"{v:g}" for v in base) + ")"
            raise SurereachError(f"an obstacle covers the arm's base {at}, so it touches every posture: "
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
        self._rects = (self.arm.obstacles(options["obstacles"]) if options.get("obstacles") is not None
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
            t = self.arm.check_target(options["target"])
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
        if not self.arm.in_plane:
            self._draw_3d(fig)
            fig.canvas.draw()
            return np.ascontiguousarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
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

    def _draw_3d(self, fig) -> None:
        """The arm in 3-D: a perspective of base, points and hand trace, the target, the boxes."""
        from .plots import OKABE_ITO, draw_boxes
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0), projection="3d")
        base, r = self.arm.base, self.arm.reach
        for k, set_lim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            set_lim(base[k] - r, base[k] + r)
        ax.set_box_aspect((1, 1, 1))
        draw_boxes(ax, self._rects)
        ax.scatter(*self._target, color=OKABE_ITO["vermillion"], s=40, depthshade=False)
        trace = np.array(self._trace)
        ax.plot(trace[:, 0], trace[:, 1], trace[:, 2], "-", color=OKABE_ITO["black"], lw=1.0)
        chain = np.vstack([base, self._pts])
        colour = OKABE_ITO["orange"] if self._collided else OKABE_ITO["blue"]
        ax.plot(chain[:, 0], chain[:, 1], chain[:, 2], "-o", color=colour, lw=3, ms=4)
        d = self._hand_distance()
        status = (" - movement refused: obstacle" if self._collided
                  else " - reached" if d <= self.tolerance else "")
        ax.text2D(0.02, 0.98, f"step {self._steps}, distance {d:.3f}{status}", transform=ax.transAxes,
                  ha="left", va="top", fontsize=max(6, self.render_size // 45), color=OKABE_ITO["black"])

    def close(self) -> None:
        """Release the rendering figure."""
        self._fig = None


PlanarReachEnv = ReachEnv
"""The name of 0.2 (the environment then knew planar arms only)."""


def register_envs() -> None:
    """Register `surereach/PlanarReach-v0` and `surereach/Reach-v0` with Gymnasium (idempotent)."""
    for env_id in (ENV_ID, ENV_ID_ANY):
        if env_id not in registry:
            register(id=env_id, entry_point="surereach.env:ReachEnv")


register_envs()
