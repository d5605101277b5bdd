"""Teaching the pour by hand: the pouring scene as a :class:`kinpractice.teach.by_hand.TeachingScene`.

The scene is the task's own (:class:`~kinpractice.tasks.pouring.task.PouringScene`:
table, scale, glass at the query, the bottle with v litres in the grasp and
the live liquid). After the scale is tared and the static wrist force is read
at home, the arm goes compliant with the full bottle as its payload model and
the teacher's second hand on the elbow (:class:`~kinpractice.tasks.pouring.teacher.NullSpaceHold`,
as for the scripted teacher: a pull on one point fixes only three of the
seven joint coordinates). When a take ends the arm holds where it was left,
the liquid settles and the reward of the structured-exploration paper (eq. 7)
is computed from the scale and the wrist F/T exactly as after a rollout.
Saving fits and stores the take as ``record pouring`` does: a joint-space DMP
(20 basis functions), replayed open loop at the query, stored with its query,
the recording and the replay's reward (:func:`~kinpractice.tasks.pouring.task.movement_record`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from kinpractice.teach.by_hand import GuiView

#: Constraint-solver iterations of the scene taught by hand. The GUI's mouse pulls the compliant arm
#: through a stiff picking constraint; at the rollouts' 20 iterations a quick drag made the wrist
#: joint exceed three times its velocity limit in 3 of 6 runs of the GUI test, at 50 in none of 8.
TEACHING_SOLVER_ITERATIONS = 50


def pouring_view(glass_xy_m) -> GuiView:
    """The GUI camera for teaching the pour: from the front-left, the bottle, the glass and the scale in view."""
    return GuiView(target_m=(float(glass_xy_m[0]) + 0.02, float(glass_xy_m[1]) + 0.12, 0.92), distance_m=0.95,
                   yaw_deg=120.0, pitch_deg=-22.0)


class PouringTeachingScene:
    """One take's pouring scene, compliant and ready to be dragged.

    Parameters
    ----------
    task : PouringTask
    query : array (3,)
        Glass position x, y (metres) and the litres in the bottle; validated.
    kb : KnowledgeBase
        Where :meth:`save` stores the take.
    seed : int
        Seeds the liquid (and the replay).
    gui : bool or None
        Build in the GUI (None: the process default).
    """

    def __init__(self, task, query, kb, seed: int = 0, gui: bool | None = None):
        from kinpractice.tasks.pouring.task import PouringScene
        from kinpractice.tasks.pouring.teacher import NullSpaceHold

        self.task = task
        self.query = task.check_query(query)
        self.kb = kb
        self.seed = int(seed)
        self.view = pouring_view(self.query[:2])
        config = replace(task.config, solver_iterations=max(task.config.solver_iterations, TEACHING_SOLVER_ITERATIONS))
        self.scene = PouringScene(config, self.query[:2], self.query[2], self.seed, gui=gui)
        try:
            self.world, self.arm = self.scene.world, self.scene.arm
            self.scene.settle_and_tare()
            self.force_before_n = self.scene.static_force_n()
            self.arm.set_compliant()
            self.world.add_pre_step(NullSpaceHold(self.arm, self.scene.q_home, task.config.null_space_stiffness_nm_rad))
        except BaseException:
            self.scene.close()
            raise
        self.live: dict[str, float] = {}

    def end_take(self, recording) -> str:
        """Hold, let the liquid settle, read the scale and the wrist: the live reward (eq. 7)."""
        from kinpractice.tasks.pouring.scene import liquid_left_from_forces_l
        from kinpractice.tasks.pouring.task import TARGET_L, reward_eq7

        scene = self.scene
        scene.arm.hold()
        broken = scene.broken_reason()
        scene.settle_liquid()
        force_after = scene.static_force_n()
        glass_l = scene.scale_l()
        poured_l = liquid_left_from_forces_l(self.force_before_n, force_after)
        spill_l = poured_l - glass_l
        reward = 0.0 if broken else reward_eq7(glass_l, spill_l)
        truth = scene.truth_l()
        self.live = {"live_reward": reward, "live_glass_l": glass_l, "live_poured_l": poured_l,
                     "live_spill_l": spill_l, "live_glass_l_true": truth["glass_l"],
                     "live_poured_l_true": truth["initial_l"] - truth["bottle_l"]}
        recording.info.update(self.live)
        if broken:
            recording.info["broken"] = broken
            return f"R = 0: {broken}"
        return (f"R = {reward:.3f}: the scale reads {glass_l:.3f} l (target {TARGET_L:.1f} l), "
                f"{poured_l:.3f} l left the bottle, spilled {max(spill_l, 0.0):.3f} l")

    def save(self, recording) -> str:
        """Fit the DMP, replay it at the query (DIRECT), store it like a recorded demonstration."""
        from kinpractice.tasks.pouring.task import fit_demonstration, movement_record

        if recording.info.get("broken"):
            raise ValueError(f"the take broke ({recording.info['broken']})")
        dmp = fit_demonstration(recording)
        outcome = self.task.execute(dmp, self.query, seed=self.seed)
        movement = movement_record(self.task, self.query, dmp, recording, outcome, seed=self.seed)
        movement_id = self.kb.add(movement)
        self.saved = (movement_id, outcome)
        tail = f" ({outcome.failure})" if outcome.failed else ""
        return f"saved as movement {movement_id}; its replay scores R = {outcome.reward:.3f}{tail}"

    def close(self) -> None:
        self.scene.close()


def flange_pixel(task, query, width_px: int, height_px: int) -> tuple[float, float]:
    """Where the wrist's flange is drawn in the GUI at the start of a take (window pixels)."""
    from kinpractice.tasks.pouring.task import _home_joint_angles
    from kinpractice.sim import KinematicChain, pose_matrix

    chain = KinematicChain(base_in_world=pose_matrix(task.config.base_position_m, (1.0, 0.0, 0.0, 0.0)))
    pos, _ = chain.fk(np.array(_home_joint_angles(task.config)))
    return pouring_view(task.check_query(query)[:2]).pixel(pos, width_px, height_px)


__all__ = ["PouringTeachingScene", "flange_pixel", "pouring_view"]
