"""The scripted teacher of the throw: kinesthetic guiding of a flick, fitted as a Cartesian DMP.

The virtual hand (:class:`kinpractice.teach.Teacher`) grabs the compliant arm
at the start pose and pulls its flange along the flick: the flange path of a
minimum-jerk elbow flexion from ``DEMO_Q_START`` to ``DEMO_Q_END`` in
``DEMO_FLICK_S`` seconds, held still for ``DEMO_HOLD_S``. The arm moves
because it is pushed (:func:`kinpractice.teach.guide`), so the recording is
what the arm did, not the script. The recording is taken in task space (the
spoon frame S, the flange pose times ``SPOON_IN_FLANGE``) from the end of the
lead-in and fitted as a Cartesian DMP with 25 basis functions (the autoencoder paper's 164
parameters).

During the guiding the spoon and ball are not simulated (the 0.1 kg spoon is
negligible against the hand's spring); the demonstration's throw is its replay
through :meth:`ThrowingTask.execute`, which lands the ball at a definite spot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinpractice.primitives.quaternion import matrix_from_quaternion, quaternion_continuous, quaternion_from_matrix

#: The hand: stiffer than the teach module's default (600 N/m), as a flick is fast; the
#: rotational spring is soft and well damped, because a stiff one whips the light
#: wrist past its 1.76 rad/s limit (tried: 40 N m/rad lets joint 7 reach 1.07-1.5x its
#: limit). Values: N/m, N s/m, N m/rad, N m s/rad.
HAND_STIFFNESS = dict(stiffness_n_m=2000.0, damping_ns_m=80.0, rot_stiffness_nm_rad=20.0, rot_damping_nms_rad=1.0)

#: Joint damping of the compliant arm while guided, N m s/rad: the wrist gets more than
#: the sim default (0.2) so the quick flick does not whip it past its 1.76 rad/s limit;
#: still below I/dt (~1.2 for the wrist's 0.005 kg m^2 at 1/240 s), where explicit damping is stable.
COMPLIANT_DAMPING = np.array([1.0, 1.0, 0.5, 0.5, 0.6, 0.6, 0.6])


@dataclass
class ThrowDemonstration:
    """A demonstrated throw.

    Attributes
    ----------
    recording : kinpractice.teach.Recording
        Joint states and flange poses as recorded, lead-in included.
    t_s : ndarray (n,)
        From the end of the lead-in (the start of the flick), seconds.
    positions_m : ndarray (n, 3)
        Spoon-frame positions.
    quats_wxyz : ndarray (n, 4)
        Spoon-frame orientations, sign-continuous.
    dmp : CartesianDMP
        Fitted with 25 basis functions; ``dmp.to_vector()`` has 164 values.
    seed : int
    """

    recording: object
    t_s: np.ndarray
    positions_m: np.ndarray
    quats_wxyz: np.ndarray
    dmp: object
    seed: int


#: Joint angles (rad) at the start of the demonstrated throw: upper arm hanging and
#: rolled so the elbow bends backwards-up; forearm and spoon pointing back, cup level.
DEMO_Q_START = np.array([-0.5, 0.1, -2.35, -1.4, 0.0, 0.0, 0.0])
#: ... and at its end: the elbow flexed almost to its limit (-2.356 rad), forearm and spoon
#: pointing up and back. The swing sets whether the ball clears the robot's own shoulder: the
#: ball flies forward over it, and with the earlier end at -2.25 rad it is released going
#: almost straight up and drops on the shoulder; at -2.3 rad it is released
#: at about 2.8 m/s and flies clear of the arm.
DEMO_Q_END = np.array([-0.5, 0.1, -2.35, -2.3, 0.0, 0.0, 0.0])
#: Duration of the demonstrated flick, seconds, and the still hold after it. The arm's
#: elbow motor (17.9 N m) saturates in the flick, so its speed is bounded on both sides:
#: a slower flick drops the ball on the shoulder, a faster one lags its path by more.
#: With the torso leaning forward (``arm_path.ARM_BASE_PITCH_RAD``), 130 steps (0.542 s)
#: lag by 0.018-0.032 rad and the ball clears the shoulder with the teacher's hand
#: variations of seeds 0-4. Flick and hold are whole steps, so the recording lasts
#: exactly the DMP's tau.
DEMO_FLICK_S = 130 / 240
DEMO_HOLD_S = 0.25


#: The hand first holds the arm still at the start pose: grabbing the compliant arm
#: shakes the wrist for ~0.2 s; the recording used for the DMP starts after this lead-in.
LEAD_IN_S = 0.4


def scripted_joint_path(t_s: np.ndarray) -> np.ndarray:
    """The teacher's script in joint space (radians) at times ``t_s``: lead-in hold, minimum jerk, hold."""
    u = np.clip((np.asarray(t_s, dtype=float) - LEAD_IN_S) / DEMO_FLICK_S, 0.0, 1.0)
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    return DEMO_Q_START + (DEMO_Q_END - DEMO_Q_START) * s[..., None]


def demonstrate_throw(task, seed: int = 0) -> ThrowDemonstration:
    """Guide the arm through the flick, record it, fit the CDMP (``seed`` drives the hand's variation)."""
    from kinpractice.primitives import CartesianDMP
    from kinpractice.sim import Arm, PhysicsSettings, World
    from kinpractice.tasks.throwing.arm_path import ARM_BASE_POSITION_M, ARM_BASE_QUAT_WXYZ, SPOON_IN_FLANGE
    from kinpractice.teach import Recorder, Teacher, guide

    dt = task.scene.timestep_s
    settings = PhysicsSettings(timestep_s=dt, solver_iterations=task.scene.solver_iterations)
    with World(settings=settings) as world:
        arm = Arm(world, base_position_m=ARM_BASE_POSITION_M, base_quat_wxyz=ARM_BASE_QUAT_WXYZ, q_init=DEMO_Q_START)
        chain = arm.chain

        def hand_path(t):
            q = scripted_joint_path(np.array([t]))[0]
            return chain.fk(q)

        duration = LEAD_IN_S + DEMO_FLICK_S + DEMO_HOLD_S
        teacher = Teacher(path=hand_path, path_duration_s=duration, final_hold_s=0.0, rng=seed, **HAND_STIFFNESS)
        recorder = Recorder(rate_hz=round(1.0 / dt))
        recording = guide(world, arm, teacher, recorder, compliant_damping_nms_rad=COMPLIANT_DAMPING,
                          max_duration_s=duration)
    # Task space: the spoon frame S = flange * SPOON_IN_FLANGE, from the end of the lead-in.
    keep = np.asarray(recording.t) >= LEAD_IN_S - 1e-9
    t = np.asarray(recording.t)[keep] - LEAD_IN_S
    rot = matrix_from_quaternion(recording.tool_quat[keep]) @ SPOON_IN_FLANGE[:3, :3]
    quats = quaternion_continuous(quaternion_from_matrix(rot))
    positions = recording.tool_pos[keep] + rot @ SPOON_IN_FLANGE[:3, 3]
    dmp = CartesianDMP.fit(t, positions, quats, n_basis=25)
    return ThrowDemonstration(recording=recording, t_s=t, positions_m=positions, quats_wxyz=quats, dmp=dmp, seed=seed)
