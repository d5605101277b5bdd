"""Tour of the movement primitives on synthetic demonstrations; writes a PNG and a JSON summary.

1. Joint-space DMP (structured-exploration paper eqs. 2-5) on a 7-DoF demonstration: reproduction
   error for N = 10, 20, 40 basis functions.
2. Modulation: a new goal, twice the duration (same path at half speed), and
   an on-line goal switch half way through with the ``step`` API.
3. Cartesian DMP (autoencoder paper eqs. 1-8) on a throw-like pose demonstration:
   position and orientation error, quaternion norm, and the 164-long throw
   vector round trip.

Run: ``python scenarios/dmp_demo.py --out /tmp/dmp_demo`` (a few seconds).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from kinpractice.commands.demo import synthetic_demonstration
from kinpractice.primitives import DMP, CartesianDMP, qangle, qmul, quaternion_from_rotvec


def cartesian_demonstration(duration: float = 1.2, rate_hz: float = 500.0):
    """Positions (metres) and orientations (w, x, y, z) of a throw-like swing, at rest at both ends."""
    t = np.arange(int(round(duration * rate_hz)) + 1) / rate_hz
    s = t / t[-1]
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    bump = np.sin(np.pi * s) ** 2
    pos = np.stack([0.4 * mj, 0.2 * bump, 0.1 * mj + 0.05 * np.sin(np.pi * s) ** 3], axis=1)
    q = qmul(quaternion_from_rotvec(np.stack([1.2 * mj, 0.5 * bump, -0.8 * mj], axis=1)),
             quaternion_from_rotvec(np.array([0.3, -0.2, 0.5])))
    return t, pos, q


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="output directory (dmp_tour.png, dmp_tour.json)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary: dict = {}
    t, y = synthetic_demonstration(duration=2.0, rate_hz=500.0)
    dt = t[1] - t[0]
    span = float(np.ptp(y, axis=0).mean())
    summary["joint_relative_rms_error_by_n_basis"] = {
        n: float(np.sqrt(np.mean((DMP.fit(t, y, n_basis=n).rollout(dt=dt).y[: len(t)] - y) ** 2)) / span)
        for n in (10, 20, 40)
    }
    dmp = DMP.fit(t, y, n_basis=20)
    new_goal = dmp.goal + np.array([0.2, -0.1, 0.15, 0.1, -0.2, 0.05, 0.1])
    moved = dmp.rollout(dt=dt, duration=3 * dmp.tau, goal=new_goal)
    slow = dmp.rollout(dt=dt, tau=2 * dmp.tau)
    base = dmp.rollout(dt=dt)
    summary["new_goal_end_error_rad_at_3_tau"] = float(np.abs(moved.y[-1] - new_goal).max())
    summary["double_tau_path_difference_rad"] = float(np.abs(slow.y[::2] - base.y).max())

    state = dmp.initial_state()
    switched = [state.y]
    n_steps = int(round(3 * dmp.tau / dt))
    for k in range(n_steps):
        state = dmp.step(state, dt, goal=new_goal if k * dt >= 0.5 * dmp.tau else None)
        switched.append(state.y)
    switched = np.array(switched)
    summary["online_switch_end_error_rad_at_3_tau"] = float(np.abs(switched[-1] - new_goal).max())

    tc, pos, quat = cartesian_demonstration()
    cdmp = CartesianDMP.fit(tc, pos, quat, n_basis=25)
    ctraj = cdmp.rollout(dt=tc[1] - tc[0])
    vector = cdmp.to_vector()
    summary["cartesian"] = {
        "position_max_error_m": float(np.abs(ctraj.positions - pos).max()),
        "orientation_max_error_rad": float(qangle(ctraj.quaternions, quat).max()),
        "quaternion_norm_max_deviation": float(np.abs(np.linalg.norm(ctraj.quaternions, axis=1) - 1).max()),
        "throw_vector_length": int(vector.size),
        "throw_vector_roundtrip_exact": bool(np.array_equal(
            CartesianDMP.from_vector(vector, cdmp.tau).to_vector(), vector)),
    }

    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    j = 0
    axes[0, 0].plot(t, y[:, j], color="0.3", lw=2.5, label="demonstration")
    axes[0, 0].plot(base.t, base.y[:, j], "--", color="tab:orange", label="DMP, N = 20")
    axes[0, 0].plot(moved.t, moved.y[:, j], color="tab:blue", label="new goal")
    axes[0, 0].plot(slow.t, slow.y[:, j], color="tab:green", label="2 tau")
    axes[0, 0].plot(np.arange(len(switched)) * dt, switched[:, j], color="tab:red", label="goal switched at tau/2")
    axes[0, 0].set_xlabel("time [s]")
    axes[0, 0].set_ylabel("q1 [rad]")
    axes[0, 0].legend(fontsize=8)
    ns = list(summary["joint_relative_rms_error_by_n_basis"])
    axes[0, 1].semilogy(ns, [summary["joint_relative_rms_error_by_n_basis"][n] for n in ns], "o-")
    axes[0, 1].set_xlabel("basis functions per joint")
    axes[0, 1].set_ylabel("RMS error / joint range")
    for i, name in enumerate("xyz"):
        axes[1, 0].plot(tc, pos[:, i], color="0.3", lw=2.5)
        axes[1, 0].plot(ctraj.t, ctraj.positions[:, i], "--", label=f"{name}")
    axes[1, 0].set_xlabel("time [s]")
    axes[1, 0].set_ylabel("position [m]")
    axes[1, 0].legend(fontsize=8)
    axes[1, 1].plot(ctraj.t, qangle(ctraj.quaternions, quat))
    axes[1, 1].set_xlabel("time [s]")
    axes[1, 1].set_ylabel("orientation error [rad]")
    fig.tight_layout()
    fig.savefig(out / "dmp_tour.png", dpi=100)
    plt.close(fig)
    (out / "dmp_tour.json").write_text(json.dumps(summary, indent=2))
    json.dump(summary, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
