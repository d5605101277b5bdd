"""One IK kernel (sim.kinematics.FastIK) under KinematicChain.ik and the throw's joint paths."""

import numpy as np

from kinpractice.sim.kinematics import KinematicChain, fast_ik, fk_matrices
from kinpractice.primitives.quaternion import matrix_from_quaternion


def test_chain_ik_is_the_kernel_and_reaches_poses():
    chain = KinematicChain()
    rng = np.random.default_rng(4)
    for _ in range(10):
        q_true = rng.uniform(chain.lower * 0.6, chain.upper * 0.6)
        p, quat = chain.fk(q_true)
        seed = np.clip(q_true + rng.normal(0.0, 0.2, 7), chain.lower, chain.upper)
        res = chain.ik(p, quat, seed, restarts=0)
        # Converged to the default tolerances (0.1 mm, 1 mrad) and really at the pose.
        assert res.success and res.position_error_m <= 1e-4 and res.orientation_error_rad <= 1e-3
        p2, quat2 = chain.fk(res.q)
        assert np.linalg.norm(p2 - p) <= 1e-4 + 1e-12
        # The same floats as the kernel called directly (KinematicChain.ik adds nothing of its own).
        q, pe, re, it = fast_ik(chain, 0.05, 0.2).solve_counted(p, matrix_from_quaternion(quat), seed, 200, 1e-4, 1e-3)
        assert np.array_equal(q, res.q) and pe == res.position_error_m and it == res.iterations
    # Position-only IK: orientation free, error reported as 0.
    res = chain.ik(np.array([0.3, 0.3, 0.9]), None, np.zeros(7))
    assert res.success and res.orientation_error_rad == 0.0
    assert np.linalg.norm(chain.fk(res.q)[0] - [0.3, 0.3, 0.9]) <= 1e-4 + 1e-12


def test_kernel_jacobian_and_batched_fk_agree_with_the_chain():
    chain = KinematicChain()
    q = np.random.default_rng(1).uniform(chain.lower, chain.upper, size=(20, 7))
    p, r = fk_matrices(chain, q)
    kernel = fast_ik(chain)
    for k in range(20):
        t = chain.joint_frames(q[k])[7]
        pk, rk, jk = kernel.fk_jacobian(q[k])
        # Products of ~8 unit-size transforms: rounding, 1e-12 m / 1e-12.
        assert np.abs(pk - t[:3, 3]).max() < 1e-12 and np.abs(rk - t[:3, :3]).max() < 1e-12
        assert np.abs(p[k] - t[:3, 3]).max() < 1e-12 and np.abs(r[k] - t[:3, :3]).max() < 1e-12
        assert np.abs(jk - chain.jacobian(q[k])).max() < 1e-12
