"""Figures: the learned networks, reaching trajectories. Matplotlib with the Agg backend.

Colours come from the Okabe-Ito palette, which stays distinct for colour-blind readers.
One function per figure, sharing the drawing helpers at the top (about 500 lines: a figure
module split by figure would only import those helpers back).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import SurereachError

OKABE_ITO = {"black": "#000000", "orange": "#E69F00", "sky": "#56B4E9", "green": "#009E73",
             "yellow": "#F0E442", "blue": "#0072B2", "vermillion": "#D55E00", "purple": "#CC79A7",
             "grey": "#999999"}


def pyplot():
    """matplotlib.pyplot on the Agg backend (figures are files; no display is needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def output_path(out, default_suffix: str = ".png", allowed=(".png", ".pdf", ".svg", ".jpg", ".jpeg")) -> Path:
    """The path a figure is written to: a name without suffix gets `default_suffix`;
    the directory must exist and the format must be one we write."""
    out = Path(out)
    if out.suffix == "":
        out = out.with_name(out.name + default_suffix)
    if out.suffix.lower() not in allowed:
        raise SurereachError(f"cannot write {out}: unknown image format {out.suffix!r}; "
                             f"use one of {', '.join(allowed)}")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise SurereachError(f"cannot write {out}: directory {parent} does not exist")
    return out


def save_figure(fig, out) -> Path:
    """Write a figure to `out` (see output_path), close it and return the path."""
    try:
        out = output_path(out)
        fig.savefig(out, dpi=120, bbox_inches="tight")
    except (OSError, ValueError) as exc:
        if isinstance(exc, SurereachError):
            raise
        raise SurereachError(f"cannot write {out}: {getattr(exc, 'strerror', None) or exc}") from exc
    finally:
        pyplot().close(fig)
    return out


def planar_only(arm, what: str) -> None:
    """Refuse, in one line, a figure that draws the arm in the plane for an arm it cannot draw."""
    if not arm.has_kinematics:
        raise SurereachError(f"the {what} figure draws the arm, and this one's kinematics are unknown (an observed "
                             "body): its figure is the networks")
    if not arm.in_plane:
        raise SurereachError(f"the {what} figure draws a planar arm, and this one moves in {arm.dim}-D: "
                             "figures of an arm in 3-D are the networks and the trajectories")


def draw_boxes(ax, boxes) -> None:
    """Boxes (lo, hi) (n, 6) as translucent faces in a 3-D axes."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    faces = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
    for b in np.asarray(boxes, np.float64).reshape(-1, 6):
        lo, hi = b[:3], b[3:]
        c = np.array([(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        ax.add_collection3d(Poly3DCollection([c[list(f)] for f in faces], facecolor="#555555", alpha=0.3,
                                             edgecolor="#333333", linewidths=0.5))


def _workspace_3d(ax, arm) -> None:
    base, r = arm.base, arm.reach
    for k, set_lim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        set_lim(base[k] - r, base[k] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.scatter(*base, marker="s", color=OKABE_ITO["black"], s=25, depthshade=False, label="base")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")


def _workspace(ax, arm) -> None:
    t = np.linspace(0, 2 * np.pi, 400)
    r = arm.reach
    ax.plot(r * np.cos(t), r * np.sin(t), color=OKABE_ITO["grey"], lw=0.8, ls="--", label="reach of the arm")
    ax.plot([0], [0], "s", color=OKABE_ITO["black"], ms=5, label="base")
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def plot_networks(model, out, max_arrows: int = 400, seed: int = 0) -> Path:
    """The hand location network over the workspace and the posture network in joint space.

    Left: hand location nodes and edges. Right: posture nodes (first three joint angles)
    and edges, with a random sample of edge motor codes drawn as arrows (scaled).
    """
    plt = pyplot()
    from matplotlib.collections import LineCollection

    fig = plt.figure(figsize=(13, 6))
    net = model.location_net
    nodes, edges = net.nodes, net.edges
    if not model.arm.in_plane:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection
        ax = fig.add_subplot(1, 2, 1, projection="3d")
        _workspace_3d(ax, model.arm)
        ax.add_collection(Line3DCollection(nodes[edges], colors=OKABE_ITO["sky"], linewidths=0.3, alpha=0.5))
        ax.scatter(nodes[:, 0], nodes[:, 1], nodes[:, 2], s=2, color=OKABE_ITO["blue"], depthshade=False,
                   label=f"{net.n_nodes} hand nodes")
    else:
        ax = fig.add_subplot(1, 2, 1)
        _workspace(ax, model.arm)
        ax.add_collection(LineCollection(nodes[edges], colors=OKABE_ITO["sky"], linewidths=0.4, alpha=0.6))
        ax.plot(nodes[:, 0], nodes[:, 1], ".", color=OKABE_ITO["blue"], ms=3, label=f"{net.n_nodes} hand nodes")
    ax.set_title(f"Hand location space: {net.n_nodes} nodes, {net.n_edges} edges\n"
                 f"(theta_L = {model.params.theta_l:g}, {model.steps:,} learning steps)")
    ax.legend(loc="upper right", fontsize=8)

    pn = model.posture_net
    P, E = pn.nodes, pn.edges
    nj = model.arm.n_joints
    if nj >= 3:
        ax2 = _posture_axes(fig, (1, 2, 2), model)
        from mpl_toolkits.mplot3d.art3d import Line3DCollection
        ax2.add_collection(Line3DCollection(P[E][:, :, :3], colors=OKABE_ITO["grey"], linewidths=0.2, alpha=0.3))
        ax2.scatter(P[:, 0], P[:, 1], P[:, 2], s=2, color=OKABE_ITO["blue"], depthshade=False)
        rng = np.random.default_rng(seed)
        pick = rng.choice(len(E), size=min(max_arrows, len(E)), replace=False) if len(E) else []
        if len(pick):
            codes = pn.motor_codes[pick][:, :3]
            base = P[E[pick, 0]][:, :3]
            scale = 2.0 * model.params.theta_p / max(np.linalg.norm(codes, axis=1).max(), 1e-12)
            ax2.quiver(base[:, 0], base[:, 1], base[:, 2], codes[:, 0] * scale, codes[:, 1] * scale,
                       codes[:, 2] * scale, color=OKABE_ITO["vermillion"], linewidth=0.6,
                       arrow_length_ratio=0.3)
    else:
        ax2 = fig.add_subplot(1, 2, 2)
        Y = P if nj == 2 else np.column_stack([P[:, 0], np.zeros(len(P))])
        # an edge across pi of a continuous joint is short the other way round: not drawn across the plot
        cont = model.arm.continuous[:Y.shape[1]]
        seam = np.any(np.abs(Y[E[:, 0]] - Y[E[:, 1]])[:, cont] > np.pi, axis=1) if len(E) else np.zeros(0, bool)
        ax2.add_collection(LineCollection(Y[E[~seam]], colors=OKABE_ITO["grey"], linewidths=0.3, alpha=0.5))
        ax2.plot(Y[:, 0], Y[:, 1], ".", color=OKABE_ITO["blue"], ms=3)
        if len(E):
            c = pn.motor_codes
            C = c if nj == 2 else np.column_stack([c[:, 0], np.zeros(len(c))])
            ax2.quiver(Y[E[:, 0], 0], Y[E[:, 0], 1], C[:, 0], C[:, 1], color=OKABE_ITO["vermillion"],
                       angles="xy", width=0.002)
        ax2.set_xlabel("joint 1 (rad)")
        ax2.set_ylabel("joint 2 (rad)" if nj == 2 else "")
        ax2.autoscale()
    ax2.set_title(f"Posture space: {pn.n_nodes} nodes, {pn.n_edges} edges (theta_P = {model.params.theta_p:g})"
                  f"\nred arrows: edge motor codes (a sample of {min(max_arrows, pn.n_edges)}, scaled)")
    return save_figure(fig, out)


def draw_trajectory(ax, arm, traj, every: int | None = None, title: str | None = None) -> None:
    """Draw one reaching movement into ax: arm postures along the path (grey), the final
    posture (blue), the hand's trace, the target and the obstacles."""
    from matplotlib.patches import Circle, Rectangle

    P = traj.postures
    chain = _chains(arm, P)
    every = every or max(1, len(P) // 25)
    if not arm.in_plane:
        return _draw_trajectory_3d(ax, arm, traj, chain, every, title)
    _workspace(ax, arm)
    for k in range(0, len(P) - 1, every):
        ax.plot(chain[k, :, 0], chain[k, :, 1], "-", color=OKABE_ITO["grey"], lw=1.0, alpha=0.35)
    ax.plot(chain[0, :, 0], chain[0, :, 1], "o-", color=OKABE_ITO["orange"], lw=2.5, ms=4, label="start posture")
    ax.plot(chain[-1, :, 0], chain[-1, :, 1], "o-", color=OKABE_ITO["blue"], lw=2.5, ms=4, label="final posture")
    ax.plot(traj.hands[:, 0], traj.hands[:, 1], "-", color=OKABE_ITO["black"], lw=1.2, label="hand trace")
    for r in traj.obstacles:
        ax.add_patch(Rectangle((r[0], r[1]), r[2] - r[0], r[3] - r[1], color="#555555", alpha=0.85))
    if traj.goal_kind == "location":
        g = traj.goal
        ax.add_patch(Circle((g[0], g[1]), 0.05, color=OKABE_ITO["vermillion"], zorder=5))
        ax.plot([], [], "o", color=OKABE_ITO["vermillion"], label="target")
    else:
        gp = np.concatenate([[[0.0, 0.0]], arm.forward(traj.goal)])
        ax.plot(gp[:, 0], gp[:, 1], "--", color=OKABE_ITO["vermillion"], lw=2, label="goal posture")
    r = arm.reach * 1.05
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    status = "reached" if traj.success else f"failed: {traj.reason}"
    ax.set_title(title or f"{traj.mode}, {traj.goal_kind} goal: {status} in {traj.steps} steps, QoP {traj.qop:.2f}")
    ax.legend(loc="lower left", fontsize=7)


def _draw_trajectory_3d(ax, arm, traj, chain, every, title) -> None:
    _workspace_3d(ax, arm)
    for k in range(0, len(chain) - 1, every):
        ax.plot(*chain[k].T, "-", color=OKABE_ITO["grey"], lw=1.0, alpha=0.35)
    ax.plot(*chain[0].T, "o-", color=OKABE_ITO["orange"], lw=2.5, ms=4, label="start posture")
    ax.plot(*chain[-1].T, "o-", color=OKABE_ITO["blue"], lw=2.5, ms=4, label="final posture")
    ax.plot(*traj.hands.T, "-", color=OKABE_ITO["black"], lw=1.2, label="hand trace")
    draw_boxes(ax, traj.obstacles)
    if traj.goal_kind == "location":
        ax.scatter(*traj.goal, color=OKABE_ITO["vermillion"], s=50, depthshade=False, label="target")
    else:
        ax.plot(*_chains(arm, traj.goal).T, "--", color=OKABE_ITO["vermillion"], lw=2, label="goal posture")
    status = "reached" if traj.success else f"failed: {traj.reason}"
    ax.set_title(title or f"{traj.mode}, {traj.goal_kind} goal: {status} in {traj.steps} steps, QoP {traj.qop:.2f}")
    ax.legend(loc="lower left", fontsize=7)


def _axes_kw(arm) -> dict:
    """subplot keywords for an arm's workspace: a 3-D projection in 3-D."""
    return {} if arm.in_plane else {"projection": "3d"}


def plot_trajectory(model, traj, out) -> Path:
    """One reaching movement (see draw_trajectory)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 6.5), subplot_kw=_axes_kw(model.arm))
    draw_trajectory(ax, model.arm, traj)
    return save_figure(fig, out)


def plot_trajectories(model, trajs, titles, out, suptitle: str = "") -> Path:
    """Several reaching movements side by side (the paper's Fig. 3 layout)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(trajs), figsize=(6.5 * len(trajs), 6.5), squeeze=False,
                             subplot_kw=_axes_kw(model.arm))
    for ax, traj, title in zip(axes[0], trajs, titles):
        status = "reached" if traj.success else f"failed ({traj.reason})"
        draw_trajectory(ax, model.arm, traj, title=f"{title}\n{traj.mode}: {status} in {traj.steps} steps, "
                                                     f"QoP {traj.qop:.2f}")
    if suptitle:
        fig.suptitle(suptitle)
    return save_figure(fig, out)


def animate_trajectory(model, traj, out, fps: int = 20) -> Path:
    """A GIF of the movement (Matplotlib's Pillow writer)."""
    plt = pyplot()
    from matplotlib.animation import FuncAnimation, PillowWriter

    arm = model.arm
    planar_only(arm, "animated trajectory")
    chain = _chains(arm, traj.postures)
    fig, ax = plt.subplots(figsize=(5, 5))
    draw_trajectory(ax, arm, traj)
    for line in list(ax.lines)[1:]:
        line.remove()
    ax.get_legend().remove() if ax.get_legend() else None
    (arm_line,) = ax.plot([], [], "o-", color=OKABE_ITO["blue"], lw=2.5)
    (trace,) = ax.plot([], [], "-", color=OKABE_ITO["black"], lw=1)

    def frame(k):
        arm_line.set_data(chain[k, :, 0], chain[k, :, 1])
        trace.set_data(traj.hands[: k + 1, 0], traj.hands[: k + 1, 1])
        return arm_line, trace

    anim = FuncAnimation(fig, frame, frames=len(chain), blit=True)
    try:
        out = output_path(out, ".gif", (".gif",))
        anim.save(out, writer=PillowWriter(fps=fps))
    except (OSError, ValueError) as exc:
        if isinstance(exc, SurereachError):
            raise
        raise SurereachError(f"cannot write {out}: {getattr(exc, 'strerror', None) or exc}") from exc
    finally:
        plt.close(fig)
    return out


# -- goal manifold, propagated activity, learning curves (issue 6) ---------------------------

def _goal_set_words(g) -> str:
    p, mode = g.setup.params, g.setup.mode
    if g.fallback:
        return f"{mode}: no weight >= tau = {p.tau:g}, fell back to the strongest node"
    return {"STD": f"STD: w >= tau = {p.tau:g}", "NNEM": f"NNEM: w >= tau = {p.tau:g}",
            "1ACT": "1ACT: the strongest weight only", "ALLACT": "ALLACT: every stored weight"}[mode]


def _chains(arm, postures) -> np.ndarray:
    """The arm's base and points (..., n_points + 1, dim) of postures (..., n_joints)."""
    pts = arm.forward(postures)
    base = np.broadcast_to(arm.base, pts.shape[:-2] + (1, arm.dim))
    return np.concatenate([base, pts], axis=-2)


def _posture_axes(fig, pos, model):
    lim = model.arm.joint_limits
    ax = fig.add_subplot(*pos, projection="3d")
    ax.set_xlim(*lim[0])
    ax.set_ylim(*lim[1])
    ax.set_zlim(*lim[2])
    ax.set_xlabel("joint 1 (rad)")
    ax.set_ylabel("joint 2 (rad)")
    ax.set_zlabel("joint 3 (rad)")
    return ax


def _posture_coords(P: np.ndarray) -> np.ndarray:
    """Posture nodes as 3 coordinates for a 3-D plot (the first three joints; zeros pad)."""
    out = np.zeros((len(P), 3))
    k = min(3, P.shape[1])
    out[:, :k] = P[:, :k]
    return out


def plot_goal_manifold(model, target, out, mode: str = "STD", params=None, max_ghosts: int = 80) -> Path:
    """The goal manifold of a location target, projected into the workspace.

    Left: the hand location network, the location node l* nearest the target, and every
    posture node that planning activates for the target (Eq. 1 on the hand mapping column
    w[., l*]; which ones depends on `mode`) drawn as a ghost arm (arm.forward of the node's
    posture), darker for a stronger weight (at most `max_ghosts`, the strongest). Right:
    the same goal nodes in posture space among all posture nodes, coloured by weight.
    """
    plt = pyplot()
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    from .control import goal_set
    planar_only(model.arm, "goal manifold")
    g = goal_set(model, target, mode, params)
    arm, net, pn = model.arm, model.location_net, model.posture_net
    nodes, w = g.nodes, g.weights
    shown = nodes[:max_ghosts]
    t = g.target
    fig = plt.figure(figsize=(14, 6.5))
    ax = fig.add_subplot(1, 2, 1)
    _workspace(ax, arm)
    ax.add_collection(LineCollection(net.nodes[net.edges], colors=OKABE_ITO["grey"], linewidths=0.4, alpha=0.35))
    ax.plot(net.nodes[:, 0], net.nodes[:, 1], ".", color=OKABE_ITO["grey"], ms=3,
            label=f"hand location nodes and edges ({net.n_nodes})")
    chains = _chains(arm, pn.nodes[shown]) if len(shown) else np.zeros((0, arm.n_joints + 1, 2))
    wmax = max(float(w.max()), 1e-12) if len(w) else 1.0
    alphas = 0.15 + 0.6 * (w[: len(shown)] / wmax)
    for c, al in zip(chains, alphas):
        ax.plot(c[:, 0], c[:, 1], ".-", color=OKABE_ITO["blue"], lw=1.5, ms=4, alpha=float(al))
    if len(shown):
        ax.plot([], [], "-", color=OKABE_ITO["blue"], lw=1.2,
                label=f"goal posture nodes as ghost arms ({len(shown)}" + (f" of {len(nodes)})" if len(nodes) > len(shown) else ")"))
        ax.plot(chains[:, -1, 0], chains[:, -1, 1], "o", color=OKABE_ITO["sky"], ms=6, mec=OKABE_ITO["black"],
                mew=0.6, zorder=5, label="their hand positions")
    ln = net.nodes[g.location_node]
    ax.plot(ln[0], ln[1], "D", color=OKABE_ITO["orange"], ms=9, mec=OKABE_ITO["black"], zorder=6,
            label=f"nearest location node l* = {g.location_node}")
    tol = g.setup.params.tolerance
    ax.add_patch(Circle((t[0], t[1]), tol, fill=False, ls=":", color=OKABE_ITO["vermillion"], lw=1.5))
    ax.plot(t[0], t[1], "*", color=OKABE_ITO["vermillion"], ms=15, mec=OKABE_ITO["black"], zorder=7,
            label=f"target ({t[0]:.2f}, {t[1]:.2f}), tolerance {tol:g}")
    r = arm.reach * 1.05
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title(f"Goal manifold of target ({t[0]:.2f}, {t[1]:.2f}) in the workspace:\n"
                 f"{len(nodes)} posture node(s) activated ({_goal_set_words(g)}), drawn as ghost arms")

    ax2 = _posture_axes(fig, (1, 2, 2), model)
    P = _posture_coords(pn.nodes)
    ax2.scatter(P[:, 0], P[:, 1], P[:, 2], s=1, color=OKABE_ITO["grey"], alpha=0.25, depthshade=False,
                label=f"posture nodes ({pn.n_nodes})")
    if len(nodes):
        G = P[nodes]
        sc = ax2.scatter(G[:, 0], G[:, 1], G[:, 2], s=22, c=w, cmap="cividis", vmin=0, vmax=wmax,
                         edgecolors=OKABE_ITO["black"], linewidths=0.3, depthshade=False)
        ax2.scatter([], [], [], s=22, color=OKABE_ITO["grey"], edgecolors=OKABE_ITO["black"], linewidths=0.3,
                    label=f"goal posture nodes ({len(nodes)}), colour: weight")
        fig.colorbar(sc, ax=ax2, shrink=0.6, pad=0.1, label="mapping weight w[p, l*]")
    ax2.legend(loc="upper left", fontsize=7)
    ax2.set_title(f"The same goal nodes in posture space\n({pn.n_nodes} posture nodes, {model.steps:,} learning steps)")
    return save_figure(fig, out)


def plot_activity(model, target, out, mode: str = "STD", params=None, obstacles=(), start=None) -> Path:
    """The posture network with the activity that planning propagates for a location target.

    Left: every posture node in posture space (3-D scatter), coloured by its propagated
    activity a_p (Eq. 2, log scale: each hop away from the goal set multiplies it by
    gamma); nodes without activity (unreachable, or inhibited by obstacles) are grey
    crosses, goal nodes are outlined. Right: the same activity at each posture node's hand
    position (arm.forward of its posture) in the workspace, with the target, the obstacles
    and, if `start` is given, the start posture and the node the arm would start from.
    """
    planar_only(model.arm, "activity")
    plt = pyplot()
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Circle, Rectangle

    from .control import goal_set
    g = goal_set(model, target, mode, params, obstacles)
    p, act = g.setup.params, g.activity
    arm, pn = model.arm, model.posture_net
    on = act > 0
    goal = g.a_ext > 0
    norm = LogNorm(vmin=act[on].min(), vmax=act.max()) if on.any() else None
    P = _posture_coords(pn.nodes)
    H = arm.hand(pn.nodes)
    t = g.target
    q0 = None if start is None else arm.check_postures(start, "start posture")

    fig = plt.figure(figsize=(14, 6.5))
    ax = _posture_axes(fig, (1, 2, 1), model)
    off = ~on
    if off.any():
        ax.scatter(P[off, 0], P[off, 1], P[off, 2], s=6, marker="x", color=OKABE_ITO["grey"], alpha=0.6,
                   depthshade=False, label=f"no activity ({int(off.sum())}: unreachable or inhibited)")
    if on.any():
        sc = ax.scatter(P[on, 0], P[on, 1], P[on, 2], s=5, c=act[on], cmap="viridis", norm=norm, depthshade=False)
        fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.1,
                     label=f"propagated activity a_p (log scale; x gamma = {p.gamma:g} per hop)")
        ax.scatter(P[goal, 0], P[goal, 1], P[goal, 2], s=30, facecolors="none", edgecolors=OKABE_ITO["vermillion"],
                   linewidths=1.0, depthshade=False, label=f"goal nodes ({int(goal.sum())})")
    if q0 is not None:
        s3 = _posture_coords(q0[None])[0]
        ax.scatter([s3[0]], [s3[1]], [s3[2]], s=80, marker="*", color=OKABE_ITO["orange"],
                   edgecolors=OKABE_ITO["black"], depthshade=False, label="start posture")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(f"Posture network ({pn.n_nodes} nodes) with the activity propagated\n"
                 f"for target ({t[0]:.2f}, {t[1]:.2f}), {g.setup.mode}, gamma = {p.gamma:g}")

    ax2 = fig.add_subplot(1, 2, 2)
    _workspace(ax2, arm)
    if off.any():
        ax2.plot(H[off, 0], H[off, 1], "x", color=OKABE_ITO["grey"], ms=3, alpha=0.6)
    if on.any():
        order = np.argsort(act[on])
        ax2.scatter(H[on][order, 0], H[on][order, 1], s=7, c=act[on][order], cmap="viridis", norm=norm)
    for r in g.setup.rects:
        ax2.add_patch(Rectangle((r[0], r[1]), r[2] - r[0], r[3] - r[1], color=OKABE_ITO["black"], alpha=0.6))
    if len(g.setup.rects):
        ax2.plot([], [], "s", color=OKABE_ITO["black"], alpha=0.6, label="obstacles")
    ax2.add_patch(Circle((t[0], t[1]), p.tolerance, fill=False, ls=":", color=OKABE_ITO["vermillion"], lw=1.5))
    ax2.plot(t[0], t[1], "*", color=OKABE_ITO["vermillion"], ms=15, mec=OKABE_ITO["black"], zorder=7, label="target")
    if q0 is not None:
        c = _chains(arm, q0)
        k = int(np.argmin(np.sum((pn.nodes - q0) ** 2, axis=1)))
        ax2.plot(c[:, 0], c[:, 1], "o-", color=OKABE_ITO["orange"], lw=2.5, ms=4,
                 label=f"start posture (its node {k}: activity {act[k]:.3g})")
    r = arm.reach * 1.05
    ax2.set_xlim(-r, r)
    ax2.set_ylim(-r, r)
    ax2.legend(loc="lower left", fontsize=7)
    ax2.set_title("The same activity at each posture node's hand position\n(brighter: fewer hops to the goal set)")
    return save_figure(fig, out)


def plot_learning_curves(curve: dict, out) -> Path:
    """Network sizes against learning steps (left) and, if the curve was evaluated, the
    702-trial success and QoP against learning steps (right); see `learning_curve`."""
    plt = pyplot()
    evaluated = len(curve.get("eval_steps", ())) > 0
    fig, axes = plt.subplots(1, 2 if evaluated else 1, figsize=(13 if evaluated else 7, 5), squeeze=False)
    ax = axes[0, 0]
    colours = {"posture": OKABE_ITO["blue"], "hand": OKABE_ITO["vermillion"], "wrist": OKABE_ITO["green"],
               "elbow": OKABE_ITO["orange"]}
    styles = ["-", "--", "-.", ":"]
    steps = np.array(curve["steps"])
    for k, (name, counts) in enumerate(curve["nodes"].items()):
        label = "posture space" if name == "posture" else f"{name} location space"
        ax.plot(steps, counts, styles[k % 4], color=colours.get(name, OKABE_ITO["purple"]), lw=2,
                marker="o" if name in ("posture", "hand") else None, ms=3, label=f"{label} ({counts[-1]:,})")
    from matplotlib.ticker import FuncFormatter
    thousands = FuncFormatter(lambda v, _: f"{v:,.0f}")
    ax.xaxis.set_major_formatter(thousands)
    ax.set_xlabel("learning steps (motor babbling)")
    ax.set_ylabel("nodes")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"Network sizes during learning (seed {curve.get('seed', 0)}), nodes after {steps[-1]:,} steps")
    if evaluated:
        ax2 = axes[0, 1]
        es = np.array(curve["eval_steps"])
        ax2.plot(es, curve["reached"], "o-", color=OKABE_ITO["blue"], lw=2, label="reached (of 702)")
        ax2.set_xlim(ax.get_xlim())
        ax2.set_xticks([t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]])
        ax2.xaxis.set_major_formatter(thousands)
        ax2.set_xlabel("learning steps (motor babbling)")
        ax2.set_ylabel("trials reached (of 702)", color=OKABE_ITO["blue"])
        ax2.set_ylim(0, 702)
        ax2.grid(alpha=0.3)
        ax3 = ax2.twinx()
        ax3.plot(es, curve["qop"], "s--", color=OKABE_ITO["orange"], lw=1.5, label="QoP (successful trials)")
        ax3.set_ylabel("quality of path QoP (1 = straight)", color=OKABE_ITO["orange"])
        ax3.set_ylim(bottom=1.0)
        lines = ax2.get_lines() + ax3.get_lines()
        ax2.legend(lines, [ln.get_label() for ln in lines], fontsize=8, loc="lower right")
        ax2.set_title(f"{curve.get('mode', 'STD')} reaching on the 702 start-goal trials during learning")
    return save_figure(fig, out)
