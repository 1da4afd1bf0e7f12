"""The modular body model (the paper's outlook, MMF): posture modules of at most three joints,
limb frame spaces, and reaching through them.

One posture space grows hyper-exponentially with the joints (7 planar joints: about 78,000
posture nodes after 500,000 steps). Here the chain is split into joint groups of at most
three joints (`resolve_groups`); each module m learns, from the same babbling,

- a posture TGNG P_m of its own joints (threshold theta_P sqrt(k / n) for k of n joints),
- a limb frame TGNG L_m: where its limb ends, in the frame of the limb before (module 1: the
  base's), as (x, y, lever_m * phi): the end point of its last segment and that segment's
  direction, sensed from the arm's points, the angle scaled by the reach left beyond it
  (lever_m), so a frame node spans about as much of the hand's space in each coordinate
  (the last module: its end is the hand, (x, y) only),
- a Hebbian mapping between P_m and L_m (Eq. 3 with its traces, Eq. 4), as the paper maps
  posture and hand space;

and, for a chain of three modules, a global frame TGNG F of the second module's end
(x, y, lever * phi) that discretises the middle of the chain for planning.

Reaching (`ModularBodyModel.run_trials`) is the paper's controller run in every module at once. A location
target H makes a goal of the last module's frames that put the hand within the tolerance R of
H, given the frame its limb starts from (frames compose: f (+) l, a rotation and a shift);
the middle module's frames are goals as far as the last module can then reach H; the first
module's as far as the two others can. Each frame goal is weighted by the discounted distance
(gamma ** hops) the modules after it have to travel in their own graphs from their current
nodes, so the first module prefers the postures that leave the others least to do (the
paper's redundancy resolution, Sec. 2.2, over the chain). A frame goal activates the posture
nodes mapped to it (Eq. 1, per mode), the activity spreads over each module's graph (Eq. 2),
and each module moves toward its most active neighbour by the edge's motor code with the
distance-based transitions (or NNEM's); a module at its most active node holds. The distal
modules' goals are recomputed after every movement from the sensed frames of the limbs before
them, the first module's whenever a module's current node changes. The trial ends when the
hand is within tolerance ("reached"), when every module holds ("stuck"), or at the step cap.

Planar chains (surereach.PlanarArm) only for now: a limb frame in 3-D has six dimensions
(position and orientation), more than a module's space may hold.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable, NamedTuple

import numba as nb
import numpy as np

from . import model_file
from .arms import Arm, PlanarArm, arm_from_dict
from .arms.kinematics import arm_step, forward_one, standard_normal
from .errors import SurereachError
from .exploration import babbler
from .forward import ForwardModel
from .dls import damped_solve
from .geometry import scale_to_step, wrap_angles
from .mapping import ActivityTrace, HebbianMapping
from .parallel import resolve_threads
from .params import LearningParams, ReachParams, check_mode
from .controllers.graph import most_active_neighbour
from .planning import MODE_CODES, dijkstra_block, propagate
from .tgng import TGNG
from .validation import check_int

__all__ = ["MAX_GROUP", "auto_groups", "resolve_groups", "ModularBodyModel", "limb_frames", "local_frames",
           "compose_frames"]

MAX_GROUP = 3
"""At most this many joints per posture module (MMF: spaces of at most three dimensions)."""
MAX_MODULES = 3
"""The reaching kernels plan over chains of up to three modules (nine joints)."""
FRAME_SPACING = 0.5
"""The global frame space's threshold is this times theta_L scaled to its limb's reach: the
middle frame is only a discretisation for planning, finer than the limb spaces. Ours."""
CHUNK = 20_000


def auto_groups(n_joints: int) -> tuple[tuple[int, ...], ...]:
    """The "auto" grouping: base to hand, as few groups of at most three joints as the chain
    needs (ceil(n / 3)), as even as possible, the larger groups nearer the base: 3 -> (3),
    4 -> (2, 2), 5 -> (3, 2), 6 -> (3, 3), 7 -> (3, 2, 2), 8 -> (3, 3, 2), 9 -> (3, 3, 3)."""
    n = check_int("n_joints", n_joints, 1)
    k = -(-n // MAX_GROUP)
    sizes = [n // k + (1 if i < n % k else 0) for i in range(k)]
    out, j = [], 0
    for s in sizes:
        out.append(tuple(range(j, j + s)))
        j += s
    return tuple(out)


def resolve_groups(spec, arm: Arm) -> tuple[tuple[int, ...], ...] | None:
    """LearningParams.posture_modules for `arm`: None for one posture space (also for a single
    group of every joint), else the groups, checked: contiguous runs of the chain, base to
    hand, covering every joint once, at most MAX_GROUP joints each."""
    if spec is None:
        return None
    n = arm.n_joints
    groups = auto_groups(n) if spec == "auto" else tuple(tuple(g) for g in spec)
    flat = [j for g in groups for j in g]
    if sorted(flat) != list(range(n)) or len(flat) != n:
        raise SurereachError(f"posture_modules must cover each of the arm's {n} joints (0 to {n - 1}) exactly "
                             f"once, got {[list(g) for g in groups]}")
    if flat != list(range(n)) or any(list(g) != list(range(g[0], g[0] + len(g))) for g in groups):
        raise SurereachError(f"posture_modules must be runs of neighbouring joints, base to hand (a limb is a "
                             f"run of the chain), got {[list(g) for g in groups]}")
    big = [list(g) for g in groups if len(g) > MAX_GROUP]
    if big:
        raise SurereachError(f"a posture module holds at most {MAX_GROUP} joints (spaces of at most three "
                             f"dimensions), got {big[0]}")
    if len(groups) == 1:
        return None
    if not isinstance(arm, PlanarArm):
        raise SurereachError(f"posture modules need a planar chain (surereach.PlanarArm) for now, got a "
                             f"{arm.kind} arm: a limb's frame in 3-D has six dimensions (position and "
                             f"orientation), more than a module's space may hold")
    if len(groups) > MAX_MODULES:
        raise SurereachError(f"reaching plans over at most {MAX_MODULES} posture modules "
                             f"({MAX_MODULES * MAX_GROUP} joints), got {len(groups)}")
    return groups


# -- limb frames (plain NumPy: learning reads them in chunks) ---------------------------------

def limb_frames(points: np.ndarray, ends) -> np.ndarray:
    """The global frame (x, y, phi) of each limb's end (..., len(ends), 3): the point ending
    segment j = ends[m] and that segment's direction, from the arm's points (..., n, 2)."""
    p = np.asarray(points, np.float64)
    ends = np.asarray(ends, np.int64)
    pos = p[..., ends, :]
    prev = np.where((ends > 0)[:, None], p[..., np.maximum(ends - 1, 0), :], 0.0)
    d = pos - prev
    return np.concatenate([pos, np.arctan2(d[..., 1], d[..., 0])[..., None]], axis=-1)


def local_frames(frames: np.ndarray, levers) -> list[np.ndarray]:
    """Each limb's frame in the frame of the limb before (the first: the base's), as its
    frame space holds it: (x, y, lever * phi), the last limb (x, y). frames: (T, M, 3)."""
    M = frames.shape[1]
    out = []
    for m in range(M):
        f = frames[:, m]
        ref = np.zeros_like(f) if m == 0 else frames[:, m - 1]
        d = f[:, :2] - ref[:, :2]
        c, s = np.cos(ref[:, 2]), np.sin(ref[:, 2])
        x = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
        if m < M - 1:
            x = np.concatenate([x, (wrap_angles(f[:, 2] - ref[:, 2]) * levers[m])[:, None]], axis=1)
        out.append(np.ascontiguousarray(x))
    return out


def compose_frames(frame: np.ndarray, local: np.ndarray, lever: float) -> np.ndarray:
    """A frame (..., 3: x, y, phi) composed with local frames (..., 2 or 3: x, y, lever * phi):
    where the next limb ends, (..., 3) (phi 0 for a local frame without angle)."""
    c, s = np.cos(frame[..., 2]), np.sin(frame[..., 2])
    x = frame[..., 0] + c * local[..., 0] - s * local[..., 1]
    y = frame[..., 1] + s * local[..., 0] + c * local[..., 1]
    phi = frame[..., 2] + (local[..., 2] / lever if local.shape[-1] == 3 else 0.0)
    return np.stack([x, y, phi], axis=-1)


class _Module:
    """One posture module's learned state: its posture TGNG, limb frame TGNG, mapping, traces."""

    def __init__(self, arm: Arm, joints: tuple[int, ...], lever: float, own: float, last: bool,
                 p: LearningParams) -> None:
        self.joints = np.array(joints, np.int64)
        self.lever = lever
        k, n = len(joints), arm.n_joints
        self.theta_p = p.theta_p * math.sqrt(k / n)
        self.theta_l = p.theta_l * own / arm.reach
        bounds = [[-own, own], [-own, own]] + ([] if last else [[-math.pi * lever, math.pi * lever]])
        self.posture = TGNG(k, self.theta_p, p.eps_p, arm.joint_limits[self.joints], k)
        self.frame = TGNG(len(bounds), self.theta_l, p.eps_l, np.array(bounds), k)
        self.mapping = HebbianMapping(p.alpha, p.alpha_decay, p.decay_count, p.weight_floor, p.max_weights,
                                      recovery=p.alpha_recovery)
        self.trace = ActivityTrace(p.lam, p.trace_cutoff, p.trace_length)
        self.frame_trace = ActivityTrace(p.lam, p.trace_cutoff, p.trace_length)
        self.location_activity = p.location_activity
        self.forward = ForwardModel(k, 1, len(bounds))
        """Per posture node, the statistics of its samples' limb frames: the module's local forward model."""

    def learn(self, q: np.ndarray, local: np.ndarray, cmd: np.ndarray) -> None:
        c = np.ascontiguousarray(cmd[:, self.joints])
        wp = self.posture.partial_fit(np.ascontiguousarray(q[:, self.joints]), c)
        trace = self.trace.run(wp)
        wl = self.frame.partial_fit(local, c)
        if self.location_activity == "winner":
            loc = wl.astype(np.int64)[:, None], np.ones((wl.shape[0], 1)), np.ones(wl.shape[0], np.int64)
        else:
            loc = self.frame_trace.run(wl)
        self.mapping.ensure_rows(self.posture.n_nodes)
        self.mapping.update(trace, loc, wp)
        x = local
        if x.shape[1] == 3:
            # a sensed direction wraps at +-pi: each sample's angle is taken the short way from
            # its node's mean so far, so a node astride the seam keeps a meaningful mean
            self.forward.ensure_rows(self.posture.n_nodes)
            known = self.forward.count[wp] > 0
            mean = self.forward.mean_x[wp, 2]
            x = local.copy()
            x[known, 2] = mean[known] + wrap_angles((x[known, 2] - mean[known]) / self.lever) * self.lever
        self.forward.update(wp, np.ascontiguousarray(q[:, self.joints]), np.ascontiguousarray(x[:, None, :]), c)

    def reset_succession(self) -> None:
        self.posture.reset_succession()
        self.frame.reset_succession()
        self.trace.reset()
        self.frame_trace.reset()


def _mapping_summary(mod: _Module) -> dict:
    n_p, n_l, nnz = mod.posture.n_nodes, mod.frame.n_nodes, mod.mapping.nnz
    return {"weights": nnz, "density": nnz / max(n_p * n_l, 1), "mean_weights_per_posture_node": round(nnz / max(n_p, 1), 3),
            "mean_weights_per_location_node": round(nnz / max(n_l, 1), 3)}


class ModularBodyModel:
    """A body model of posture modules (see the module docstring); built by
    :func:`surereach.learn` when LearningParams.posture_modules names modules.

    Attributes
    ----------
    arm, params, seed, steps : as :class:`surereach.BodyModel`'s
    groups : tuple of tuples, each module's joints, base to hand
    modules : the modules' networks: ``modules[m].posture``, ``.frame`` (TGNGs), ``.mapping``
    frame_net : TGNG or None, the middle limb's global frame space (three modules)
    """

    modular = True

    def __init__(self, arm: Arm | None = None, params: LearningParams | None = None, seed: int = 0) -> None:
        if arm is not None and not isinstance(arm, Arm):
            raise SurereachError(f"arm must be an arm (surereach.PlanarArm, ...), got {type(arm).__name__}")
        self.arm = arm if arm is not None else PlanarArm()
        self.params = params if params is not None else LearningParams(posture_modules="auto")
        groups = resolve_groups(self.params.posture_modules, self.arm)
        if groups is None:
            raise SurereachError("these posture_modules make one posture space: learn a surereach.BodyModel")
        if self.params.exploration != "random":
            raise SurereachError(f"posture modules learn from random babbling or recorded movements (learn_from) "
                                 f"for now, not from {self.params.exploration!r} exploration")
        self.seed = check_int("seed", seed)
        self.steps = 0
        self.learning_to: int | None = None
        """For a model loaded from a checkpoint: the total steps its learning was to reach."""
        self.groups = groups
        L = self.arm.lengths
        self.ends = np.array([g[-1] for g in groups], np.int64)
        self.levers = np.array([float(L[j + 1:].sum()) for j in self.ends])
        M, p = len(groups), self.params
        self.modules = [_Module(self.arm, g, float(self.levers[m]), float(L[g[0]:g[-1] + 1].sum()), m == M - 1, p)
                        for m, g in enumerate(groups)]
        self.frame_net = None
        if M == 3:
            r = float(L[: self.ends[1] + 1].sum())
            lev = float(self.levers[1])
            self.frame_net = TGNG(3, FRAME_SPACING * p.theta_l * r / self.arm.reach, p.eps_l,
                                  np.array([[-r, r], [-r, r], [-math.pi * lev, math.pi * lev]]), self.arm.n_joints)
        self._babbler = babbler(self.arm, p, self.seed)
        self._arrays_cache = None
        self._last_logged: np.ndarray | None = None

    # -- size ---------------------------------------------------------------------------
    @property
    def posture_nodes(self) -> int:
        """Posture nodes over every module."""
        return sum(m.posture.n_nodes for m in self.modules)

    @property
    def posture_net(self):
        raise SurereachError("a modular body model has no single posture network: this needs a model of one "
                             "posture space (LearningParams(posture_modules=None)); a modular model reaches with "
                             "model.reach, reach_posture, surereach.run_batch and surereach.evaluate")

    # -- learning -----------------------------------------------------------------------
    def learn_more(self, steps: int, progress: bool | Callable[[int], None] = False, checkpoint=None,
                   checkpoint_every: int | None = None, threads: int | None = None) -> "ModularBodyModel":
        """Continue learning for `steps` more babbling steps (the same babbling as a single-space
        model of the same seed); progress, checkpoints and threads as
        :meth:`surereach.BodyModel.learn_more`'s."""
        steps = check_int("steps", steps)
        if checkpoint is not None:
            check_int("checkpoint_every", checkpoint_every, 1, "a positive number of steps")
            directory = Path(checkpoint).parent
            if not directory.is_dir():
                raise SurereachError(f"cannot write checkpoint {checkpoint}: directory {directory} does not exist")
        threads = resolve_threads(threads, len(self.modules))
        bar = None
        if progress is True:
            from tqdm.auto import tqdm
            bar = tqdm(total=steps, unit="step", unit_scale=True, desc="learning", leave=False)
        end = self.steps + steps
        pool = ThreadPoolExecutor(threads, thread_name_prefix="surereach-learn") if threads > 1 and steps else None
        try:
            while self.steps < end:
                n = min(CHUNK, end - self.steps)
                if checkpoint is not None:
                    n = min(n, checkpoint_every - self.steps % checkpoint_every)
                q, cmd = self._babbler.run(n)
                self._learn_steps(q, self.arm.forward(q), cmd, pool)
                if checkpoint is not None and self.steps % checkpoint_every == 0:
                    self.save(checkpoint, learning_to=end)
                if bar is not None:
                    bar.update(n)
                elif callable(progress):
                    progress(n)
        finally:
            if pool is not None:
                pool.shutdown()
            if bar is not None:
                bar.close()
        return self

    def learn_from(self, postures, points, commands=None, starts=None, threads: int | None = None):
        """Learn from recorded movements, as :meth:`surereach.BodyModel.learn_from` does."""
        q, x, cmd, new = self.arm.check_recording(postures, points, commands, starts, self._last_logged)
        T = q.shape[0]
        cuts = np.unique(np.r_[0, np.flatnonzero(new), T])
        threads = resolve_threads(threads, len(self.modules))
        pool = ThreadPoolExecutor(threads, thread_name_prefix="surereach-learn") if threads > 1 and T else None
        try:
            for s, e in zip(cuts[:-1], cuts[1:]):
                if new[s]:
                    for mod in self.modules:
                        mod.reset_succession()
                    if self.frame_net is not None:
                        self.frame_net.reset_succession()
                for a in range(s, e, CHUNK):
                    b = min(a + CHUNK, e)
                    self._learn_steps(q[a:b], x[a:b], np.ascontiguousarray(cmd[a:b]), pool)
        finally:
            if pool is not None:
                pool.shutdown()
        if T:
            self._last_logged = q[-1].copy()
        return self

    def _learn_steps(self, q, points, cmd, pool) -> None:
        self._arrays_cache = None
        frames = limb_frames(points, self.ends)
        local = local_frames(frames, self.levers)
        jobs = [(mod.learn, q, local[m], cmd) for m, mod in enumerate(self.modules)]
        if self.frame_net is not None:
            g = frames[:, 1].copy()
            g[:, 2] = wrap_angles(g[:, 2]) * self.levers[1]
            jobs.append((self.frame_net.partial_fit, np.ascontiguousarray(g), cmd))
        if pool is None:
            for f, *args in jobs:
                f(*args)
        else:     # each job touches its own networks only
            for fut in [pool.submit(f, *args) for f, *args in jobs]:
                fut.result()
        self.steps += q.shape[0]

    # -- reaching -------------------------------------------------------------------------
    def kernel_arrays(self) -> "ModuleArrays":
        """The modules as the reaching kernels read them (built once per learning state)."""
        if self._arrays_cache is None:
            if any(m.posture.n_nodes == 0 for m in self.modules):
                raise SurereachError("the model has not learned anything yet: call learn_more(steps) first")
            self._arrays_cache = _kernel_arrays(self)
        return self._arrays_cache

    def reach(self, start_posture, target, mode: str = "STD", obstacles=(), params=None, seed: int = 0,
              constraints=()):
        """Reach for a hand location target; returns a :class:`surereach.Trajectory`."""
        from .control import reach
        return reach(self, start_posture, target, mode, obstacles, params, seed, constraints)

    def reach_posture(self, start_posture, goal_posture, mode: str = "STD", obstacles=(), params=None,
                      seed: int = 0, constraints=()):
        """Move to a goal posture (each module to its joints' part of it); returns a Trajectory."""
        from .control import reach_posture
        return reach_posture(self, start_posture, goal_posture, mode, obstacles, params, seed, constraints)

    def run_trials(self, starts, goals, goal_kind: str, mode: str, obstacles, params, seeds, threads=None,
                   constraints=()) -> dict:
        """What surereach.control.run_batch returns, for this model (trial t's noise seeded by seeds[t])."""
        return _run_trials(self, starts, goals, goal_kind, mode, obstacles, params, seeds, threads, constraints)

    def trial(self, start, goal, goal_kind: str, mode: str, obstacles, params, seed: int, constraints=()):
        """One recorded trial (what surereach.control.reach makes a Trajectory of): postures, hands,
        reason code, steps, path length, straight-line distance, fallback, the checked goal."""
        return _trial(self, start, goal, goal_kind, mode, obstacles, params, seed, constraints)

    def predict(self, postures) -> np.ndarray:
        """Where the modules' local forward models put each limb's end (..., n_modules, 2), base
        to hand (the hand last), for postures (..., n_joints): in each module the local linear
        model (fitted slopes) of the posture node nearest its joints gives the limb's frame in
        the limb before's (MMF's local kinematic mappings), and the frames compose base to hand.
        Learned data only."""
        q = self.arm.check_postures(postures, "postures")
        flat = np.ascontiguousarray(q.reshape(-1, self.arm.n_joints))
        if self.posture_nodes == 0:
            raise SurereachError("the model has not learned anything yet: call learn_more(steps) first")
        out = np.empty((flat.shape[0], len(self.modules), 2))
        frame = None
        for m, mod in enumerate(self.modules):
            lm = mod.forward.local_models("fit")
            qm = np.ascontiguousarray(flat[:, mod.joints])
            c, _ = mod.posture.nearest(qm)
            local = lm.mean_x[c] + np.einsum("nrj,nj->nr", lm.jac[c], qm - lm.mean_q[c])
            local[~lm.known[c]] = np.nan
            if m == 0:
                frame = local.copy()
                frame[:, 2] /= self.levers[0]
            else:
                frame = compose_frames(frame, local, float(self.levers[m]) if local.shape[1] == 3 else 1.0)
            out[:, m] = frame[:, :2]
        return out.reshape(q.shape[:-1] + (len(self.modules), 2))

    def policy(self, *args, **kwargs):
        raise SurereachError("the Gymnasium policy reads one posture space for now: learn the model with "
                             "posture_modules=None to use it")

    # -- description and persistence ---------------------------------------------------------
    def summary(self) -> dict:
        """Arm, parameters, each module's network sizes, as plain data."""
        nets = {}
        for m, mod in enumerate(self.modules):
            nets[f"module{m}:posture"] = mod.posture
            nets[f"module{m}:frame"] = mod.frame
        if self.frame_net is not None:
            nets["frame:middle"] = self.frame_net
        return {"format_version": model_file.FORMAT_VERSION, "steps": self.steps, "seed": self.seed,
                "arm": self.arm.to_dict(), "params": self.params.to_dict(), "groups": [list(g) for g in self.groups],
                "posture_nodes": self.posture_nodes,
                "networks": {k: {"nodes": v.n_nodes, "edges": v.n_edges,
                                 "mean_out_degree": round(v.n_edges / max(v.n_nodes, 1), 3)} for k, v in nets.items()},
                "mappings": {f"module{m}": _mapping_summary(mod) for m, mod in enumerate(self.modules)}}

    def __repr__(self) -> str:
        sizes = "+".join(str(m.posture.n_nodes) for m in self.modules)
        return (f"ModularBodyModel(steps={self.steps}, groups={[list(g) for g in self.groups]}, "
                f"posture nodes={sizes}, arm={self.arm!r})")

    def _arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for m, mod in enumerate(self.modules):
            for prefix, obj in (("posture", mod.posture), ("frame", mod.frame)):
                for k, v in obj.to_arrays().items():
                    out[f"module{m}/{prefix}/{k}"] = v
            for k, v in mod.mapping.to_arrays().items():
                out[f"module{m}/mapping/{k}"] = v
            for k, v in mod.forward.to_arrays().items():
                out[f"module{m}/forward/{k}"] = v
            for prefix, tr in (("trace", mod.trace), ("frame_trace", mod.frame_trace)):
                for k, v in tr.state().items():
                    out[f"module{m}/{prefix}/{k}"] = v
        if self.frame_net is not None:
            for k, v in self.frame_net.to_arrays().items():
                out[f"middle/{k}"] = v
        for k, v in self._babbler.state().items():
            out[f"babbler/{k}"] = v
        return out

    def _meta(self) -> dict:
        return {"format": model_file.FORMAT_NAME, "version": model_file.FORMAT_VERSION, "steps": self.steps,
                "seed": self.seed, "arm": self.arm.to_dict(), "params": self.params.stored(),
                "groups": [list(g) for g in self.groups]}

    def fingerprint(self) -> str:
        """SHA-256 of the whole learned state, parameters and arm."""
        return model_file.checksum(self._arrays(), self._meta())

    def save(self, path, learning_to: int | None = None, overwrite: bool = True) -> Path:
        """Write the model to a versioned .npz (atomically), as :meth:`surereach.BodyModel.save`."""
        meta = self._meta()
        if learning_to is not None:
            meta["learning_to"] = check_int("learning_to", learning_to, self.steps)
        return model_file.write(path, self._arrays(), meta, overwrite)

    @classmethod
    def from_file(cls, arrays: dict, meta: dict) -> "ModularBodyModel":
        """The model of a file's arrays and metadata (read by surereach.BodyModel.load)."""
        model = cls(arm_from_dict(meta["arm"]), LearningParams.from_dict(meta["params"]), seed=meta["seed"])
        if [list(g) for g in model.groups] != meta["groups"]:
            raise SurereachError("its groups do not follow from its parameters")
        sub = lambda prefix: {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}
        for m, mod in enumerate(model.modules):
            k = mod.joints.size
            mod.posture = TGNG.from_arrays(sub(f"module{m}/posture/"), k, mod.theta_p, model.params.eps_p,
                                           model.arm.joint_limits[mod.joints], k)
            f = mod.frame
            mod.frame = TGNG.from_arrays(sub(f"module{m}/frame/"), f.dim, f.theta, f.eps, f.bounds, k)
            mod.mapping.set_arrays(sub(f"module{m}/mapping/"), mod.frame.n_nodes)
            if mod.mapping.n_posture != mod.posture.n_nodes:
                raise SurereachError(f"module {m}'s mapping and posture network disagree in size")
            mod.forward.set_arrays(sub(f"module{m}/forward/"), mod.posture.n_nodes)
            mod.trace.set_state(sub(f"module{m}/trace/"))
            mod.frame_trace.set_state(sub(f"module{m}/frame_trace/"))
        if model.frame_net is not None:
            f = model.frame_net
            model.frame_net = TGNG.from_arrays(sub("middle/"), 3, f.theta, f.eps, f.bounds, model.arm.n_joints)
        model._babbler.set_state(sub("babbler/"))
        model.steps = check_int("steps", meta["steps"])
        if meta.get("learning_to") is not None:
            model.learning_to = check_int("learning_to", meta["learning_to"], model.steps)
        return model


# -- the reaching kernels ----------------------------------------------------------------------

class ModuleArrays(NamedTuple):
    """Every module's graph, frame space and mapping in flat arrays (module m's posture nodes
    are p_off[m]:p_off[m + 1] of one disjoint graph, its frame nodes l_off[m]:l_off[m + 1])."""

    n_mod: int
    joints: np.ndarray
    """(M, 3) each module's joint indices, -1 beyond its size."""
    n_j: np.ndarray
    p_off: np.ndarray
    nodes: np.ndarray
    """(posture nodes, 3) each module's node positions, zero beyond its joints."""
    out_indptr: np.ndarray
    out_dst: np.ndarray
    out_code: np.ndarray
    """(edges, 3) each edge's mean motor code (its module's joints)."""
    out_len: np.ndarray
    in_indptr: np.ndarray
    in_src: np.ndarray
    l_off: np.ndarray
    frames: np.ndarray
    """(frame nodes, 3) the limb frame nodes (x, y, lever * phi; the last module's angle 0)."""
    col_indptr: np.ndarray
    """Each frame node's mapping column: posture nodes col_post[...] (global), weights col_w."""
    col_post: np.ndarray
    col_w: np.ndarray
    levers: np.ndarray
    ends: np.ndarray
    middle: np.ndarray
    """(nodes, 3) the middle limb's global frame nodes (three modules; else empty)."""
    table_indptr: np.ndarray
    """The compositions of a first-module frame node l0 with a middle-module frame node j,
    grouped by the middle global frame node nearest the result (three modules): those of
    node f are table_l0[table_indptr[f]:table_indptr[f + 1]], table_j[...] (j counted
    within the middle module)."""
    table_l0: np.ndarray
    table_j: np.ndarray
    last_by_radius: np.ndarray
    """The last module's frame nodes (global ids) by their distance from the limb's start."""
    last_radius: np.ndarray
    """Those distances, ascending: a node can put the hand within R of a goal d away only if
    its distance is within R of d (the triangle inequality), which bounds the search."""
    fw_q: np.ndarray
    """(posture nodes, 3) each node's local forward model: its samples' mean joint angles,"""
    fw_x: np.ndarray
    """(posture nodes, 3) their mean limb frame (x, y, lever * phi; the last module's angle 0),"""
    fw_jac: np.ndarray
    """(posture nodes, 3, 3) and the fitted slopes d frame / d joints (zero beyond the module);"""
    fw_known: np.ndarray
    """(posture nodes,) whether the node has samples."""


def _kernel_arrays(model: ModularBodyModel) -> ModuleArrays:
    mods = model.modules
    M = len(mods)
    p_off = np.zeros(M + 1, np.int64)
    l_off = np.zeros(M + 1, np.int64)
    for m, mod in enumerate(mods):
        p_off[m + 1] = p_off[m] + mod.posture.n_nodes
        l_off[m + 1] = l_off[m] + mod.frame.n_nodes
    joints = np.full((M, MAX_GROUP), -1, np.int64)
    nodes = np.zeros((p_off[-1], MAX_GROUP))
    frames = np.zeros((l_off[-1], 3))
    src, dst, code, length = [], [], [], []
    cols_ptr, cols_post, cols_w = [np.zeros(1, np.int64)], [], []
    for m, mod in enumerate(mods):
        k = mod.joints.size
        joints[m, :k] = mod.joints
        nodes[p_off[m]:p_off[m + 1], :k] = mod.posture.nodes
        fn = mod.frame.nodes
        frames[l_off[m]:l_off[m + 1], :fn.shape[1]] = fn
        e = mod.posture.edges.astype(np.int64)
        src.append(e[:, 0] + p_off[m])
        dst.append(e[:, 1] + p_off[m])
        c = np.zeros((e.shape[0], MAX_GROUP))
        c[:, :k] = mod.posture.motor_codes
        code.append(c)
        length.append(mod.posture.edge_lengths)
        indptr, post, w = mod.mapping.by_location(mod.frame.n_nodes)
        cols_ptr.append(indptr[1:] + cols_ptr[-1][-1])
        cols_post.append(post + p_off[m])
        cols_w.append(w)
    src, dst = np.concatenate(src), np.concatenate(dst)
    code, length = np.concatenate(code), np.concatenate(length)
    n = int(p_off[-1])
    order = np.lexsort((dst, src))
    out_indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=out_indptr[1:])
    order_in = np.lexsort((src, dst))
    in_indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(dst, minlength=n), out=in_indptr[1:])
    col_indptr = np.concatenate(cols_ptr).astype(np.int64)
    middle = np.zeros((0, 3))
    t_ptr, t_l0, t_j = np.zeros(1, np.int64), np.zeros(0, np.int32), np.zeros(0, np.int32)
    if model.frame_net is not None and model.frame_net.n_nodes:
        middle = model.frame_net.nodes.copy()
        first = mods[0].frame.nodes.copy()
        f = first.copy()
        f[:, 2] /= model.levers[0]
        comp = compose_frames(f[:, None, :], mods[1].frame.nodes[None, :, :], float(model.levers[1]))
        comp[..., 2] = wrap_angles(comp[..., 2]) * model.levers[1]
        idx, _ = model.frame_net.nearest(np.ascontiguousarray(comp.reshape(-1, 3)))
        by_node = np.argsort(idx, kind="stable")
        t_ptr = np.zeros(middle.shape[0] + 1, np.int64)
        np.cumsum(np.bincount(idx, minlength=middle.shape[0]), out=t_ptr[1:])
        n1 = mods[1].frame.n_nodes
        t_l0, t_j = (by_node // n1).astype(np.int32), (by_node % n1).astype(np.int32)
    fw_q, fw_x, fw_jac = np.zeros((p_off[-1], 3)), np.zeros((p_off[-1], 3)), np.zeros((p_off[-1], 3, 3))
    fw_known = np.zeros(p_off[-1], np.bool_)
    for m, mod in enumerate(mods):
        k, a, b = mod.joints.size, p_off[m], p_off[m + 1]
        lm = mod.forward.local_models("fit")
        d = lm.mean_x.shape[1]
        fw_q[a:b, :k] = lm.mean_q
        fw_x[a:b, :d] = lm.mean_x
        fw_jac[a:b, :d, :k] = lm.jac
        fw_known[a:b] = lm.known
    last = frames[l_off[M - 1]:l_off[M], :2]
    radius = np.hypot(last[:, 0], last[:, 1])
    by_radius = np.argsort(radius, kind="stable")
    return ModuleArrays(M, joints, np.array([m.joints.size for m in mods], np.int64), p_off, nodes, out_indptr,
                        np.ascontiguousarray(dst[order]), np.ascontiguousarray(code[order]),
                        np.ascontiguousarray(length[order]), in_indptr, np.ascontiguousarray(src[order_in]), l_off,
                        frames, col_indptr, np.concatenate(cols_post).astype(np.int64), np.concatenate(cols_w),
                        model.levers.astype(np.float64), model.ends, middle, t_ptr, t_l0, t_j,
                        (by_radius + l_off[M - 1]).astype(np.int64), radius[by_radius], fw_q, fw_x, fw_jac,
                        fw_known)


class ModularConfig(NamedTuple):
    """What the modular trial kernel reads of ReachParams and the mode."""

    activation: int
    """planning.Activation of the mode."""
    tau: float
    xi: float
    gamma: float
    tol: float
    nnem: bool
    inhibition: float
    inhibit_once: bool
    max_edge_steps: int
    distance_scale: float
    step_cap: int
    straight: bool
    """ReachParams.controller == "straight": straight hand paths from the composed forward models."""


READS = ("tau", "xi", "gamma", "tolerance", "posture_tolerance", "step_cap", "transition", "inhibition",
         "inhibition_rule", "max_edge_steps", "distance_scale")
"""The ReachParams fields the modular controllers read (the straight one: tolerance and step_cap);
any other must keep its default."""
DAMPING = 0.01
"""mu^2 of the straight controller's damped least squares over the composed model (as the single
space's controllers')."""
STALL = 20
"""The straight controller gives up ("stuck") after this many steps without coming nearer."""


def _config(params: ReachParams | None, mode: str) -> tuple[ModularConfig, ReachParams]:
    mode = check_mode(mode)
    if params is None:
        params = ReachParams()
    elif not isinstance(params, ReachParams):
        raise SurereachError(f"params must be a ReachParams, got {type(params).__name__}")
    if params.controller not in ("graph", "straight"):
        raise SurereachError(f"a modular body model reaches with the paper's controller (graph) or straight for now, "
                             f"not {params.controller!r}: the approach controller reads one posture graph")
    base = ReachParams(controller=params.controller)
    changed = [k for k, v in params.to_dict().items()
               if k not in READS and k not in ("controller", "controller_params") and v != base.to_dict().get(k)]
    own = params.controller_params
    changed += [f for f, v in own.to_dict().items() if f not in READS and v != type(own)().to_dict()[f]]
    if changed:
        raise SurereachError(f"the modular controller does not read {', '.join(sorted(changed))}; it reads "
                             f"{', '.join(READS)}")
    if params.controller == "straight":
        return ModularConfig(MODE_CODES[mode], params.tau, params.xi, params.gamma, params.tolerance, False, 0.5,
                             False, 20, 1.0, params.step_cap, True), params
    return ModularConfig(MODE_CODES[mode], params.tau, params.xi, params.gamma, params.tolerance,
                         mode == "NNEM" or params.transition == "nnem", params.inhibition,
                         params.inhibition_rule == "once", params.max_edge_steps, params.distance_scale,
                         params.step_cap, False), params


@nb.njit(cache=True, inline="always")
def _compose(fx, fy, fphi, ma, l, lever, out):
    """Frame (fx, fy, fphi) composed with frame node l of ma.frames (angle scaled by lever) into out."""
    c, s = math.cos(fphi), math.sin(fphi)
    lx, ly = ma.frames[l, 0], ma.frames[l, 1]
    out[0] = fx + c * lx - s * ly
    out[1] = fy + s * lx + c * ly
    out[2] = fphi + (ma.frames[l, 2] / lever if lever > 0.0 else 0.0)


@nb.njit(cache=True, inline="always")
def _hand_within(fx, fy, c, s, ma, goal, R, u, floor):
    """The most of u[l] over the last module's frame nodes l that put the hand within R of the
    goal from the frame at (fx, fy) turned by (c, s) = (cos, sin) of its angle, if more than
    floor (else floor); only the nodes whose distance from the frame is within R of the goal's
    are tested (no other can hit; the window is widened by a rounding margin)."""
    best = floor
    gx, gy = goal[0] - fx, goal[1] - fy
    r2 = R * R
    d = math.sqrt(gx * gx + gy * gy)
    slack = 1e-9 * (1.0 + d + R)
    a = np.searchsorted(ma.last_radius, d - R - slack)
    b = np.searchsorted(ma.last_radius, d + R + slack, side="right")
    for k in range(a, b):
        l = ma.last_by_radius[k]
        if u[l] <= best:
            continue
        lx, ly = ma.frames[l, 0], ma.frames[l, 1]
        dx = c * lx - s * ly - gx
        dy = s * lx + c * ly - gy
        if dx * dx + dy * dy <= r2:
            best = u[l]
    return best


@nb.njit(cache=True)
def column_values(ma, m, values, activation, tau, u):
    """u[l] for module m's frame nodes: the most of `values` over the posture nodes the frame
    node activates (Eq. 1's goal nodes in `activation`'s sense)."""
    for l in range(ma.l_off[m], ma.l_off[m + 1]):
        a, b = ma.col_indptr[l], ma.col_indptr[l + 1]
        best = 0.0
        hit = False
        for k in range(a, b):
            if activation == 2 or (activation == 0 and ma.col_w[k] >= tau) or (activation == 1 and k == a):
                hit = True
                best = max(best, values[ma.col_post[k]])
        if not hit and b > a:     # STD's fallback: the strongest
            best = values[ma.col_post[a]]
        u[l] = best


@nb.njit(cache=True)
def goal_activity(ma, m, lval, activation, tau, xi, a_ext):
    """Eq. 1 over module m: a_ext[p] = max over its frame nodes l of (1 + xi w[p, l]) lval[l],
    for the posture nodes each l activates. Returns whether STD fell back: no active frame
    node had a weight >= tau, so only the strongest weights made the goal."""
    for p in range(ma.p_off[m], ma.p_off[m + 1]):
        a_ext[p] = 0.0
    fell = False
    any_hit = False
    for l in range(ma.l_off[m], ma.l_off[m + 1]):
        v = lval[l]
        if v <= 0.0:
            continue
        a, b = ma.col_indptr[l], ma.col_indptr[l + 1]
        hit = False
        for k in range(a, b):
            if activation == 2 or (activation == 0 and ma.col_w[k] >= tau) or (activation == 1 and k == a):
                hit = True
                x = (1.0 + xi * ma.col_w[k]) * v
                if x > a_ext[ma.col_post[k]]:
                    a_ext[ma.col_post[k]] = x
        any_hit = any_hit or hit
        if not hit and b > a:
            fell = True
            x = (1.0 + xi * ma.col_w[a]) * v
            if x > a_ext[ma.col_post[a]]:
                a_ext[ma.col_post[a]] = x
    return fell and not any_hit


@nb.njit(cache=True)
def last_values(ma, fx, fy, fphi, goal, R, weights, lval):
    """lval over the last module's frame nodes: weights[l] where the frame (fx, fy, fphi) composed
    with l puts the hand within R of the goal, else 0."""
    m = ma.n_mod - 1
    c, s = math.cos(fphi), math.sin(fphi)
    gx, gy = goal[0] - fx, goal[1] - fy
    for l in range(ma.l_off[m], ma.l_off[m + 1]):
        lx, ly = ma.frames[l, 0], ma.frames[l, 1]
        dx = c * lx - s * ly - gx
        dy = s * lx + c * ly - gy
        lval[l] = weights[l] if dx * dx + dy * dy <= R * R else 0.0


@nb.njit(cache=True)
def middle_values(ma, fx, fy, fphi, goal, R, u, lval):
    """lval over the middle module's frame nodes (three modules): the most of u[l2] over the last
    module's frame nodes l2 that reach the goal from the frame composed with each l."""
    f1 = np.empty(3)
    for l in range(ma.l_off[1], ma.l_off[2]):
        _compose(fx, fy, fphi, ma, l, ma.levers[1], f1)
        lval[l] = _hand_within(f1[0], f1[1], math.cos(f1[2]), math.sin(f1[2]), ma, goal, R, u, 0.0)


@nb.njit(cache=True)
def middle_hits(ma, goal, R):
    """For three modules: the middle frame nodes from which some frame node of the last module
    puts the hand within R of the goal (`support`), and those last-module nodes of each
    (hit_l2[hit_ptr[i]:hit_ptr[i + 1]] for support[i]); a trial's goal fixes them, so its plans
    read them instead of composing again."""
    nf = ma.middle.shape[0]
    lev1 = ma.levers[1]
    reach2 = 0.0
    for l2 in range(ma.l_off[2], ma.l_off[3]):
        reach2 = max(reach2, ma.frames[l2, 0] ** 2 + ma.frames[l2, 1] ** 2)
    reach2 = (math.sqrt(reach2) + R) ** 2
    count = np.zeros(nf, np.int64)
    found = np.empty(ma.l_off[3] - ma.l_off[2], np.int64)
    out = []
    for f in range(nf):
        fx, fy = ma.middle[f, 0], ma.middle[f, 1]
        gx, gy = goal[0] - fx, goal[1] - fy
        if gx * gx + gy * gy > reach2:
            continue          # the last limb cannot reach the goal from here
        fphi = ma.middle[f, 2] / lev1
        c, s = math.cos(fphi), math.sin(fphi)
        d = math.sqrt(gx * gx + gy * gy)
        slack = 1e-9 * (1.0 + d + R)
        a = np.searchsorted(ma.last_radius, d - R - slack)
        b = np.searchsorted(ma.last_radius, d + R + slack, side="right")
        n = 0
        for k in range(a, b):
            l = ma.last_by_radius[k]
            lx, ly = ma.frames[l, 0], ma.frames[l, 1]
            dx = c * lx - s * ly - gx
            dy = s * lx + c * ly - gy
            if dx * dx + dy * dy <= R * R:
                found[n] = l
                n += 1
        if n:
            count[f] = n
            out.append(found[:n].copy())
    support = np.flatnonzero(count)
    ptr = np.zeros(support.shape[0] + 1, np.int64)
    for i in range(support.shape[0]):
        ptr[i + 1] = ptr[i] + count[support[i]]
    l2s = np.empty(ptr[-1], np.int64)
    for i in range(support.shape[0]):
        l2s[ptr[i]:ptr[i + 1]] = out[i]
    return support, ptr, l2s


@nb.njit(cache=True)
def plan_first(ma, cur, goal, cfg, act, a_ext, u, lval, zero, hits):
    """The first module's goal activity (into a_ext's first block): its frame nodes weighted by
    how far the modules after it travel to reach the goal from there (gamma ** hops from
    their current nodes cur[m]); `hits`: middle_hits of the goal (three modules). Returns
    whether a column fell back."""
    M = ma.n_mod
    R = cfg.tol
    for p in range(a_ext.shape[0]):
        a_ext[p] = 0.0
    for m in range(1, M):
        a_ext[ma.p_off[m] + cur[m]] = 1.0
    propagate(a_ext, zero, ma.in_indptr, ma.in_src, cfg.gamma, act)    # each module's gamma ** hops
    for m in range(1, M):
        column_values(ma, m, act, cfg.activation, cfg.tau, u)
    if M == 2:
        for l in range(ma.l_off[0], ma.l_off[1]):
            fphi = ma.frames[l, 2] / ma.levers[0]
            lval[l] = _hand_within(ma.frames[l, 0], ma.frames[l, 1], math.cos(fphi), math.sin(fphi), ma, goal, R,
                                   u, 0.0)
    else:
        support, hit_ptr, hit_l2 = hits
        v1 = np.zeros(ma.middle.shape[0])
        for i in range(support.shape[0]):
            best = 0.0
            for k in range(hit_ptr[i], hit_ptr[i + 1]):
                best = max(best, u[hit_l2[k]])
            v1[support[i]] = best
        base1 = ma.l_off[1]
        for l in range(ma.l_off[0], ma.l_off[1]):
            lval[l] = 0.0
        for i in range(support.shape[0]):
            f = support[i]
            v = v1[f]
            if v <= 0.0:
                continue
            for k in range(ma.table_indptr[f], ma.table_indptr[f + 1]):
                l = ma.table_l0[k]
                x = u[base1 + ma.table_j[k]] * v
                if x > lval[l]:
                    lval[l] = x
    return goal_activity(ma, 0, lval, cfg.activation, cfg.tau, cfg.xi, a_ext)


@nb.njit(cache=True)
def propagate_module(ma, m, a_ext, zero, gamma, act, keys, vals):
    """Eq. 2's fixed point over module m's graph alone (its nodes p_off[m]:p_off[m + 1]; no
    edge leaves a module): the max-product search of planning.propagate (Dijkstra on activity)
    on that block, so a movement spreads only the goals that changed. zero: no node inhibited;
    keys, vals: a heap's room for the module's nodes and edges."""
    dijkstra_block(a_ext, zero, ma.in_indptr, ma.in_src, gamma, act, ma.p_off[m], ma.p_off[m + 1], keys, vals)


@nb.njit(cache=True, inline="always")
def _nearest(ma, m, q):
    best = -1
    bd = np.inf
    k = ma.n_j[m]
    for p in range(ma.p_off[m], ma.p_off[m + 1]):
        d = 0.0
        for i in range(k):
            d += (ma.nodes[p, i] - q[ma.joints[m, i]]) ** 2
        if d < bd:
            bd = d
            best = p
    return best - ma.p_off[m]


@nb.njit(cache=True, inline="always")
def _frame(pts, j, out):
    x, y = pts[j, 0], pts[j, 1]
    px, py = (pts[j - 1, 0], pts[j - 1, 1]) if j > 0 else (0.0, 0.0)
    out[0] = x
    out[1] = y
    out[2] = math.atan2(y - py, x - px)


@nb.njit(cache=True, inline="always")
def _plant(q, qp, cmd, noise, noise_sd, rng_state, lo, hi, max_step, lengths, pts):
    """Execute cmd from q with motor noise, in place (qp <- the posture before, pts <- q's points);
    returns how far the hand moved."""
    nj = q.shape[0]
    hx, hy = pts[nj - 1, 0], pts[nj - 1, 1]
    if noise_sd > 0.0:
        for j in range(nj):
            noise[j] = noise_sd * standard_normal(rng_state)
    for j in range(nj):
        qp[j] = q[j]
    arm_step(q, cmd, noise, lo, hi, max_step)
    forward_one(q, lengths, pts)
    return math.hypot(pts[nj - 1, 0] - hx, pts[nj - 1, 1] - hy)


@nb.njit(cache=True, nogil=True)
def modular_trial(q0, goal, goal_kind, ma, cfg, lengths, lo, hi, max_step, noise_sd, rng_state, traj, hands,
                  record, cap):
    """One reaching trial through the modules (the module docstring). Returns (steps, reason,
    path (hand space for a location goal, joint space for a posture goal), fallback); q0 ends as
    the final posture; with `record` the postures and hands into traj, hands; at most `cap` steps."""
    M = ma.n_mod
    nj = q0.shape[0]
    n = ma.nodes.shape[0]
    q = q0
    qp = q0.copy()
    pts = np.empty((nj, 2))
    forward_one(q, lengths, pts)
    act = np.zeros(n)
    a_ext = np.zeros(n)
    u = np.zeros(ma.frames.shape[0])
    lval = np.zeros(ma.frames.shape[0])
    ones = np.ones(ma.frames.shape[0])
    zero = np.zeros(n, np.bool_)
    visits = np.zeros(n, np.int64)
    cur = np.zeros(M, np.int64)
    last_cur = np.full(M, -1, np.int64)
    plan_cur = np.full(M, -1, np.int64)
    in_edge = np.zeros(M, np.bool_)
    edge = np.zeros(M, np.int64)
    best = np.zeros(M, np.int64)
    esteps = np.zeros(M, np.int64)
    estart = q0.copy()
    cmd = np.zeros(nj)
    noise = np.zeros(nj)
    frame = np.empty(3)
    for m in range(M):
        cur[m] = _nearest(ma, m, q)
        visits[ma.p_off[m] + cur[m]] = 1
    if record:
        traj[0, :] = q
        hands[0, :] = pts[nj - 1]
    fallback = False
    path = 0.0
    jpath = 0.0
    steps = 0
    R = cfg.tol
    gnode = np.zeros(M, np.int64)
    hits = (np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64))
    if goal_kind == 0 and M == 3:
        hits = middle_hits(ma, goal, R)
    force = True
    planned = False
    keys = np.empty(n + ma.in_src.shape[0] + 1)
    vals = np.empty(n + ma.in_src.shape[0] + 1, np.int64)
    if goal_kind == 1:         # a posture goal: each module's node nearest its part of the goal
        for m in range(M):
            gnode[m] = _nearest(ma, m, goal)
            a_ext[ma.p_off[m] + gnode[m]] = 1.0 + cfg.xi
        propagate(a_ext, zero, ma.in_indptr, ma.in_src, cfg.gamma, act)
    while True:
        hx, hy = pts[nj - 1, 0], pts[nj - 1, 1]
        status = -1
        if goal_kind == 0:
            if (hx - goal[0]) ** 2 + (hy - goal[1]) ** 2 <= R * R:
                status = 0
        else:
            at = True
            d2 = 0.0
            for m in range(M):
                if cur[m] != gnode[m]:
                    at = False
            for j in range(nj):
                d2 += (q[j] - goal[j]) ** 2
            if at or d2 <= R * R:
                status = 0
        if status < 0 and steps >= cap:
            status = 4
        if status >= 0:
            return steps, status, (path if goal_kind == 0 else jpath), fallback
        # plan: the first module whenever a current node changed, the others every step
        if goal_kind == 0:
            changed = cur[0] != last_cur[0] or force
            ran = False
            for m in range(M):
                last_cur[m] = cur[m]
            planned = changed
            force = False
            if changed:
                # the first module's goal reads only the later modules' current nodes: where
                # they are as at the last plan, that plan stands as it is
                same = steps > 0
                for m in range(1, M):
                    if cur[m] != plan_cur[m]:
                        same = False
                    plan_cur[m] = cur[m]
                if not same:
                    fb = plan_first(ma, cur, goal, cfg, act, a_ext, u, lval, zero, hits)
                    fallback = fallback or (steps == 0 and fb)
                    ran = True
            for m in range(1, M):
                _frame(pts, ma.ends[m - 1], frame)
                if m == M - 1:
                    last_values(ma, frame[0], frame[1], frame[2], goal, R, ones, lval)
                else:
                    middle_values(ma, frame[0], frame[1], frame[2], goal, R, u, lval)
                goal_activity(ma, m, lval, cfg.activation, cfg.tau, cfg.xi, a_ext)
            for m in range(M):          # the first module's activity changes only with its plan
                if m > 0 or ran:
                    propagate_module(ma, m, a_ext, zero, cfg.gamma, act, keys, vals)
        # decide: each module not following an edge aims at its most active neighbour, or holds
        moving = 0
        total = 0.0
        for j in range(nj):
            cmd[j] = 0.0
        for m in range(M):
            off = ma.p_off[m]
            amax = 0.0
            for p in range(off, ma.p_off[m + 1]):
                amax = max(amax, act[p])
            total += amax
            if not in_edge[m]:
                c = off + cur[m]
                if act[c] >= amax:
                    continue
                bv, be, _ = most_active_neighbour(c, act, zero, visits, ma.out_indptr, ma.out_dst, cfg.inhibition,
                                                  cfg.inhibit_once)
                if bv < 0:
                    continue
                in_edge[m] = True
                edge[m] = be
                best[m] = bv
                esteps[m] = 0
                for i in range(ma.n_j[m]):
                    estart[ma.joints[m, i]] = q[ma.joints[m, i]]
            for i in range(ma.n_j[m]):
                cmd[ma.joints[m, i]] = ma.out_code[edge[m], i]
            moving += 1
        if moving == 0 and goal_kind == 0 and not planned:
            force = True          # every module holds: plan the first module again before giving up
            continue
        if moving == 0:
            return steps, (2 if total <= 0.0 else 1), (path if goal_kind == 0 else jpath), fallback
        path += _plant(q, qp, cmd, noise, noise_sd, rng_state, lo, hi, max_step, lengths, pts)
        steps += 1
        d2 = 0.0
        for j in range(nj):
            d2 += (q[j] - qp[j]) ** 2
        jpath += math.sqrt(d2)
        if record:
            traj[steps, :] = q
            hands[steps, :] = pts[nj - 1]
        for m in range(M):
            if not in_edge[m]:
                continue
            esteps[m] += 1
            moved2 = 0.0
            prog2 = 0.0
            for i in range(ma.n_j[m]):
                j = ma.joints[m, i]
                moved2 += (q[j] - estart[j]) ** 2
                prog2 += (q[j] - qp[j]) ** 2
            d = cfg.distance_scale * ma.out_len[edge[m]]
            # a distal module's goal is recomputed after every movement, so it decides again
            # after every movement too (an edge chosen for the old goal would aim at a stale one);
            # the first module, planned only when a current node changes, follows the distance rule
            if cfg.nnem or m > 0 or moved2 >= d * d or esteps[m] >= cfg.max_edge_steps or prog2 < 1e-14:
                in_edge[m] = False
                c = _nearest(ma, m, q)
                if c != cur[m]:
                    cur[m] = c
                    visits[ma.p_off[m] + c] += 1


@nb.njit(cache=True)
def composed_hand(ma, q, hand, jac):
    """The hand the modules' local forward models give posture q (into hand, (2,)) and its
    Jacobian (into jac, (2, n_joints)): limb frames composed base to hand; a joint of module k
    moves the hand by R(phi before k) d t_k / d q_j plus, through its limb's angle a_k, the
    perpendicular of (hand - end of limb k) times d a_k / d q_j. Returns False where a module's
    nearest node has no samples."""
    M = ma.n_mod
    px = np.zeros(M)
    py = np.zeros(M)
    phis = np.zeros(M + 1)         # phis[m]: the angle of the frame module m starts from
    dt = np.zeros((M, 2, 3))       # d t_m / d q (its own joints), rotated into the global frame
    da = np.zeros((M, 3))          # d a_m / d q
    x, y, phi = 0.0, 0.0, 0.0
    for m in range(M):
        c = ma.p_off[m] + _nearest(ma, m, q)
        if not ma.fw_known[c]:
            return False
        k = ma.n_j[m]
        lv = np.zeros(3)
        for r in range(3):
            v = ma.fw_x[c, r]
            for i in range(k):
                v += ma.fw_jac[c, r, i] * (q[ma.joints[m, i]] - ma.fw_q[c, i])
            lv[r] = v
        cs, sn = math.cos(phi), math.sin(phi)
        for i in range(k):
            dt[m, 0, i] = cs * ma.fw_jac[c, 0, i] - sn * ma.fw_jac[c, 1, i]
            dt[m, 1, i] = sn * ma.fw_jac[c, 0, i] + cs * ma.fw_jac[c, 1, i]
            da[m, i] = ma.fw_jac[c, 2, i] / ma.levers[m] if m < M - 1 else 0.0
        x += cs * lv[0] - sn * lv[1]
        y += sn * lv[0] + cs * lv[1]
        if m < M - 1:
            phi += lv[2] / ma.levers[m]
        px[m] = x
        py[m] = y
        phis[m + 1] = phi
    hand[0] = x
    hand[1] = y
    for j in range(jac.shape[1]):
        jac[0, j] = 0.0
        jac[1, j] = 0.0
    for m in range(M):
        for i in range(ma.n_j[m]):
            j = ma.joints[m, i]
            jac[0, j] = dt[m, 0, i] - (y - py[m]) * da[m, i]
            jac[1, j] = dt[m, 1, i] + (x - px[m]) * da[m, i]
    return True


@nb.njit(cache=True, nogil=True)
def straight_trial(q0, goal, ma, cfg, lengths, lo, hi, max_step, noise_sd, rng_state, traj, hands, record):
    """One reaching trial along a straight hand path from the composed forward models: each step
    the damped least-squares joint change that moves the predicted hand by the remaining error
    to the goal (from the sensed hand), scaled to the maximum step; joints pressing into a limit
    take no share. Returns (steps, reason, hand path, False); q0 ends as the final posture."""
    nj = q0.shape[0]
    q = q0
    qp = q0.copy()
    pts = np.empty((nj, 2))
    forward_one(q, lengths, pts)
    hand = np.empty(2)
    jac = np.empty((2, nj))
    e = np.empty(2)
    y = np.empty(2)
    w = np.ones(nj)
    cmd = np.zeros(nj)
    noise = np.zeros(nj)
    if record:
        traj[0, :] = q
        hands[0, :] = pts[nj - 1]
    path = 0.0
    steps = 0
    best = np.inf
    since = 0
    R = cfg.tol
    while True:
        hx, hy = pts[nj - 1, 0], pts[nj - 1, 1]
        d2 = (hx - goal[0]) ** 2 + (hy - goal[1]) ** 2
        if d2 <= R * R:
            return steps, 0, path, False
        if steps >= cfg.step_cap:
            return steps, 4, path, False
        if d2 < best - 1e-12:
            best = d2
            since = 0
        else:
            since += 1
            if since >= STALL:
                return steps, 1, path, False
        if not composed_hand(ma, q, hand, jac):
            return steps, 2, path, False
        e[0] = goal[0] - hx
        e[1] = goal[1] - hy
        for j in range(nj):
            w[j] = 1.0
        for attempt in range(2):
            damped_solve(jac, e, DAMPING, y, w)
            again = False
            for j in range(nj):
                cmd[j] = w[j] * (jac[0, j] * y[0] + jac[1, j] * y[1])
                if w[j] > 0.0 and ((q[j] >= hi[j] - 1e-9 and cmd[j] > 0.0) or (q[j] <= lo[j] + 1e-9 and cmd[j] < 0.0)):
                    w[j] = 0.0
                    again = True
            if not again:
                break
        scale_to_step(cmd, max_step)
        path += _plant(q, qp, cmd, noise, noise_sd, rng_state, lo, hi, max_step, lengths, pts)
        steps += 1
        if record:
            traj[steps, :] = q
            hands[steps, :] = pts[nj - 1]


@nb.njit(cache=True, nogil=True)
def reach_kernel(q0, goal, goal_kind, ma, cfg, lengths, lo, hi, max_step, noise_sd, rng_state, traj, hands, record):
    """One trial by the configured controller: the graph controller in every module, or the
    straight line from the composed forward models, which hands over to the graph controller
    from where the line stalls (a target the line cannot reach: a limit, a fold), with the steps
    left."""
    if not cfg.straight:
        return modular_trial(q0, goal, goal_kind, ma, cfg, lengths, lo, hi, max_step, noise_sd, rng_state, traj, hands,
                             record, cfg.step_cap)
    s, r, p, f = straight_trial(q0, goal, ma, cfg, lengths, lo, hi, max_step, noise_sd, rng_state, traj, hands, record)
    if r != 1:
        return s, r, p, f
    t = traj[s:] if record else traj
    h = hands[s:] if record else hands
    s2, r2, p2, f2 = modular_trial(q0, goal, goal_kind, ma, cfg, lengths, lo, hi, max_step, noise_sd, rng_state, t, h,
                                   record, cfg.step_cap - s)
    return s + s2, r2, p + p2, f2


@nb.njit(cache=True, nogil=True)
def modular_batch(starts, goals, goal_kind, ma, cfg, lengths, lo, hi, max_step, noise_sd, seeds, out_steps,
                  out_reason, out_path, out_fallback, out_final):
    """modular_trial for each start and goal (trial t's noise seeded by seeds[t]); the final
    postures into out_final."""
    dummy = np.zeros((1, starts.shape[1]))
    dh = np.zeros((1, 2))
    for t in range(starts.shape[0]):
        rng = np.array([seeds[t]], np.uint64)
        out_final[t, :] = starts[t]
        s, r, p, f = reach_kernel(out_final[t], goals[t], goal_kind, ma, cfg, lengths, lo, hi, max_step, noise_sd,
                                  rng, dummy, dh, False)
        out_steps[t] = s
        out_reason[t] = r
        out_path[t] = p
        out_fallback[t] = f


def _refuse(obstacles, constraints) -> None:
    if len(obstacles):
        raise SurereachError("a modular body model does not avoid obstacles yet (the inhibition of Sec. 3.2 reads "
                             "whole-arm postures, which no module holds)")
    if len(constraints):
        raise SurereachError("a modular body model does not take constraints beside the goal yet")


def _run_trials(model: ModularBodyModel, starts, goals, goal_kind, mode, obstacles, params, seeds, threads,
                constraints) -> dict:
    """run_batch for a modular model: the same arrays (steps, reason, path, straight, fallback,
    final_distance, qop)."""
    _refuse(obstacles, constraints)
    cfg, params = _config(params, mode)
    kind = {"location": 0, "posture": 1}.get(goal_kind)
    if kind is None:
        raise SurereachError(f"goal_kind must be 'location' or 'posture', got {goal_kind!r}")
    arm = model.arm
    starts = np.ascontiguousarray(arm.check_postures(starts, "start postures"))
    if starts.ndim != 2:
        raise SurereachError(f"start postures must have shape (trials, {arm.n_joints}), got {starts.shape}")
    if kind == 0:
        goals = arm.check_targets(goals, "location goal")
        shape = (starts.shape[0], arm.dim)
    else:
        goals = arm.check_postures(goals, "goal postures")
        shape = starts.shape
        cfg = cfg._replace(tol=params.posture_tolerance)
    if goals.shape != shape:
        raise SurereachError(f"goals must have shape {shape}, got {goals.shape}")
    if cfg.straight and kind == 1:
        raise SurereachError("the straight controller reaches location goals; a posture goal goes with the graph "
                             "controller")
    goals = np.ascontiguousarray(goals, np.float64)
    ma = model.kernel_arrays()
    T = starts.shape[0]
    seeds = np.asarray(seeds, np.uint64)
    steps, reason = np.zeros(T, np.int64), np.zeros(T, np.int64)
    path, fallback = np.zeros(T), np.zeros(T, np.bool_)
    final = np.zeros_like(starts)
    lo, hi = arm.joint_limits[:, 0].copy(), arm.joint_limits[:, 1].copy()
    ms, lengths = np.ascontiguousarray(arm.max_step, np.float64), np.ascontiguousarray(arm.lengths, np.float64)
    n = resolve_threads(threads, T)
    cuts = np.linspace(0, T, n + 1).astype(int)

    def run(a, b):
        modular_batch(starts[a:b], goals[a:b], kind, ma, cfg, lengths, lo, hi, ms, float(arm.noise), seeds[a:b],
                      steps[a:b], reason[a:b], path[a:b], fallback[a:b], final[a:b])

    if n > 1:
        with ThreadPoolExecutor(n, thread_name_prefix="surereach-reach") as pool:
            for f in [pool.submit(run, a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]:
                f.result()
    else:
        run(0, T)
    out = {"steps": steps, "reason": reason, "path": path, "fallback": fallback}
    if kind == 0:
        out["straight"] = straight = np.hypot(*(arm.hand(starts) - goals).T)
        out["final_distance"] = np.hypot(*(arm.hand(final) - goals).T)
    else:
        out["straight"] = straight = np.linalg.norm(starts - goals, axis=1)
        out["final_distance"] = np.linalg.norm(final - goals, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        out["qop"] = np.where(straight > 0, path / straight, np.nan)
    return out


def _trial(model, start, goal, goal_kind, mode, obstacles, params, seed, constraints):
    _refuse(obstacles, constraints)
    cfg, params = _config(params, mode)
    kind = {"location": 0, "posture": 1}[goal_kind]
    arm = model.arm
    q0 = np.ascontiguousarray(arm.check_postures(start, "start posture"), np.float64)
    if q0.ndim != 1:
        raise SurereachError(f"the start posture must have shape ({arm.n_joints},), got {q0.shape}")
    if kind == 0:
        g = np.ascontiguousarray(arm.check_target(goal), np.float64)
    else:
        g = np.ascontiguousarray(arm.check_postures(goal, "goal posture"), np.float64)
        if g.ndim != 1:
            raise SurereachError(f"goal posture must be one posture, got shape {g.shape}")
        if cfg.straight:
            raise SurereachError("the straight controller reaches location goals; a posture goal goes with the "
                                 "graph controller")
        cfg = cfg._replace(tol=params.posture_tolerance)
    ma = model.kernel_arrays()
    traj = np.zeros((cfg.step_cap + 1, arm.n_joints))
    hands = np.zeros((cfg.step_cap + 1, 2))
    rng = np.array([seed], np.uint64)
    args = (np.ascontiguousarray(arm.lengths, np.float64), arm.joint_limits[:, 0].copy(), arm.joint_limits[:, 1].copy(),
            np.ascontiguousarray(arm.max_step, np.float64), float(arm.noise), rng, traj, hands, True)
    steps, reason, path, fb = reach_kernel(q0.copy(), g, kind, ma, cfg, *args)
    P, Hs = traj[: steps + 1].copy(), hands[: steps + 1].copy()
    straight = float(np.hypot(*(Hs[0] - g))) if kind == 0 else float(np.linalg.norm(P[0] - g))
    return P, Hs, int(reason), int(steps), float(path), straight, bool(fb), g
