"""Figs. 3-6 of the structured-exploration paper, regenerated from a knowledge database (matplotlib, PNG).

- Fig. 3: trajectories of the joint that moves most, at 9 positions (a 3 x 3
  grid over the first two query dimensions), demonstrated (red) vs
  practised (blue).
- Fig. 4: the same movements in Cartesian space (tool position by forward
  kinematics of the joint trajectories).
- Fig. 5: terminal reward R at the test queries, with the demonstrations'
  database and after the expansion.
- Fig. 6: generalized trajectories (black) with their nearest neighbours in
  the database (colour).

Every function takes plain data (movements, evaluation results) and writes
one PNG, returning its path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = [
    "joint_path",
    "most_moving_joint",
    "fig3_joint_trajectories",
    "fig4_cartesian_paths",
    "fig5_rewards",
    "fig6_generalized",
]

DEMO_COLOR = "tab:red"
LEARNED_COLOR = "tab:blue"


def _figure(**kwargs):
    """A figure bound to no GUI backend (it draws with Agg when saved), so it leaves the user's backend alone."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def _line(**kwargs):
    from matplotlib.lines import Line2D

    return Line2D([], [], **kwargs)


def joint_path(movement) -> tuple[np.ndarray, np.ndarray]:
    """Times (T,) s and joint positions (T, dof) rad of a database movement.

    The executed (``t``, ``q``) or recorded (``t``, ``y``) trajectory when the movement has
    one, else the rollout of its DMP at 100 Hz.
    """
    tr = movement.trajectory or {}
    # Executed rollouts store the measured joint angles as "q", teachers' recordings as "y".
    for key in ("q", "y"):
        if "t" in tr and key in tr and np.ndim(tr[key]) == 2 and len(tr["t"]) == len(tr[key]) > 1:
            return np.asarray(tr["t"], dtype=float), np.asarray(tr[key], dtype=float)
    from kinpractice.learn import dmp_from_movement

    dmp = dmp_from_movement(movement)
    r = dmp.rollout(0.01, dmp.tau)
    return r.t, r.y


def most_moving_joint(paths) -> int:
    """Index of the joint with the largest mean range of motion over ``paths`` [(t, q), ...]."""
    ranges = np.mean([np.ptp(q, axis=0) for _, q in paths], axis=0)
    return int(np.argmax(ranges))


def _label(space, q, dims=None) -> str:
    dims = range(len(q)) if dims is None else dims
    return ", ".join(f"{space.names[d]}={q[d]:.3g} {space.units[d]}" for d in dims)


def fig3_joint_trajectories(demos, learned, query_space, path) -> Path:
    """Fig. 3: the most-moving joint at 9 positions, demonstrated (red) vs practised (blue).

    The positions are the cells of a 3 x 3 grid over the first two query
    dimensions (the glass position for pouring); every movement is drawn in
    the cell whose centre is nearest its query (normalized units).
    """
    movements = [(mv, True) for mv in demos] + [(mv, False) for mv in learned]
    if not movements:
        raise ValueError("fig3 needs at least one movement")
    paths = [joint_path(mv) for mv, _ in movements]
    j = most_moving_joint(paths)
    dims = [0, 1] if query_space.dim >= 2 else [0, 0]
    unit = np.array([query_space.normalize(mv.query)[dims] for mv, _ in movements])
    lo, hi = unit.min(axis=0), unit.max(axis=0)
    centres = [(lo[0] + (hi[0] - lo[0]) * a, lo[1] + (hi[1] - lo[1]) * b) for b in (1.0, 0.5, 0.0)
               for a in (0.0, 0.5, 1.0)]
    cell = np.argmin(np.linalg.norm(unit[:, None, :] - np.array(centres)[None], axis=-1), axis=1)
    fig = _figure(figsize=(11, 8.5))
    axes = fig.subplots(3, 3, sharex=True, sharey=True)
    for c, ax in enumerate(axes.flat):
        centre = query_space.denormalize(np.r_[centres[c], np.full(query_space.dim - 2, 0.5)]
                                         if query_space.dim > 2 else np.array(centres[c][: query_space.dim]))
        for (mv, is_demo), (t, q), k in zip(movements, paths, cell):
            if k == c:
                ax.plot(t, q[:, j], color=DEMO_COLOR if is_demo else LEARNED_COLOR, lw=1.6 if is_demo else 1.0,
                        alpha=1.0 if is_demo else 0.8)
        ax.set_title(_label(query_space, centre, dims[:2] if query_space.dim >= 2 else [0]), fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel(f"joint {j + 1} (rad)")
    handles = [_line(color=DEMO_COLOR, lw=1.6, label=f"demonstrated ({len(demos)})"),
               _line(color=LEARNED_COLOR, lw=1.0, label=f"practised ({len(learned)})")]
    fig.legend(handles=handles, loc="upper center", ncol=2, bbox_to_anchor=(0.5, 0.955))
    fig.suptitle(f"Fig. 3: joint {j + 1} (the one moving most) at 9 positions: demonstrated vs practised movements")
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def fig4_cartesian_paths(demos, learned, cartesian_path, path) -> Path | None:
    """Fig. 4: tool paths in 3-D (forward kinematics of the joint trajectories); None if no FK."""
    if cartesian_path is None:
        return None
    first = cartesian_path(joint_path((list(demos) + list(learned))[0])[1])
    if first is None:
        return None
    fig = _figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    for group, color, lw, label in ((learned, LEARNED_COLOR, 0.9, "practised"), (demos, DEMO_COLOR, 1.8, "demonstrated")):
        for i, mv in enumerate(group):
            p = np.asarray(cartesian_path(joint_path(mv)[1]))
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color, lw=lw, alpha=0.85,
                    label=f"{label} ({len(group)})" if i == 0 else None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left")
    ax.set_title("Fig. 4: tool paths by forward kinematics of the joint trajectories")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def _groups(test_queries, space, max_groups: int = 4):
    """Column groups of test queries by their values in dimensions 2.. (e.g. the volume v)."""
    if space.dim <= 2:
        return [(np.arange(len(test_queries)), "")]
    rest = np.round(np.asarray(test_queries)[:, 2:], 9)
    keys, inverse = np.unique(rest, axis=0, return_inverse=True)
    inverse = np.reshape(inverse, -1)
    if len(keys) > max_groups:
        return [(np.arange(len(test_queries)), "all test queries")]
    return [(np.flatnonzero(inverse == g), _label(space, np.r_[0.0, 0.0, key], range(2, space.dim)))
            for g, key in enumerate(keys)]


def fig5_rewards(test_queries, before, after, demo_queries, query_space, path) -> Path:
    """Fig. 5: reward R at the test queries before (top) and after (bottom) the expansion.

    ``before`` and ``after`` are :func:`evaluate_generalization` results at
    ``test_queries``; demonstrations are blue stars. Columns split the test
    queries by their remaining query dimensions (for pouring the volume v).
    """
    tq = np.asarray(test_queries, dtype=float)
    dq = np.asarray(demo_queries, dtype=float)
    groups = _groups(tq, query_space)
    fig = _figure(figsize=(max(7.5, 4.6 * len(groups) + 1.4), 9.0), layout="constrained")
    axes = fig.subplots(2, len(groups), squeeze=False)
    y_dim = 1 if query_space.dim >= 2 else 0
    sc = None
    for r, (res, when) in enumerate(((before, "before"), (after, "after"))):
        rewards = np.array([row["reward"] for row in res["queries"]])
        for c, (idx, title) in enumerate(groups):
            ax = axes[r, c]
            ax.scatter(dq[:, 0], dq[:, y_dim], marker="*", s=220, color="tab:blue", edgecolor="k",
                       label="demonstrations", zorder=3)
            sc = ax.scatter(tq[idx, 0], tq[idx, y_dim], c=rewards[idx], cmap="RdYlGn", vmin=0.0, vmax=1.0, s=160,
                            edgecolor="k", zorder=4)
            for i in idx:
                ax.annotate(f"{rewards[i]:.2f}", (tq[i, 0], tq[i, y_dim]), textcoords="offset points", xytext=(0, 9),
                            ha="center", fontsize=8)
            ax.set_xlabel(f"{query_space.names[0]} ({query_space.units[0]})")
            ax.set_ylabel(f"{query_space.names[y_dim]} ({query_space.units[y_dim]})")
            ax.set_title(f"{when}: {res['examples']} examples, mean R {np.mean(rewards[idx]):.2f}"
                         + (f"\n{title}" if title else ""), fontsize=10)
            ax.grid(alpha=0.3)
            ax.margins(0.15)
    axes[0, 0].legend(loc="lower left", fontsize=8)
    fig.colorbar(sc, ax=axes, shrink=0.8, label="terminal reward R (0 to 1)")
    fig.suptitle("Fig. 5: reward of generalization at in-between test queries,\nbefore (top) and after (bottom) practice")
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def fig6_generalized(generalizer, examples, test_queries, query_space, path, n_queries: int = 3,
                     n_neighbours: int = 3) -> Path:
    """Fig. 6: generalized trajectories G(q) (black) and the nearest database movements (colour).

    For ``n_queries`` of the test queries (spread over the list), the
    most-moving joint of G(q) and of the ``n_neighbours`` database movements
    whose queries are nearest (normalized units).
    """
    tq = np.asarray(test_queries, dtype=float)
    picks = np.unique(np.linspace(0, len(tq) - 1, min(n_queries, len(tq))).round().astype(int))
    ex_paths = [joint_path(mv) for mv in examples]
    j = most_moving_joint(ex_paths)
    ex_unit = np.array([query_space.normalize(mv.query) for mv in examples])
    fig = _figure(figsize=(5.2 * len(picks), 4.6))
    axes = fig.subplots(1, len(picks), squeeze=False)
    from matplotlib import colormaps

    colors = colormaps["tab10"](np.arange(n_neighbours) + 1)
    for ax, i in zip(axes[0], picks):
        q = tq[i]
        d = np.linalg.norm(ex_unit - query_space.normalize(q), axis=1)
        for c, k in enumerate(np.argsort(d)[:n_neighbours]):
            t, y = ex_paths[k]
            ax.plot(t, y[:, j], color=colors[c], lw=1.2,
                    label=f"{examples[k].source} at {np.round(examples[k].query, 3).tolist()}")
        dmp = generalizer.predict(q)
        r = dmp.rollout(0.01, dmp.tau)
        ax.plot(r.t, r.y[:, j], color="k", lw=2.2, label="generalized G(q)")
        ax.set_title(f"q = {np.round(q, 3).tolist()}", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"joint {j + 1} (rad)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"Fig. 6: generalized trajectories (black) and the {n_neighbours} nearest database movements, joint {j + 1}"
                 f"\n(query: {', '.join(f'{n} ({u})' for n, u in zip(query_space.names, query_space.units))})",
                 fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
