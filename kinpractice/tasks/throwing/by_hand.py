"""Teaching the throw by hand: the throwing scene as a :class:`kinpractice.teach.by_hand.TeachingScene`.

The arm starts at the demonstration's start pose (``DEMO_Q_START``) holding
the spoon (its handle and cup as one rigid body of the spoon's geometry and
mass, welded to the flange; no collisions, as the scripted teacher's guiding
does not simulate the spoon either), with the basket drawn at the query. The
arm is compliant with the spoon as its payload model. When a take ends, the
spoon-frame path of the recording is fitted as a Cartesian DMP (25 basis
functions, as the scripted teacher's, :mod:`~kinpractice.tasks.throwing.teacher`)
and thrown by :meth:`~kinpractice.tasks.throwing.task.ThrowingTask.execute` at
the query, with the elastic spoon and the ball: the landing, its error and the
reward are shown and the ball's flight is drawn. Saving stores it as
``record throwing`` does: the query of a demonstrated throw is where its ball
landed (``extra`` keeps the basket's query).
"""

from __future__ import annotations

import numpy as np

from kinpractice.teach.by_hand import GuiView


def throwing_view(target_xy_m) -> GuiView:
    """The GUI camera for teaching the throw: from the side, the arm and the basket in view."""
    mid = 0.5 * np.asarray(target_xy_m, dtype=float)
    return GuiView(target_m=(float(mid[0]), float(mid[1]), 0.75), distance_m=1.9, yaw_deg=150.0, pitch_deg=-20.0)


def spoon_path_from_recording(recording):
    """Spoon-frame (S = flange * SPOON_IN_FLANGE) positions (n, 3) m and sign-continuous quaternions (n, 4)."""
    from kinpractice.primitives.quaternion import matrix_from_quaternion, quaternion_continuous, quaternion_from_matrix
    from kinpractice.tasks.throwing.arm_path import SPOON_IN_FLANGE

    rot = matrix_from_quaternion(recording.tool_quat) @ SPOON_IN_FLANGE[:3, :3]
    quats = quaternion_continuous(quaternion_from_matrix(rot))
    positions = recording.tool_pos + rot @ SPOON_IN_FLANGE[:3, 3]
    return positions, quats


def _rigid_spoon(client, spec) -> tuple[int, float, np.ndarray]:
    """A rigid body of the spoon's handle and cup in the spoon frame S; returns (body, mass kg, CoM in S m)."""
    hx, hy, hz = spec.cup_half_extents_m
    half_len = 0.5 * spec.handle_length_m
    halves = [[half_len, 0.01, 0.005], [hx, hy, hz]]
    centres = [[half_len, 0.0, 0.0], [spec.handle_length_m + hx, 0.0, 0.0]]
    mass = spec.handle_mass_kg + spec.cup_mass_kg
    com = (spec.handle_mass_kg * np.array(centres[0]) + spec.cup_mass_kg * np.array(centres[1])) / mass
    col = client.createCollisionShapeArray([client.GEOM_BOX] * 2, halfExtents=halves,
                                           collisionFramePositions=[list(np.array(c) - com) for c in centres])
    vis = client.createVisualShapeArray([client.GEOM_BOX] * 2, halfExtents=halves,
                                        visualFramePositions=[list(np.array(c) - com) for c in centres],
                                        rgbaColors=[[0.55, 0.35, 0.2, 1], [0.75, 0.75, 0.8, 1]])
    body = client.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis)
    client.setCollisionFilterGroupMask(body, -1, 0, 0)
    return body, mass, com


class ThrowingTeachingScene:
    """One take's throwing scene: the compliant arm with the spoon at the start pose, the basket at the query.

    Parameters
    ----------
    task : ThrowingTask
    query : array (2,)
        Basket distance (m) and angle (rad); validated.
    kb : KnowledgeBase
    seed : int
        Seed of the replayed throw (the ball's placement in the cup).
    gui : bool or None
    """

    def __init__(self, task, query, kb, seed: int = 0, gui: bool | None = None):
        from kinpractice.primitives.quaternion import quaternion_from_matrix
        from kinpractice.sim import Arm, PhysicsSettings, World
        from kinpractice.tasks.throwing.arm_path import ARM_BASE_POSITION_M, ARM_BASE_QUAT_WXYZ, SPOON_IN_FLANGE
        from kinpractice.tasks.throwing.task import DEMO_Q_START
        from kinpractice.tasks.throwing.teacher import COMPLIANT_DAMPING

        self.task = task
        self.query = task.query_space.validate(np.asarray(query, dtype=float))
        self.target_xy = task.target_xy(self.query)
        self.kb = kb
        self.seed = int(seed)
        self.view = throwing_view(self.target_xy)
        settings = PhysicsSettings(timestep_s=task.scene.timestep_s, solver_iterations=task.scene.solver_iterations)
        self.world = World(gui=gui, settings=settings)
        try:
            c = self.world.client
            self.arm = Arm(self.world, base_position_m=ARM_BASE_POSITION_M, base_quat_wxyz=ARM_BASE_QUAT_WXYZ,
                           q_init=DEMO_Q_START)
            body, mass, com_s = _rigid_spoon(c, task.scene.spoon)
            com_in_flange = SPOON_IN_FLANGE[:3, :3] @ com_s + SPOON_IN_FLANGE[:3, 3]
            self.arm.attach_tool(body, com_in_flange, quaternion_from_matrix(SPOON_IN_FLANGE[:3, :3]))
            self.arm.set_payload(mass, com_in_flange)
            basket = task.scene.basket_at(self.target_xy)
            vis = c.createVisualShape(c.GEOM_CYLINDER, radius=basket.outer_radius_m, length=basket.height_m,
                                      rgbaColor=[0.2, 0.5, 0.9, 0.6])
            c.createMultiBody(baseMass=0.0, baseVisualShapeIndex=vis,
                              basePosition=[*map(float, self.target_xy), 0.5 * basket.height_m])
            self.arm.set_compliant(COMPLIANT_DAMPING)
        except BaseException:
            self.world.close()
            raise
        self.dmp = None
        self.outcome = None

    def end_take(self, recording) -> str:
        """Fit the spoon path as a CDMP and throw it at the query; the landing and the reward."""
        from kinpractice.primitives import CartesianDMP

        self.arm.hold()
        positions, quats = spoon_path_from_recording(recording)
        self.dmp = CartesianDMP.fit(recording.t, positions, quats, n_basis=25)
        self.outcome = out = self.task.execute(self.dmp, self.query, seed=self.seed)
        recording.info["live_reward"] = float(out.reward)
        if out.failed:
            return f"R = 0: the throw failed ({out.failure})"
        m = out.measurements
        if self.world.gui and len(out.trajectory.get("ball_pos", ())) > 1:
            ball = np.asarray(out.trajectory["ball_pos"])[:: max(1, len(out.trajectory["ball_pos"]) // 60)]
            for a, b in zip(ball[:-1], ball[1:]):
                self.world.client.addUserDebugLine(a.tolist(), b.tolist(), [0.9, 0.3, 0.0], 2.0)
        return (f"R = {out.reward:.3f}: the ball landed at ({m['landing_x']:.2f}, {m['landing_y']:.2f}) m, "
                f"{m['error_m']:.2f} m from the basket" + (" (in it)" if m["hit"] else ""))

    def save(self, recording) -> str:
        """Store the take like ``record throwing``: the CDMP with the landing spot as its query."""
        from kinpractice.knowledge import Movement

        if self.outcome is None or self.outcome.failed:
            raise ValueError("the throw failed on replay" + (f" ({self.outcome.failure})" if self.outcome else ""))
        m = self.outcome.measurements
        landed = [m["landing_x"], m["landing_y"]]
        query = np.array([np.hypot(*landed), np.arctan2(landed[1], landed[0])])
        movement = Movement.from_outcome(
            self.task.name, query, self.dmp.to_vector(),
            {"kind": "cartesian_dmp", "n_basis": 25, "tau": float(self.dmp.tau), "frame": "spoon"},
            self.outcome, source="demonstration", seed=self.seed,
            extra={"landing_x": landed[0], "landing_y": landed[1], "basket_query": self.query.tolist(),
                   "teacher": {k: (v if isinstance(v, (str, int)) else float(v)) for k, v in recording.info.items()}},
        )
        movement_id = self.kb.add(movement)
        return f"saved as movement {movement_id} (query: where it landed, {query[0]:.2f} m, {query[1]:.2f} rad)"

    def close(self) -> None:
        self.world.close()


__all__ = ["ThrowingTeachingScene", "spoon_path_from_recording", "throwing_view"]
