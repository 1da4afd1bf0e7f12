"""The learned body model: posture and location TGNGs plus Hebbian mappings (Sec. 2.1, Fig. 1).

Learning runs in chunks, each a pipeline of Numba kernels with no Python per step:
babbling (postures and commands), forward kinematics, the posture TGNG, the posture
trace, then for each location space (elbow, wrist, hand for 3 joints) its TGNG and
its Hebbian mapping. Each stage depends only on earlier stages of the same steps, so
this equals interleaving them step by step, and chunking changes nothing: learning
50k + 50k steps gives the model 100k steps gives, bit for bit. The kernels release the
GIL, so the posture stages and each location space's TGNG run in threads at once (each
touches its own network only; a mapping's stage waits for the posture trace and its
space's winners): any number of threads gives the same model, bit for bit.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Callable

import numpy as np

from . import model_file
from .arms import Arm, PlanarArm, arm_from_dict
from .errors import SurereachError
from .exploration import babbler
from .forward import NEAR_NODES, ForwardModel
from .mapping import ActivityTrace, HebbianMapping
from .parallel import resolve_threads
from .params import LearningParams
from .tgng import TGNG
from .validation import check_int

__all__ = ["BodyModel", "learn", "new_model", "FORMAT_VERSION"]

FORMAT_VERSION = model_file.FORMAT_VERSION
"""The model file format this version writes (surereach.model_file)."""
CHUNK = 20_000


class BodyModel:
    """A body model learned from scratch by motor babbling.

    Build one with :func:`surereach.learn` or :meth:`BodyModel.load`; continue learning
    with :meth:`learn_more`.

    Attributes
    ----------
    arm : Arm
        The body (a :class:`surereach.PlanarArm` by default, or any :class:`surereach.arms.Arm`).
    params : LearningParams
    posture_net : TGNG
        Posture space (joint angles).
    location_nets : dict[str, TGNG]
        One location space per sensed point, base to hand ("elbow", "wrist", "hand" for the
        default arm; the arm's point_names).
    mappings : dict[str, HebbianMapping]
        Inverse kinematic mapping from each location space to posture space.
    forward : ForwardModel
        The learned forward model: per posture node, a local linear model of the arm's points.
    steps : int
        Learning steps done so far.
    """

    def __init__(self, arm: Arm | None = None, params: LearningParams | None = None,
                 seed: int = 0) -> None:
        if arm is not None and not isinstance(arm, Arm):
            raise SurereachError(f"arm must be an arm (surereach.PlanarArm, surereach.arms.SerialArm, ...), "
                                 f"got {type(arm).__name__}")
        if params is not None and not isinstance(params, LearningParams):
            raise SurereachError(f"params must be a LearningParams, got {type(params).__name__}")
        self.arm = arm if arm is not None else PlanarArm()
        self.params = params if params is not None else LearningParams()
        if self.params.posture_modules is not None:
            from .modular import resolve_groups
            if resolve_groups(self.params.posture_modules, self.arm) is not None:
                raise SurereachError("these parameters make posture modules (posture_modules): build the model with "
                                     "surereach.learn or surereach.body.new_model, which make a ModularBodyModel")
        self.seed = check_int("seed", seed)
        self.steps = 0
        self.learning_to: int | None = None
        """For a model loaded from a checkpoint: the total steps its learning was to reach."""
        self.previous_arms: list[tuple[int, Arm]] = []
        """The bodies learned with before a change of arm (learn_more(..., arm=)): (the step
        the change came at, the arm used until then), oldest first."""
        p, nj, dim = self.params, self.arm.n_joints, self.arm.dim
        self.posture_net = TGNG(nj, p.theta_p, p.eps_p, self.posture_bounds, nj)
        self.location_nets = {name: TGNG(dim, p.theta_l, p.eps_l, self.location_bounds, nj)
                              for name in self.arm.point_names}
        self.mappings = {name: HebbianMapping(p.alpha, p.alpha_decay, p.decay_count, p.weight_floor,
                                              p.max_weights, recovery=p.alpha_recovery)
                         for name in self.arm.point_names}
        self.forward = ForwardModel(nj, self.arm.n_points, dim)
        self._babbler = babbler(self.arm, p, self.seed)
        self._trace = ActivityTrace(p.lam, p.trace_cutoff, p.trace_length)
        self._location_traces = {name: ActivityTrace(p.lam, p.trace_cutoff, p.trace_length)
                                 for name in self.arm.point_names}
        self._planning = None
        self._local = None
        self._last_logged: np.ndarray | None = None
        """The last posture learn_from saw (its default commands start from it)."""

    # -- learning ----------------------------------------------------------------------
    @property
    def posture_bounds(self) -> np.ndarray:
        """The box (n_joints, 2) of posture space: the joint limits of every arm learned with."""
        lim = np.array([a.joint_limits for _, a in self.previous_arms] + [self.arm.joint_limits])
        box = np.stack([lim[:, :, 0].min(axis=0), lim[:, :, 1].max(axis=0)], axis=1)
        # a joint without a range (continuous) is babbled in [-pi, pi] (Arm.random_postures)
        return np.where(np.isfinite(box), box, np.array([-np.pi, np.pi]))

    @property
    def location_bounds(self) -> np.ndarray:
        """The box (dim, 2) of every location space: the square (cube) about the base that
        covers the reach of every arm learned with."""
        arms = [a for _, a in self.previous_arms] + [self.arm]
        lo = np.min([a.base - a.reach for a in arms], axis=0)
        hi = np.max([a.base + a.reach for a in arms], axis=0)
        return np.stack([lo, hi], axis=1)

    @property
    def posture_nodes(self) -> int:
        """The number of posture nodes (of the one posture space; a modular model counts every module's)."""
        return self.posture_net.n_nodes

    @property
    def location_net(self) -> TGNG:
        """The hand location space."""
        return self.location_nets["hand"]

    @property
    def mapping(self) -> HebbianMapping:
        """The mapping from the hand location space to posture space."""
        return self.mappings["hand"]

    def learn_more(self, steps: int, progress: bool | Callable[[int], None] = False,
                   checkpoint=None, checkpoint_every: int | None = None,
                   threads: int | None = None, arm: Arm | None = None) -> "BodyModel":
        """Continue learning for `steps` more babbling steps, exactly where it stopped.

        arm: continue with this body instead (a changed arm with as many joints: a tool
        lengthening the last segment, a joint whose range shrinks, ...); from now on it is the
        model's arm, and every movement, in learning and reaching, keeps to its limits. What
        was learned of the old body stays and is relearned as far as the learning rates allow
        (LearningParams.alpha_recovery lets them recover where the mapping fails).

        progress: True for a progress bar, or a callable receiving the steps done per chunk.
        checkpoint, checkpoint_every: save the model (atomically) to `checkpoint` whenever
        the total number of learning steps reaches a multiple of `checkpoint_every`; a
        model loaded from it continues bit-identically (:meth:`load`, then learn_more).
        threads: how many learning stages may run at once (default: see
        :mod:`surereach.parallel`); the model is the same for any number.
        """
        steps = check_int("steps", steps)
        threads = resolve_threads(threads, 1 + len(self.location_nets))
        if arm is not None:
            self.change_arm(arm)
        if checkpoint is not None:
            check_int("checkpoint_every", checkpoint_every, 1, "a positive number of steps")
            directory = Path(checkpoint).parent if str(Path(checkpoint).parent) else Path(".")
            if not directory.is_dir():
                raise SurereachError(f"cannot write checkpoint {checkpoint}: directory {directory} does not exist")
        bar = None
        if progress is True:
            from tqdm.auto import tqdm
            bar = tqdm(total=steps, unit="step", unit_scale=True, desc="learning", leave=False)
        end = self.steps + steps
        pool = ThreadPoolExecutor(threads, thread_name_prefix="surereach-learn") if threads > 1 and steps else None
        try:
            while self.steps < end:
                n = min(CHUNK, end - self.steps)
                every = self._babbler.refresh_every   # the strategy reads the model at multiples of it
                if every:
                    n = min(n, every - self.steps % every)
                if checkpoint is not None:
                    n = min(n, checkpoint_every - self.steps % checkpoint_every)
                self._learn_chunk(n, pool)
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

    def change_arm(self, arm: Arm) -> None:
        """Make `arm` the body from now on (see learn_more's `arm`): the same number of joints;
        the posture nodes stay, posture and location spaces widen to cover both bodies."""
        if not isinstance(arm, Arm):
            raise SurereachError(f"arm must be an arm (surereach.PlanarArm, surereach.arms.SerialArm, ...), "
                                 f"got {type(arm).__name__}")
        if arm.n_joints != self.arm.n_joints:
            raise SurereachError(f"the new arm must have {self.arm.n_joints} joints like the model's, got "
                                 f"{arm.n_joints}: a body model does not grow joints")
        if (arm.dim, arm.point_names) != (self.arm.dim, self.arm.point_names):
            raise SurereachError(f"the new arm must sense the points {list(self.arm.point_names)} in {self.arm.dim}-D "
                                 f"like the model's, got {list(arm.point_names)} in {arm.dim}-D")
        if arm == self.arm:
            return
        old_posture, old_location = self.posture_bounds, self.location_bounds
        self.previous_arms.append((self.steps, self.arm))
        self.arm = arm
        p, nj = self.params, arm.n_joints
        if not np.array_equal(self.posture_bounds, old_posture):
            self.posture_net = TGNG.from_arrays(self.posture_net.to_arrays(), nj, p.theta_p, p.eps_p,
                                                self.posture_bounds, nj)
        if not np.array_equal(self.location_bounds, old_location):
            for name, net in self.location_nets.items():
                self.location_nets[name] = TGNG.from_arrays(net.to_arrays(), arm.dim, p.theta_l, p.eps_l,
                                                            self.location_bounds, nj)
        self._babbler.change_arm(arm, self.posture_bounds)
        self._planning = None
        self._local = None

    def planning_graph(self):
        """The posture graph and mappings as planning and the controllers read them
        (a :class:`surereach.planning.PlanningGraph`), built once per learning state."""
        if self._planning is None:
            from .planning import PlanningGraph
            self._planning = PlanningGraph(self)
        return self._planning

    def default_slopes(self) -> str:
        """The forward model's slopes when none are named: "hinge" for a planar chain (as every
        planar result was measured), "near" for any other body."""
        return "hinge" if self.arm.planar_chain else "near"

    def local_models(self, slopes: str | None = None):
        """The forward model as kernels read it (a :class:`surereach.forward.LocalModels`),
        solved once per learning state and kind of slopes (surereach.forward.SLOPES; None:
        :meth:`default_slopes`)."""
        slopes = self.default_slopes() if slopes is None else slopes
        if self._local is None:
            self._local = {}
        if slopes not in self._local:
            pairs = near = None
            if slopes == "pooled":          # each node with its graph neighbours, each pair once
                e = np.sort(self.posture_net.edges.astype(np.int64), axis=1)
                pairs = np.unique(e[e[:, 0] != e[:, 1]], axis=0)
            elif slopes == "near":          # each node with its nearest nodes in posture space
                n = self.posture_net.n_nodes
                near = self.posture_net.k_nearest(min(NEAR_NODES, n - 1)) if n > 1 else np.zeros((n, 0), np.int64)
            self._local[slopes] = self.forward.local_models(slopes, pairs, self.arm.continuous, near)
        return self._local[slopes]

    def predict(self, postures, slopes: str | None = None) -> np.ndarray:
        """The arm's points (..., n_points, dim), base to hand, as the learned forward model
        predicts them for postures (..., n_joints): by the local model of each posture's
        nearest posture node (slopes: surereach.forward.SLOPES; None: :meth:`default_slopes`,
        so a 3-D model predicts with near slopes). Learned data only; NaN where that node
        has no samples."""
        q = self.arm.check_postures(postures, "postures")
        if self.posture_net.n_nodes == 0 or self.forward.empty:
            raise SurereachError("the model has no forward model yet: call learn_more(steps) first")
        lm = self.local_models(slopes)
        c, _ = self.posture_net.nearest(q)
        x = lm.mean_x[c] + np.einsum("...rj,...j->...r", lm.jac[c], q - lm.mean_q[c])
        x[~lm.known[c]] = np.nan
        return x.reshape(q.shape[:-1] + (self.arm.n_points, self.arm.dim))

    def learn_from(self, postures, points, commands=None, starts=None, threads: int | None = None) -> "BodyModel":
        """Learn from a recorded sequence of movements instead of babbling: the posture after
        each step (T, n_joints), the sensed points there (T, n_points, dim; ``arm.forward``'s
        layout, the hand last) and the commands executed (T, n_joints; default each step's
        posture change, the first from the last posture an earlier call of this model saw, else
        zero; a continuous joint's change wrapped into [-pi, pi)). starts: the steps (indices,
        or a (T,) bool mask) that begin a new sequence, where the recording jumped (an episode's
        reset): no edge or activity trace reaches across, and their default command is zero.
        The same kernels as learn_more: the same data give the same model, whole or in chunks.
        Babbling (learn_more) afterwards goes on from the babbler's own posture."""
        q, x, cmd, new = self.arm.check_recording(postures, points, commands, starts, self._last_logged)
        T = q.shape[0]
        cuts = np.unique(np.r_[0, np.flatnonzero(new), T])
        threads = resolve_threads(threads, 1 + len(self.location_nets))
        pool = ThreadPoolExecutor(threads, thread_name_prefix="surereach-learn") if threads > 1 and T else None
        try:
            for s, e in zip(cuts[:-1], cuts[1:]):
                if new[s]:
                    self._break_succession()
                for a in range(s, e, CHUNK):
                    b = min(a + CHUNK, e)
                    self._learn_steps(q[a:b], x[a:b], np.ascontiguousarray(cmd[a:b]), pool)
        finally:
            if pool is not None:
                pool.shutdown()
        if T:
            self._last_logged = q[-1].copy()
        return self

    def _break_succession(self) -> None:
        """A new sequence begins: no edge from the last winners, no activity carried over."""
        self.posture_net.reset_succession()
        self._trace.reset()
        for name in self.arm.point_names:
            self.location_nets[name].reset_succession()
            self._location_traces[name].reset()

    def _learn_chunk(self, n: int, pool: ThreadPoolExecutor | None = None) -> None:
        every = self._babbler.refresh_every
        if every and self.steps % every == 0:
            self._babbler.refresh(self)
        postures, commands = self._babbler.run(n)
        self._babbler.record(self._learn_steps(postures, self.arm.forward(postures), commands, pool))

    def _learn_steps(self, postures: np.ndarray, points: np.ndarray, commands: np.ndarray,
                     pool: ThreadPoolExecutor | None = None) -> np.ndarray:
        """One chunk of steps through every learning stage; returns the hand location winners."""
        self._planning = None
        self._local = None
        n = postures.shape[0]
        hand_winners = []

        def location(s, name):
            wl = self.location_nets[name].partial_fit(points[:, s], commands)
            if name == "hand":
                hand_winners.append(wl)
            if self.params.location_activity == "winner":
                return wl.astype(np.int64)[:, None], np.ones((n, 1)), np.ones(n, np.int64)
            return self._location_traces[name].run(wl)

        def mapping(name, trace, loc, winners):
            m = self.mappings[name]
            m.ensure_rows(self.posture_net.n_nodes)
            m.update(trace, loc, winners)

        names = self.arm.point_names
        if pool is None:
            wp = self.posture_net.partial_fit(postures, commands)
            trace = self._trace.run(wp)
            self.forward.update(wp, postures, points, commands)
            for s, name in enumerate(names):
                mapping(name, trace, location(s, name), wp)
        else:
            # The posture TGNG first (the longest stage), the location TGNGs beside it, then
            # the forward model and the mappings; wait for every stage, also when one fails.
            fit = pool.submit(self.posture_net.partial_fit, postures, commands)
            futures: list[Future] = [fit] + [pool.submit(location, s, name) for s, name in enumerate(names)]
            try:
                wp = fit.result()
                futures.append(pool.submit(self.forward.update, wp, postures, points, commands))
                trace = self._trace.run(wp)
                futures += [pool.submit(mapping, name, trace, futures[1 + s].result(), wp)
                            for s, name in enumerate(names)]
            finally:
                for f in futures:
                    f.exception()
            for f in futures:
                f.result()
        self.steps += n
        return hand_winners[0]

    # -- reaching (Sec. 2.2; control.py, simulator.py and controllers/) -------------------
    def reach(self, start_posture, target_xy, mode: str = "STD", obstacles=(), params=None, seed: int = 0,
              constraints=()):
        """Reach for a hand location target; returns a :class:`surereach.Trajectory`.
        `constraints`: :class:`surereach.JointRange`, :class:`surereach.PointRange`,
        :class:`surereach.Frozen` beside the target (surereach.constraints)."""
        from .control import reach
        return reach(self, start_posture, target_xy, mode, obstacles, params, seed, constraints)

    def reach_posture(self, start_posture, goal_posture, mode: str = "STD", obstacles=(), params=None,
                      seed: int = 0, constraints=()):
        """Move to a goal posture; returns a :class:`surereach.Trajectory`."""
        from .control import reach_posture
        return reach_posture(self, start_posture, goal_posture, mode, obstacles, params, seed, constraints)

    def reach_sequence(self, start_posture, targets, mode: str = "STD", obstacles=(), params=None, seed: int = 0,
                       constraints=(), anticipate: bool = True, kappa: float | None = None):
        """Reach for the targets one after the other, each movement anticipating the next
        (see :func:`surereach.control.reach_sequence`); returns one Trajectory per target."""
        from .control import ANTICIPATION, reach_sequence
        return reach_sequence(self, start_posture, targets, mode, obstacles, params, seed, constraints, anticipate,
                              ANTICIPATION if kappa is None else kappa)

    def policy(self, mode: str = "STD", params=None, obstacles=(), controller: str | None = None, constraints=()):
        """The learned controller as a callable obs -> action (see :class:`surereach.policy.ReachPolicy`);
        `controller` (for example "straight") overrides params.controller; `constraints` (JointRange,
        Frozen) hold beside every target."""
        from .params import ReachParams
        from .policy import ReachPolicy
        if controller is not None:
            params = (params if params is not None else ReachParams()).replace(controller=controller)
        return ReachPolicy(self, mode, params, obstacles, constraints)

    # -- description -------------------------------------------------------------------
    def summary(self) -> dict:
        """Arm, parameters, network sizes and mapping sparsity, as plain data."""
        nets = {"posture": self.posture_net, **{f"location:{k}": v for k, v in self.location_nets.items()}}
        out = {
            "format_version": model_file.FORMAT_VERSION, "steps": self.steps, "seed": self.seed,
            "arm": self.arm.to_dict(), "params": self.params.to_dict(),
            "networks": {k: {"nodes": v.n_nodes, "edges": v.n_edges,
                             "mean_out_degree": round(v.n_edges / max(v.n_nodes, 1), 3)}
                         for k, v in nets.items()},
            "mappings": {},
            "forward_model": {"nodes_with_samples": int(np.sum(self.forward.count[: self.forward.n_nodes] > 0)),
                              "samples": int(self.forward.count[: self.forward.n_nodes].sum())},
        }
        n_p = self.posture_net.n_nodes
        for name, m in self.mappings.items():
            n_l = self.location_nets[name].n_nodes
            out["mappings"][name] = {
                "weights": m.nnz, "density": m.nnz / max(n_p * n_l, 1),
                "mean_weights_per_posture_node": round(m.nnz / max(n_p, 1), 3),
                "mean_weights_per_location_node": round(m.nnz / max(n_l, 1), 3),
            }
        return out

    def __repr__(self) -> str:
        return (f"BodyModel(steps={self.steps}, posture nodes={self.posture_net.n_nodes}, "
                f"hand location nodes={self.location_net.n_nodes}, arm={self.arm!r})")

    # -- persistence -------------------------------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        arrays: dict[str, np.ndarray] = {}
        for k, v in self.posture_net.to_arrays().items():
            arrays[f"posture/{k}"] = v
        for name in self.arm.point_names:
            for k, v in self.location_nets[name].to_arrays().items():
                arrays[f"location/{name}/{k}"] = v
            for k, v in self.mappings[name].to_arrays().items():
                arrays[f"mapping/{name}/{k}"] = v
            for k, v in self._location_traces[name].state().items():
                arrays[f"location_trace/{name}/{k}"] = v
        for k, v in self.forward.to_arrays().items():
            arrays[f"forward/{k}"] = v
        for k, v in self._trace.state().items():
            arrays[f"trace/{k}"] = v
        for k, v in self._babbler.state().items():
            arrays[f"babbler/{k}"] = v
        return arrays

    def fingerprint(self) -> str:
        """SHA-256 of the whole learned state, parameters and arm: equal fingerprints
        mean bit-identical models (same seed, same steps, any process)."""
        return model_file.checksum(self._arrays(), self._meta())

    def _meta(self) -> dict:
        meta = {"format": model_file.FORMAT_NAME, "version": model_file.FORMAT_VERSION, "steps": self.steps,
                "seed": self.seed, "arm": self.arm.to_dict(), "params": self.params.stored()}
        if self.previous_arms:
            meta["previous_arms"] = [{"until": s, "arm": a.to_dict()} for s, a in self.previous_arms]
        return meta

    def save(self, path, learning_to: int | None = None, overwrite: bool = True) -> Path:
        """Write the model to a versioned .npz (atomically: temporary file, fsync, rename),
        readable by the user as their umask allows. learning_to: for a checkpoint, the total
        steps the learning is to reach (`learning_to` of the loaded model; `surereach learn
        --resume` continues to it). overwrite=False: raise FileExists rather than replace
        an existing file (checked atomically, when the file is put in place)."""
        arrays = self._arrays()
        meta = self._meta()
        if learning_to is not None:
            meta["learning_to"] = check_int("learning_to", learning_to, self.steps)
        return model_file.write(path, arrays, meta, overwrite)

    @classmethod
    def load(cls, path) -> "BodyModel":
        """Read a model written by :meth:`save`; checks version, checksum, shapes and ranges."""
        path = Path(path)
        arrays, meta = model_file.read(path)
        try:
            if "groups" in meta:            # posture modules (surereach.modular)
                from .modular import ModularBodyModel
                return ModularBodyModel.from_file(arrays, meta)
            model = cls(arm_from_dict(meta["arm"]), LearningParams.from_dict(meta["params"]),
                        seed=meta["seed"])
            model._set_previous_arms(meta.get("previous_arms", []))
            model._set_arrays(arrays, meta["version"])
            model._check_arm()
            model.steps = check_int("steps", meta["steps"])
            if meta.get("learning_to") is not None:
                model.learning_to = check_int("learning_to", meta["learning_to"], model.steps)
        except SurereachError as exc:
            raise SurereachError(f"{path} is inconsistent: {exc}") from exc
        except KeyError as exc:
            raise SurereachError(f"{path} is incomplete: {exc} is missing") from exc
        except (TypeError, ValueError, AttributeError) as exc:
            raise SurereachError(f"{path} is inconsistent: {exc}") from exc
        return model

    def _set_previous_arms(self, records) -> None:
        """Restore previous_arms from the metadata's records (checked)."""
        if not isinstance(records, list):
            raise SurereachError("its previous_arms must be a list")
        out = []
        for r in records:
            if not isinstance(r, dict) or set(r) != {"until", "arm"}:
                raise SurereachError("each of its previous_arms must hold 'until' and 'arm'")
            arm = arm_from_dict(r["arm"])
            if (arm.n_joints, arm.dim, arm.point_names) != (self.arm.n_joints, self.arm.dim, self.arm.point_names):
                raise SurereachError("its previous arms have another number of joints")
            out.append((check_int("the until of its previous_arms", r["until"], out[-1][0] if out else 0), arm))
        self.previous_arms = out
        self._babbler.change_arm(self.arm, self.posture_bounds)

    def _check_arm(self) -> None:
        """Refuse learned statistics that another arm produced (the metadata's arm is the
        one the networks are rebuilt for): every sampled joint angle must lie within its
        limits, and each posture node's mean arm points must be what this arm's forward
        kinematics gives at the node's mean posture, up to the arm's curvature bound
        |mean f(q) - f(mean q)| (Arm.mean_point_bound)."""
        f, n = self.forward, self.forward.n_nodes
        if n == 0 or not np.any(f.count[:n] > 0):
            return
        lo, hi = self.posture_bounds[:, 0], self.posture_bounds[:, 1]
        if np.any(f.q_lo < lo) or np.any(f.q_hi > hi):
            raise SurereachError("its learned postures lie outside the joint limits its metadata gives: "
                                 "the arrays were learned with another arm")
        if self.previous_arms or not self.arm.has_kinematics:     # only the ranges can be checked
            return
        known = f.count[:n] > 0
        count = f.count[:n][known]
        cov = f.c_qq[:n][known] / count[:, None, None]
        arm = self.arm
        bound = arm.mean_point_bound(cov)
        pts = arm.forward(f.mean_q[:n][known])
        err = np.linalg.norm(pts - f.mean_x[:n][known].reshape(-1, arm.n_points, arm.dim), axis=2)
        if np.any(err > bound + 1e-9 * (1.0 + self.arm.reach)):
            raise SurereachError("its learned arm points do not follow from its metadata's arm (its kinematics): "
                                 "the arrays were learned with another arm")

    def _set_arrays(self, arrays: dict[str, np.ndarray], version: int = model_file.FORMAT_VERSION) -> None:
        self._planning = None
        self._local = None
        p, nj, dim = self.params, self.arm.n_joints, self.arm.dim
        sub = lambda prefix: {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}
        self.posture_net = TGNG.from_arrays(sub("posture/"), nj, p.theta_p, p.eps_p, self.posture_bounds, nj)
        for name in self.arm.point_names:
            self.location_nets[name] = TGNG.from_arrays(sub(f"location/{name}/"), dim, p.theta_l, p.eps_l,
                                                        self.location_bounds, nj)
            m = self.mappings[name]
            m.set_arrays(sub(f"mapping/{name}/"), self.location_nets[name].n_nodes)
            if m.n_posture != self.posture_net.n_nodes:
                raise SurereachError("the mapping and the posture network disagree in size")
            self._location_traces[name].set_state(sub(f"location_trace/{name}/"))
        n_p = self.posture_net.n_nodes
        if version >= 2:
            self.forward.set_arrays(sub("forward/"), n_p)
        else:
            self.forward.ensure_rows(n_p)
        self._trace.set_state(sub("trace/"))
        self._babbler.set_state(sub("babbler/"))


def learn(arm: Arm | None = None, steps: int = 100_000, params: LearningParams | None = None,
          seed: int = 0, progress: bool = True, threads: int | None = None) -> BodyModel:
    """Learn a body model from scratch by `steps` steps of random motor babbling (Sec. 3);
    threads as in :meth:`BodyModel.learn_more`."""
    if isinstance(arm, (int, np.integer)) and not isinstance(arm, bool):
        raise SurereachError(f"learn's first argument is the arm; give the number of steps by name: "
                             f"learn(steps={arm})")
    if isinstance(steps, (int, np.integer)) and not isinstance(steps, bool) and steps == 0:
        raise SurereachError("steps must be at least 1: a model that has learned nothing cannot reach")
    steps = check_int("steps", steps)
    return new_model(arm, params, seed).learn_more(steps, progress=progress, threads=threads)


def new_model(arm: Arm | None = None, params: LearningParams | None = None, seed: int = 0):
    """A body model that has learned nothing yet: a :class:`BodyModel`, or a
    :class:`surereach.ModularBodyModel` where params.posture_modules makes modules."""
    if isinstance(params, LearningParams) and params.posture_modules is not None:
        from .modular import ModularBodyModel, resolve_groups
        if resolve_groups(params.posture_modules, arm if arm is not None else PlanarArm()) is not None:
            return ModularBodyModel(arm, params, seed)
    return BodyModel(arm, params, seed)
