"""The pouring task's experiment facts (the structured-exploration paper, section IV): pour 0.2 l into a
glass at 4 positions from a bottle holding 0.3-1.0 l.

Pieces for the task-agnostic experiment code:

- demonstrations: the teacher pours at the 8 corners of the query box
  (4 glass positions x 2 volumes, 0.3 l and 1.0 l; Fig. 2 of the paper), each
  demonstration fitted as a 7-DoF joint DMP with 20 basis functions and
  replayed once, so its own reward is stored with it;
- test queries: a grid strictly inside the box (Fig. 5: "test points situated
  in-between query points"): glass positions at 1/4, 1/2, 3/4 of each side
  and volumes at 1/3 and 2/3 of the range (18 points; ``quick``: 4 points);
- metrics from the sensor readings: filling error ``|0.2 - m_g|`` and spill
  ``m_s`` in litres (the terms of eq. 7), with the simulator's ground truth
  beside them (``*_true``);
- Fig. 4: tool (flange) positions by the arm's numpy forward kinematics;
- the renderer: an animated GIF of the teacher's pour.
"""

from __future__ import annotations

import numpy as np

from kinpractice.tasks.spec import TaskSpec

__all__ = ["PouringSpec", "PouringExperiment"]

TARGET_L = 0.2


class PouringSpec(TaskSpec):
    """The experiment facts of :class:`kinpractice.tasks.pouring.task.PouringTask`."""

    name = "pouring"
    description = "pour 0.2 l into a glass at (x, y) from a bottle holding v litres (structured-exploration paper)"
    metric_units = {"fill_error_l": "l", "spill_l": "l", "fill_error_l_true": "l", "spill_l_true": "l",
                    "scale_error_l": "l", "ft_error_l": "l"}
    n_basis = 20
    paper = {
        "source": "the structured-exploration paper (pouring), section IV",
        "demonstrations": 8,
        "new_movements": 40,
        "executions_per_new_movement": 10,
        "fill_error_l": {"before": 0.08, "after": 0.02},
        "spill_l": {"before": 0.03, "after": 0.0},
    }

    #: The task's sensor model: "noisy" (default) or "ideal" (``--ideal``).
    sensors = "noisy"

    def make_task(self):
        from kinpractice.tasks.pouring.task import PouringTask

        return PouringTask(sensors=self.sensors)

    def use_ideal_sensors(self) -> None:
        self.sensors = "ideal"

    def sensor_description(self, task) -> dict | None:
        return task.sensor_model.describe()

    def physics_description(self, task) -> dict | None:
        c = task.config
        return {"flow_law": "C_d(V) = C_1 (V / 1 l)^k", "discharge_coefficient": c.discharge_coefficient,
                "discharge_volume_exponent": c.discharge_volume_exponent}

    def demonstration_queries(self, task) -> np.ndarray:
        return task.corner_queries()

    def demonstrate(self, task, query, seed: int):
        from kinpractice.tasks.pouring.records import fit_demonstration, movement_record

        recording = task.demonstrate(query, seed=seed)
        dmp = fit_demonstration(recording, n_basis=self.n_basis)
        replay = task.execute(dmp, query, seed=seed)
        return movement_record(task, query, dmp, recording=recording, outcome=replay, seed=seed,
                               source="demonstration")

    def metrics(self, outcome) -> dict[str, float]:
        m = outcome.measurements
        out = {"fill_error_l": abs(TARGET_L - float(m["glass_l"])), "spill_l": max(0.0, float(m["spill_l"]))}
        if "glass_l_true" in m and "spill_l_true" in m:
            out["fill_error_l_true"] = abs(TARGET_L - float(m["glass_l_true"]))
            out["spill_l_true"] = float(m["spill_l_true"])
        # How far the sensors the reward uses are from the simulator's bookkeeping (litres).
        for key, name in (("glass_error_l", "scale_error_l"), ("poured_error_l", "ft_error_l")):
            if key in m:
                out[name] = abs(float(m[key]))
        return out

    def cartesian_path(self, q):
        from kinpractice.sim import KinematicChain, pose_matrix
        from kinpractice.tasks.pouring.task import PouringConfig

        chain = KinematicChain(base_in_world=pose_matrix(PouringConfig().base_position_m, (1.0, 0.0, 0.0, 0.0)))
        return np.array([chain.fk(row)[0] for row in np.asarray(q, dtype=float)])

    def generalizer_options(self, method: str) -> dict:
        """GPR with a noise variance of at least 0.01 (standardized outputs); LWR with the library's defaults.

        Chosen again under the calibrated flow law, on the tuning seeds 100-103 only (each one's
        database of 8 demonstrations and 24 movements practised with the floor 0.1, its 15-16 test
        queries, 2 trials each; simulator's truth; ``benchmarks/tune_pouring_gpr_noise.py``, JSON
        ``benchmarks/results/pouring_gpr_noise_floor_law_seeds100-103.json``): floor 0.01 / 0.03 /
        0.1 gave mean fill error after expansion 0.0099 / 0.0121 / 0.0161 l, lower on every seed,
        at a spill of 0.0002-0.0003 l for all three (LWR 0.0162 l). A noise of 0.1 averaged the
        practised movements at v ~ 0.53 l into a pour 0.020 l off (0.006 l at 0.77 l; seeds 0-9
        under the floor 0.1), where each of them was within 0.02 l and their signed errors
        averaged +0.003 l. Whole expansions of the tuning seeds
        (24 new movements) with the floor 0.01 needed 3.29 / 4.54 / 3.71 / 5.79 executions per
        accepted movement against 6.00 / 6.00 / 6.62 / 5.38 with 0.1 (``search_config``).

        What follows was measured with the earlier constant C_d 0.4 and chose the floor 0.1.

        A practised movement is accepted on one noisy trial (six accepted movements of a
        reproduction, each re-executed in 8 new trials: mean R 0.82-0.98, std 0.01-0.03 for
        five of them and 0.23 for one on the glass's rim), so the examples are noisy
        observations of a good movement, and a GPR that nearly interpolates them (the library's
        noise bound <= 1e-3) carries each one's luck to its neighbours: pours on the glass's rim
        that spill. Chosen on the tuning seeds 100 and 101 only (databases of 8 demonstrations
        and 22-24 practised movements, their 15-16 test queries, 3 trials each; simulator's
        truth; ``benchmarks/tune_pouring_gpr_noise.py``, JSON
        ``benchmarks/results/pouring_gpr_noise_floor_seeds100-101.json``): noise floor
        1e-10 / 0.01 / 0.03 / 0.1 / 0.3 gave mean fill error 0.0099 / 0.0059 / 0.0053 / 0.0045 /
        0.0115 l, spill 0.0047 / 0.0009 / 0.0003 / 0.0000 / 0.0000 l, and R >= 0.95 at
        73 / 76 / 83 / 91 / 41 % of the test pours (LWR on the same examples: 0.0061 l, 0.0003 l,
        78 %). At 0.3 the RBF part's amplitude collapses and the fit turns nearly linear. From
        the demonstrations alone (both seeds,
        16 queries x 3 trials) the floor changes little: fill error 0.0358 -> 0.0367 l, spill
        0.0158 -> 0.0179 l (the marginal likelihood picks a noise of ~0.1 there anyway).
        """
        if method == "gpr":
            return {"noise_level_bounds": (0.01, 1.0)}
        return {}

    def search_config(self, **overrides):
        """Threshold R >= 0.90 (filling error plus spill within 0.02 l); budget 40 executions; the informed search
        with the volume explored twice as widely as the glass position, 2 rollouts instead of 4 in an
        epoch whose latest evaluation lies within 0.05 of the threshold, and PoWER's 5 kept rollouts
        taken from the search's last 6 executions.

        The window (``power_memory = 6``) was chosen on the tuning seeds 100-107 (whole expansions, 24
        new movements, ``benchmarks/tune_pouring_expansion.py``, JSON
        ``benchmarks/results/pouring_expansion_tuning_law3_seeds100-107.json``) by the rule below:
        of the searches tried, the one with the fewest executions that met both accuracy targets on
        every tuning seed. Executions per accepted movement, seeds 100-107, and GPR's spill after
        expansion: all executions kept 3.50 / 4.25 / 4.25 / 4.38 / 5.04 / 4.88 / 6.88 / 4.79 (mean
        4.74; spill 0.0108 and 0.0109 l on seeds 105 and 106); **the last 6** 3.46 / 3.96 / 5.67 /
        4.92 / 3.42 / 3.42 / 4.88 / 8.25 (4.74; spill at most 0.0013 l, fill error at most 0.012 l);
        the last 12 3.50 / 4.25 / 4.62 / 4.38 / 5.33 / 5.58 / 5.71 / 5.50 (4.86; spill 0.0054 and
        0.0061 l); the exploration scaled by ``(1 - R) / 0.2`` and capped at 1 (``exploration_residual``)
        4.42 / 6.41 / 5.29 / 3.96 / 4.00 / 3.54 / 5.96 / 4.83 (4.80; 2 points rejected on seed 101,
        spill 0.0058 l on 106); a bound of 0.005 l on the spill an accepted pour may read 4.00 / 4.25
        / 4.46 / 4.62 / 5.04 / 5.04 / 7.38 / 5.29 (5.01; spill 0.0056 l on 106). The executions differ
        by no more than the seeds do: paired, the last 6 minus all kept 0.00 [-1.52, +1.52].

        With the GPR's noise floor at 0.01 (``generalizer_options``) the search was chosen on the
        tuning seeds 100-103 only (whole expansions, 24 new movements,
        ``benchmarks/tune_pouring_expansion.py``, JSON
        ``benchmarks/results/pouring_expansion_tuning_law2_seeds100-103.json``), executions per
        accepted movement, seeds 100 / 101 / 102 / 103: the search below with 4 rollouts always
        3.29 / 4.54 / 3.71 / 5.79 (GPR's spill after expansion up to 0.0049 l); **with 2 rollouts
        close to the threshold 3.50 / 4.25 / 4.25 / 4.38** (fill error after expansion
        0.007-0.012 l, spill at most 0.0013 l; paired against the floor 0.1 with 4 rollouts always
        -1.91 [-3.0, -0.81]); floor 0.03 3.29 / 5.96 / 4.75 / 4.75. With the floor 0.1, 2 rollouts
        close to the threshold gave 6.75 / 5.21 / 6.00 / 4.75, a bound of 0.005 l on the spill
        an accepted pour may read 6.42 / 6.21 / 7.04 / 5.38, the volume explored at 0.15 8.29 /
        7.83 / 6.42 / 6.42, against 6.00 / 6.00 / 6.62 / 5.38.

        Before that, with the GPR's floor at 0.1 and the calibrated flow law (C_d(V) = 0.47 (V / 1 l)^0.69),
        the search was chosen on the tuning seeds 100-103 only (whole expansions, 24 new movements,
        ``benchmarks/tune_pouring_expansion.py``, JSON
        ``benchmarks/results/pouring_expansion_tuning_law_seeds100-103.json``), executions per
        accepted movement, seeds 100 / 101 / 102 / 103: R >= 0.90 6.62 / 8.04 / 7.46 / 6.00 (GPR's
        fill error after expansion 0.014-0.018 l); R >= 0.88 5.38 / 6.42 / 7.25 / 5.58 (0.0205 l on
        seed 100, over the 0.02 l target); R >= 0.90 with ``query_noise`` (0.05, 0.05, 0.1) **6.00 /
        6.00 / 6.62 / 5.38** (0.015-0.020 l, spill at most 0.0015 l), with (0.1, 0.1, 0.1) 7.46 /
        7.46 / 7.96 / 7.67. None met 6 or fewer on every tuning seed; the one with the fewest
        executions that met both accuracy targets is the default. From the 8 demonstrations G(q)
        misses the target by 0.06 l on average at the test queries under this law (0.04 l with
        the earlier one), and the volume is where the search mends it.

        What follows was measured with the earlier constant C_d 0.4 and the glass at y 0.10-0.20 m.

        The threshold is the highest at which every tuning seed met this project's three targets
        for an expansion (6 or fewer executions per accepted movement, GPR's fill error after
        expansion at most 0.02 l and spill at most 0.005 l, simulator's truth). Whole expansions
        of the tuning seeds 100-103 (24 new movements each, 5 rollouts kept,
        ``benchmarks/tune_pouring_expansion.py``, JSON
        ``benchmarks/results/pouring_expansion_tuning_seeds100-103.json``), seeds 100 / 101 / 102 /
        103: at 0.95, 5.58 / 12.62 / 7.67 / 7.46 executions per accepted movement, fill error
        after expansion 0.009-0.011 l; at 0.92, 4.96 / 6.83 / 5.38 / 6.21 and 0.012-0.013 l; at
        0.90, 4.33 / 5.38 / 5.58 / 5.38 and 0.016 l, spill at most 0.0014 l. R >= 0.90 accepts a
        pour within 20 ml of the target, the fill error the paper reports after its expansion
        (0.02 l); the paper does not state its threshold. Bounding the spill an accepted pour
        may read (``reading_limits = {"spill_l": 0.005}``) on top of it gave 4.33 / 6.83 / 5.79 /
        5.38 (fill 0.015-0.017 l, spill at most 0.0009 l) and is not on.

        The informed search (``SEARCH_VARIANTS["informed"]``: PoWER's kept rollouts weighted by
        exponentiated rewards, practice where the GPR is most certain first) without exploring the
        DMP weights (``weight_noise = 0``: PI^2 leaves the weights of ``G(q*)``). Chosen on the tuning seeds 100 and 101 only (noisy
        sensors, paper's acceptance): at 3 queries of seed 100's demonstrations, failures counted
        as the budget, the plain search needed 22.3 executions (2 of 3 accepted), exponentiated
        weights 21.0 (3 of 3), and without the weight exploration 14.3 (3 of 3); in the expansion
        of seed 101's database the first searches took 16 and 26 executions with the weight
        exploration of 0.02, and 6, 11, 21, 1, 11 without. The weight exploration moves the pour
        as much as the query does, and PI^2's update of it does not follow PoWER's update of the
        query, so the evaluated movement of step 5 combined the two into a worse one.

        A search whose first 11 executions (step 1 and two epochs) all score 0 gives up
        (``stop_without_reward = 2``): a pour that misses the glass or spills more than 0.2 l
        gives PoWER no weights to move by, and another 29 executions would draw from the same
        distribution again.

        The rollouts per epoch and the exploration stay at the library's defaults (``K = 4``,
        query std 0.05, goal 0.01 rad, duration 0.02 s). Tuned on seeds 100-103 only
        (``benchmarks/tune_pouring_search.py``: GPR from the demonstrations and the first 10
        movements each tuning expansion accepted, its next 12 design points as targets; JSON
        ``benchmarks/results/pouring_search_tuning_*.json``), single searches favoured exploring
        the query alone with ``K = 2``: seeds 100-101, executions per search K = 4 10.17, K = 2
        9.38, K = 4 query only 10.58, K = 2 query only 8.0, PoWER's h = 3 14.08 (+3.9 [+1.3,
        +6.5]), the exploration scaled by the GPR's predictive std 9.75; seeds 102-103: K = 4
        12.83, K = 2 query only 10.75, K = 2 12.75; over the 48 searches K = 2 query only minus
        K = 4 -2.1 [-4.4, +0.16]. Whole expansions of the tuning seeds 102 and 103 (24 new
        movements each, the same demonstrations and test queries) reversed it: 8.7 and 9.1
        executions per accepted movement with K = 4 (24 and 24 accepted), 16.1 and 14.5 with
        K = 2 query only (21 and 22 accepted), and GPR's spill after expansion 0.0000 / 0.0009 l
        against 0.0004 / 0.0075 l (``pouring_expansion_tuning_K4_vs_K2query_seeds102-103.json``). The design points an expansion leaves for last (where the
        GPR is least certain) are the ones the narrower search fails at, and single searches
        in the middle of an expansion do not show it. With the constant-mean GPR (seeds
        100-101, ``pouring_search_tuning_seeds100-101.json``) K = 4 needed 14.7, K = 2 14.05.

        PoWER keeps its 5 best rollouts, not 10 (``n_best = 5``). A trial's reward varies by
        about 0.015 (the glass, the liquid and the sensors differ per trial), and the best
        rollouts of the whole search are the luckiest ones: ten of them hold the mean near old
        lucky draws long after the search has moved on. Whole expansions of the tuning seeds
        100-103 (24 new movements each, ``benchmarks/tune_pouring_expansion.py``, JSON
        ``benchmarks/results/pouring_expansion_tuning_seeds100-103.json``): executions per
        accepted movement 6.21 / 12.04 / 8.67 / 9.12 with 10 kept, 5.58 / 12.62 / 7.67 / 7.46
        with 5 (paired -0.68 [-2.18, +0.83], not significant; GPR's fill error after expansion
        0.008-0.010 l either way). The other settings
        tried there did not help: 3 kept (seeds 102-103: 8.50 / 7.67), PoWER's h = 30 (9.33 /
        8.08), the exploration scaled by the remaining error ``1 - R`` (``exploration_residual``
        0.1: 8.08 / 9.12; 0.2: 8.71 / 10.58), the glass position explored twice as widely
        (10.92 / 11.21), half as widely (8.50 / 7.88, spill after expansion up to 0.0036 l) or
        not at all (10.79 / 8.71, spill 0.0056 l). A lower threshold buys executions with
        accuracy (with 10 kept): at 0.92 6.83 / 7.46 (fill error after expansion 0.015 / 0.013 l),
        at 0.90 5.79 / 6.83 (0.015 / 0.018 l), against 0.010 / 0.010 l at 0.95. Also tried at
        0.95 with 5 kept, seeds 100 / 101 / 102 / 103, none better than 5.58 / 12.62 / 7.67 / 7.46:
        K = 3 rollouts per epoch 9.52 / 7.67 / 7.00 / 9.70; the x position explored as widely in
        metres as y (``query_noise`` (0.02, 0.05, 0.05): 4.8 and 5 mm) 6.42 / 9.75 / 8.29 / 6.83;
        2 rollouts in an epoch whose evaluation lies within 0.05 of the threshold
        (``n_rollouts_close``) 4.96 / 8.79 / 8.17 / 9.26, within 0.10 5.96 / 12.30 / 11.52 / 8.50;
        step 5 at the reward model's best query (``evaluation = "reward-model"``) 11.38 on seed
        102 (stopped there).

        Earlier protocol (ideal sensors, any-rollout acceptance, the plain search):
        the paper does not state its threshold. Measured with ``reproduce pouring
        --quick`` (seed 0, 6 new movements, 4 test queries, 2 workers): at
        0.95, 6 of 6 accepted, 21.7 executions per accepted movement, mean
        filling error of GPR generalization 0.066 -> 0.033 l (LWR 0.036 ->
        0.007 l); at 0.9, 5 of 6, 26.2 executions, GPR 0.066 -> 0.061 l (LWR
        0.036 -> 0.009 l). Examples only just inside 0.02 l teach the
        generalizer little about the in-between points. The whole experiment
        at 0.95 (40 new movements, 18 test queries): 39 of 40 accepted, 11.3
        executions per accepted movement, GPR 0.051 -> 0.007 l filling error
        and 0.043 -> 0.003 l spill.
        """
        from kinpractice.learn import StructuredSearchConfig
        from kinpractice.learn.structured import SEARCH_VARIANTS

        return StructuredSearchConfig(**{"threshold": 0.90, "max_executions": 40, **SEARCH_VARIANTS["informed"],
                                         "weight_noise": 0.0, "stop_without_reward": 2, "n_best": 5,
                                         "query_noise": (0.05, 0.05, 0.1), "n_rollouts_close": 2,
                                         "close_margin": 0.05, "power_memory": 6, **overrides})

    def render(self, task, query, out, seed: int = 0, fps: float = 10.0, width: int = 640, height: int = 480):
        """The teacher's pour at ``query`` as a GIF; summary: frames, the scale's reading (litres), seconds."""
        from kinpractice.tasks.pouring.render import render_pour

        info = render_pour(task, query, out, seed=seed, fps=fps, width=width, height=height)
        return {"frames": info["frames"], "pour_duration_s": info["duration_s"], "scale_reads_l": info["glass_l"]}

    def render_compare(self, task, db_before, db_after, query, out, seed: int = 0, fps: float = 10.0,
                       width: int = 1280, height: int = 480):
        """The generalized pour before and after practice, side by side; summary: litres in the glass of each."""
        from kinpractice.experiments.before_after import render_before_after

        info = render_before_after(task, db_before, db_after, query, out, seed=seed, fps=fps, width=width,
                                   height=height, options=self.generalizer_options("gpr"))
        return {"frames": info["frames"], "before_practice_l": info["before"]["glass_l"],
                "after_practice_l": info["after"]["glass_l"], "target_l": TARGET_L}

    def latent_setup(self, task):
        """The autoencoder paper's pipeline on pouring (:func:`kinpractice.tasks.pouring.latent.pouring_latent_setup`)."""
        from kinpractice.tasks.pouring.latent import pouring_latent_setup

        return pouring_latent_setup(task)


#: The name the experiments knew this class by.
PouringExperiment = PouringSpec
