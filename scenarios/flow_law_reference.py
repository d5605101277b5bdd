"""The bottle's flow law against all-particle bottles under the teacher's own pours; C_d calibrated on them.

For each fill (0.3, 0.65, 1.0 l) the teacher demonstrates a pour in the task's scene (arm,
compliant hand, closed-loop stop at 0.2 l; glass at the (x_min, y_min) corner); the bottle's
pose after every physics step is the schedule every reference is driven along:

- ``fluid``: the task's bottle (body, shoulder, neck) filled with a position-based liquid
  (:mod:`kinpractice.tasks.pouring.fluid_reference`), the reference C_d is calibrated on;
- ``granular`` (``--granular ML ...``): the hollow compound pybullet bottle of the task's shape
  filled with rigid frictionless spheres (:func:`~kinpractice.tasks.pouring.flow_reference.particle_bottle_pour`),
  the earlier kind of all-particle reference, kept to show why it cannot calibrate a liquid's law;
- ``model``: the reduced model (flat free surface + orifice law) on the same tilts: the task's
  law C_d(V) = C_1 (V / 1 l)^k, the law fitted to the fluid (least mean RMS of poured volume over
  the fills) and the best constant C_d.

Compared per fill: RMS of poured volume over the pour, onset (5 ml poured), time to 0.2 l.
The fluid's own discharge coefficient through a sharp-edged hole of the neck's radius
(an inverted jar, Torricelli's set-up; water ~0.61) is measured beside it (``orifice_check``).
Also the fluid reference's own spread: a second seed and a coarser and a finer lattice at
0.3 l (``--spread``), each named. Results: JSON (``--out``), a plot (``--plot``), every run cached in
``--work`` (rerun to resume)::

    nice -n 10 python scenarios/flow_law_reference.py --granular 1 --spread seed+1 d0x1.2 iter8 d0x0.8 \\
        --out benchmarks/results/flow_law_reference.json --plot benchmarks/results/flow_law_reference.png

``--store-test-reference PATH`` writes the small stored reference the fast test reads
(tests/data/flow_law_reference.json: the paths and fluid curves at 20 Hz).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

VOLUMES_L = (0.3, 0.65, 1.0)


def _cached(work: Path, name: str, compute):
    f = work / f"{name}.json"
    if f.exists():
        return json.loads(f.read_text())
    t0 = time.time()
    out = compute()
    out["wall_s"] = time.time() - t0
    tmp = f.with_suffix(".tmp")
    tmp.write_text(json.dumps(out))
    tmp.replace(f)
    print(f"  {name}: {out.get('cpu_s', 0):.0f} s CPU", flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--volumes", type=float, nargs="+", default=list(VOLUMES_L))
    ap.add_argument("--spacing", type=float, default=0.005, help="fluid lattice spacing d0, metres")
    ap.add_argument("--seed", type=int, default=0, help="seed of the teacher's demonstrations and the references")
    ap.add_argument("--granular", type=float, nargs="*", default=[], metavar="ML",
                    help="also the rigid-sphere pybullet bottle with spheres of these sizes (millilitres) at every volume")
    ap.add_argument("--spread", nargs="*", default=[], choices=("seed+1", "d0x1.2", "iter8", "d0x0.8"),
                    help="the fluid reference's own spread at the first volume: another seed, a coarser or finer "
                    "lattice, twice the solver iterations")
    ap.add_argument("--query-xy", type=float, nargs=2, default=None, metavar=("X", "Y"),
                    help="where the glass stands, metres (default: the (x_min, y_min) corner); give each its own --work")
    ap.add_argument("--work", type=Path, default=Path("flow-law-work"))
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/flow_law_reference.json"))
    ap.add_argument("--plot", type=Path, default=Path("benchmarks/results/flow_law_reference.png"))
    ap.add_argument("--store-test-reference", type=Path, default=None)
    args = ap.parse_args(argv)

    from kinpractice.tasks.pouring import flow_reference as fr
    from kinpractice.tasks.pouring.fluid_reference import FluidSettings, fluid_bottle_pour
    from kinpractice.tasks.pouring.task import PouringTask

    args.work.mkdir(parents=True, exist_ok=True)
    task = PouringTask()
    corner = (task.config.x_range_m[0], task.config.y_range_m[0]) if args.query_xy is None else tuple(args.query_xy)
    task_law = (task.config.discharge_coefficient, task.config.discharge_volume_exponent)
    settings = FluidSettings(spacing_m=args.spacing)
    paths, fluids, granular = {}, {}, {}
    for v in args.volumes:
        key = f"{v:g}"
        print(f"{v:g} l", flush=True)
        paths[key] = fr.BottlePath.from_dict(_cached(
            args.work, f"path_{key}_s{args.seed}",
            lambda: fr.record_teacher_path(task, (*corner, v), seed=args.seed).to_dict()))
        fluids[key] = _cached(args.work, f"fluid_{key}_d{args.spacing:g}_n{settings.substeps}_i{settings.iterations}"
                                         f"_s{args.seed}",
                              lambda: fluid_bottle_pour(paths[key], settings, seed=args.seed))
        # Rigid-sphere runs already in the work folder count too (any sphere size).
        for cached in sorted(args.work.glob(f"granular_{key}_u*ml_s{args.seed}.json")):
            unit_ml = float(cached.stem.split("_u")[1].split("ml")[0])
            granular[(key, unit_ml)] = json.loads(cached.read_text())
        for unit_ml in args.granular:
            granular[(key, unit_ml)] = _cached(
                args.work, f"granular_{key}_u{unit_ml:g}ml_s{args.seed}",
                lambda: fr.particle_bottle_pour(paths[key], unit_volume_l=unit_ml * 1e-3, seed=args.seed))
    spread = {}
    if args.spread:
        v = args.volumes[0]
        key = f"{v:g}"
        variants = {"seed+1": (FluidSettings(spacing_m=args.spacing), args.seed + 1),
                    "d0x1.2": (FluidSettings(spacing_m=round(args.spacing * 1.2, 6)), args.seed),
                    "iter8": (FluidSettings(spacing_m=args.spacing, iterations=8), args.seed),
                    "d0x0.8": (FluidSettings(spacing_m=round(args.spacing * 0.8, 6)), args.seed)}
        for name in args.spread:
            st, sd = variants[name]
            spread[name] = _cached(args.work, f"fluid_{key}_d{st.spacing_m:g}_n{st.substeps}_i{st.iterations}_s{sd}",
                                   lambda: fluid_bottle_pour(paths[key], st, seed=sd))

    cases = [{**fluids[k], "volume_l": paths[k].volume_l} for k in fluids]
    fit = fr.fit_discharge_coefficient(cases)
    best = fit["best"]
    law_fit = fr.fit_discharge_law(cases)
    best_law = law_fit["best"]

    def compare(ref, path, law):
        c1, k = law
        mod = fr.model_pour(ref["tilt_every_step_rad"], path.volume_l, path.time_step_s, c1, volume_exponent=k,
                            initial_tilt_rad=ref["initial_tilt_rad"])
        return fr.compare_pours(ref["time_s"], ref["poured_l"], mod[ref["sample_step"]]), mod

    result = {
        "command": "python scenarios/flow_law_reference.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "query_xy_m": list(corner), "seed": args.seed, "task_discharge_law": {"coefficient": task_law[0], "volume_exponent": task_law[1]},
        "fluid_settings": {k: getattr(settings, k) for k in settings.__dataclass_fields__},
        "onset_l": fr.ONSET_L, "target_l": fr.TARGET_L,
        "fit": {"best_discharge_coefficient": best, "per_volume_best": dict(zip(fluids, fit["per_case_best"])),
                "grid": fit["grid"], "mean_rms_l": fit["mean_rms_l"],
                "law": {"coefficient": best_law[0], "volume_exponent": best_law[1], "mean_rms_l": law_fit["mean_rms_l"],
                        "per_volume_rms_l": dict(zip(fluids, law_fit["per_case_rms_l"]))}},
        "volumes": {},
    }
    curves = {}
    for k, path in paths.items():
        row = {"volume_l": path.volume_l, "teacher_path": {
            "duration_s": float(path.time_s[-1]), "max_tilt_deg": float(np.degrees(path.tilt_rad.max())),
            "task_model_poured_l": float(path.model_poured_l[-1])}}
        ref = fluids[k]
        row["fluid"] = {"particles": ref["particles"], "cpu_s": ref["cpu_s"], "final_poured_l": ref["poured_l"][-1],
                        "lost_while_settling_l": ref["lost_while_settling_l"]}
        row["model_task_law_vs_fluid"], mod_task = compare(ref, path, task_law)
        row["model_fitted_law_vs_fluid"], _ = compare(ref, path, best_law)
        row["model_fitted_cd_vs_fluid"], mod_fit = compare(ref, path, (best, 0.0))
        row["model_cd_0.4_vs_fluid"], mod_old = compare(ref, path, (0.4, 0.0))
        curves[k] = {"t": ref["time_s"], "fluid": ref["poured_l"], "model_task": mod_task[ref["sample_step"]].tolist(),
                     "model_fit": mod_fit[ref["sample_step"]].tolist(), "model_0.4": mod_old[ref["sample_step"]].tolist(),
                     "tilt_deg": np.degrees(ref["tilt_rad"]).tolist()}
        for (gk, unit_ml), g in granular.items():
            if gk != k:
                continue
            name = f"granular_{unit_ml:g}ml"
            row[name] = {"particles": g["particles"], "cpu_s": g["cpu_s"], "final_poured_l": g["poured_l"][-1],
                         "sphere_volume_ml": unit_ml}
            row[f"model_task_law_vs_{name}"], _ = compare(g, path, task_law)
            curves[k][name] = (g["time_s"], g["poured_l"])
        result["volumes"][k] = row
    if spread:
        k = f"{args.volumes[0]:g}"
        base = fluids[k]
        result["fluid_spread"] = {}
        for name, ref in spread.items():
            n = min(len(ref["poured_l"]), len(base["poured_l"]))
            c = fr.compare_pours(base["time_s"][:n], base["poured_l"][:n], ref["poured_l"][:n])
            c["particles"] = ref["particles"]
            c["settings"] = ref["settings"]
            result["fluid_spread"][name] = c
            curves[k][f"fluid_{name}"] = ref["poured_l"]
    # The liquid's own discharge coefficient through a sharp-edged hole of the neck's radius
    # (Torricelli's set-up; water: ~0.61), at the reference's spacing and 20 % finer.
    from kinpractice.tasks.pouring.fluid_reference import orifice_discharge_coefficient

    result["orifice_check"] = {}
    for d0 in (args.spacing, round(args.spacing * 0.8, 6)):
        result["orifice_check"][f"d0={d0:g}"] = _cached(
            args.work, f"orifice_r0.013_d{d0:g}",
            lambda: orifice_discharge_coefficient(0.013, FluidSettings(spacing_m=d0)))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1) + "\n")
    tmp.replace(args.out)
    print(json.dumps({k: {m: {q: r[m][q] for q in ("rms_l", "onset_difference_s", "t_target_difference_s")}
                          for m in r if m.startswith("model_")} for k, r in result["volumes"].items()}, indent=1))
    print(f"fitted law C_1 {best_law[0]}, k {best_law[1]} (task {task_law}); "
          f"best constant C_d {best}, per volume {fit['per_case_best']}")
    if args.plot is not None:
        _plot(curves, result, args.plot)
    if args.store_test_reference is not None:
        _store_test_reference(paths, fluids, result, args.store_test_reference)
    return 0


def _plot(curves, result, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(curves)
    fig, axes = plt.subplots(1, len(keys), figsize=(5 * len(keys), 4), squeeze=False)
    best = result["fit"]["best_discharge_coefficient"]
    c1, k_exp = result["task_discharge_law"]["coefficient"], result["task_discharge_law"]["volume_exponent"]
    for ax, k in zip(axes[0], keys):
        c = curves[k]
        ax.plot(c["t"], np.asarray(c["fluid"]) * 1e3, "k-", lw=2, label="fluid reference (PBF)")
        for name in [n for n in c if n.startswith("fluid_")]:
            ax.plot(c["t"][:len(c[name])], np.asarray(c[name]) * 1e3, "k:", lw=1, label=f"fluid, {name[6:]}")
        ax.plot(c["t"], np.asarray(c["model_task"]) * 1e3, "C0-", label=f"task's law, C_d = {c1:g} (V / 1 l)^{k_exp:g}")
        ax.plot(c["t"], np.asarray(c["model_fit"]) * 1e3, "C1--", label=f"best constant C_d {best:g}")
        ax.plot(c["t"], np.asarray(c["model_0.4"]) * 1e3, "C2:", label="constant C_d 0.4")
        for name in [n for n in c if n.startswith("granular_")]:
            gt, gp = c[name]
            ax.plot(gt, np.asarray(gp) * 1e3, "-.", label=f"rigid {name[9:]} spheres (pybullet)")
        ax.axhline(200, color="0.7", lw=0.8)
        ax.set_title(f"{k} l in the bottle, the teacher's pour")
        ax.set_xlabel("time, s")
        ax.set_ylabel("poured, ml")
        tw = ax.twinx()
        tw.plot(c["t"], c["tilt_deg"], color="0.6", lw=0.8)
        tw.set_ylabel("tilt, deg", color="0.5")
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def _store_test_reference(paths, fluids, result, out: Path, every: int = 12) -> None:
    """The teacher's tilt (every step, as the model needs it) and the fluid's poured volume at 20 Hz."""
    data = {"about": "fluid (position-based) reference of the task's bottle under the teacher's pours; "
                     "written by scenarios/flow_law_reference.py --store-test-reference",
            "fit": {"best_discharge_coefficient": result["fit"]["best_discharge_coefficient"],
                    "law": {q: result["fit"]["law"][q] for q in ("coefficient", "volume_exponent")}},
            "fluid_settings": result["fluid_settings"], "cases": {}}
    for k, path in paths.items():
        ref = fluids[k]
        idx = list(range(0, len(ref["time_s"]), max(1, every // 4)))
        data["cases"][k] = {
            "volume_l": path.volume_l, "time_step_s": path.time_step_s,
            "initial_tilt_rad": ref["initial_tilt_rad"],
            "tilt_every_step_rad": [round(float(a), 7) for a in ref["tilt_every_step_rad"]],
            "sample_step": [ref["sample_step"][i] for i in idx], "time_s": [ref["time_s"][i] for i in idx],
            "poured_l": [round(ref["poured_l"][i], 6) for i in idx],
            "fluid_spread": result.get("fluid_spread", {}).get("seed+1") if k == next(iter(paths)) else None,
        }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data) + "\n")


if __name__ == "__main__":
    sys.exit(main())
