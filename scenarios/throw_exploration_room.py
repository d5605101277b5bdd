"""How much room the throwing set-up leaves PoWER's generic exploration; prints JSON.

PoWER's generic Gaussian exploration in CDMP space perturbs the whole 164-vector
of the autoencoder paper's eq. 11: the weights of all six Cartesian DMP
dimensions (noise correlated along the basis functions,
:func:`kinpractice.latent.setup.exploration_matrix` over
:func:`kinpractice.tasks.throwing.latent.throw_blocks`), the start pose
and the goal pose. For each exploration step (``--sigma-weights``, with the
pose noises scaled along), ``--throws`` perturbed demonstrations are thrown per
seed (``--seeds``), with the arm in the physics. Reported per step and seed:
the fraction of failed throws and their reasons, how far the landings move from
the unperturbed throw's (mean, and the landing spread: standard deviations of x
and y), and the fraction of landed throws whose ball touched the robot (the
arm's links or the torso, from pybullet's contact points while the arm is in the
world; ``ball_touched_arm`` of the throw's measurements). The set-up has room to
explore at a step whose mean landing move is 0.1 m or more while at most 10 % of
the throws fail and few balls touch the robot.

Run: ``nice python scenarios/throw_exploration_room.py [--throws 200] [--seeds 0 1 2]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import Counter

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

from kinpractice.latent.setup import ExplorationConfig, exploration_matrix  # noqa: E402
from kinpractice.tasks.throwing.latent import throw_blocks, throw_layout  # noqa: E402
from kinpractice.tasks.throwing import ThrowingTask  # noqa: E402


def _reason(failure: str) -> str:
    """The kind of a failure message (its text up to the first colon or number)."""
    head = failure.split(":")[0]
    for token in ("at t=", "(", "arm_left"):
        head = head.split(token)[0]
    return head.strip()


def generic_noise(theta0, sigma_weights: float, sigma_pose_m: float, sigma_pose_rad: float,
                  smoothness: float = 3.0) -> np.ndarray:
    """M (164, 164): generic noise on the weights, the goal pose and the start pose."""
    config = ExplorationConfig(sigma={"weights": sigma_weights, "goal_position": sigma_pose_m,
                                      "goal_orientation": sigma_pose_rad, "start_position": sigma_pose_m,
                                      "start_orientation": sigma_pose_rad}, smoothness=smoothness)
    return exploration_matrix(theta0, throw_blocks(theta0, throw_layout(1.0)), config)


def measure(task, theta0, tau, query, m, throws: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    base = task.execute_vector(theta0, query, seed=seed, tau=tau)
    if base.failed:
        raise RuntimeError(f"the unperturbed throw failed: {base.failure}")
    p0 = np.array([base.measurements["landing_x"], base.measurements["landing_y"]])
    reasons: Counter = Counter()
    landings, touched = [], 0
    for k in range(throws):
        theta = theta0 + m @ rng.standard_normal(164)
        out = task.execute_vector(theta, query, seed=seed * 100_000 + k, tau=tau)
        if out.failed:
            reasons[_reason(out.failure)] += 1
            continue
        landings.append([out.measurements["landing_x"], out.measurements["landing_y"]])
        touched += int(out.measurements.get("ball_touched_arm", 0.0) > 0)
    landings = np.array(landings).reshape(-1, 2)
    moves = np.linalg.norm(landings - p0, axis=1)
    return {
        "seed": seed,
        "throws": throws,
        "failure_fraction": round(sum(reasons.values()) / throws, 4),
        "failure_reasons": dict(reasons.most_common()),
        "landing_move_mean_m": round(float(moves.mean()), 4) if len(moves) else None,
        "landing_spread_xy_m": np.round(landings.std(axis=0), 4).tolist() if len(moves) else None,
        "ball_touched_arm_fraction": round(touched / max(len(moves), 1), 4),
        "unperturbed_landing_xy_m": np.round(p0, 4).tolist(),
        "unperturbed_ball_touched_arm": bool(base.measurements.get("ball_touched_arm", 0.0) > 0),
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--throws", type=int, default=200, help="perturbed throws per step and seed")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--sigma-weights", type=float, nargs="+", default=[0.005, 0.01, 0.015, 0.02],
                    help="weight noise, fraction of each dimension's largest weight")
    ap.add_argument("--pose-m-per-weight", type=float, default=0.1,
                    help="start and goal position noise (m) per unit of sigma-weights")
    ap.add_argument("--pose-rad-per-weight", type=float, default=0.2,
                    help="start and goal orientation noise (rad) per unit of sigma-weights")
    args = ap.parse_args(argv)
    if args.throws < 1:
        ap.error("--throws must be >= 1")
    task = ThrowingTask()
    demo = task.demonstrate(seed=0)
    theta0, tau = demo.dmp.to_vector(), float(demo.dmp.tau)
    base = task.execute_vector(theta0, task.query_for_target([0.6, 0.0]), seed=0, tau=tau)
    query = task.query_for_target([base.measurements["landing_x"], base.measurements["landing_y"]])
    rows = []
    for sw in args.sigma_weights:
        m = generic_noise(theta0, sw, sw * args.pose_m_per_weight, sw * args.pose_rad_per_weight)
        per_seed = [measure(task, theta0, tau, query, m, args.throws, seed) for seed in args.seeds]
        rows.append({
            "sigma_weights": sw,
            "sigma_pose_m": sw * args.pose_m_per_weight,
            "sigma_pose_rad": sw * args.pose_rad_per_weight,
            "failure_fraction_mean": round(float(np.mean([r["failure_fraction"] for r in per_seed])), 4),
            "landing_move_mean_m": round(float(np.mean([r["landing_move_mean_m"] or 0.0 for r in per_seed])), 4),
            "per_seed": per_seed,
        })
    result = {"scenario": "throw_exploration_room", "query": np.round(query, 4).tolist(), "steps": rows,
              "target": {"max_failure_fraction": 0.1, "min_landing_move_m": 0.1}}
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
