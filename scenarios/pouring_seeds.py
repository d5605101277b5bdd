"""The pouring reproduction over several seeds, each with its own demonstrations; prints JSON.

Runs ``kinpractice reproduce pouring --seed S`` into ``OUT/seed-S`` for every seed (each run
resumable on its own: run the same command again after an interruption), then reads the
``summary.json`` of every seed folder in ``OUT`` and reports, seed by seed and over the seeds:
accepted movements, executions per accepted movement (a rejected design point's executions
count), and GPR's and LWR's fill error and spill at the test queries before and after the
expansion (sensor readings and the simulator's truth), with the paired difference after - before
and its 95 % t-interval over the seeds; with ``--test-trials N`` the same over the mean of N
trials of every test query.

Usage::

    python scenarios/pouring_seeds.py --out runs --seeds 0 1 2 3 4 --add 40 --workers 1 [--test-trials 5]
    python scenarios/pouring_seeds.py --out runs --collect --plot seeds.png   # only read the finished seeds
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from kinpractice.latent.paired import paired_difference

METRICS = ("fill_error_l", "spill_l", "fill_error_l_true", "spill_l_true")


def seed_row(summary: dict) -> dict:
    exp = summary["expansion"]
    row = {
        "seed": summary["seed"],
        "design_points": exp["design_points"],
        "accepted": exp["accepted"],
        "total_executions": exp["total_executions"],
        "executions_per_accepted": exp["executions_per_accepted"],
        "accepted_at_first_execution": sum(1 for h in exp["history"] if h["accepted"] and h["executions"] == 1),
        "test_queries": summary["sizes"]["test_queries"],
        "wall_time_s": summary["wall_time_s"],
        "sensors": summary["sensors"],
        "search": summary["search"],
    }
    generalizers = {summary["method"]: {"before": summary["before"], "after": summary["after"]}}
    generalizers.update(summary.get("other_generalizers", {}))
    for method, ev in generalizers.items():
        row[method] = {m: [ev["before"]["mean"].get(m), ev["after"]["mean"].get(m)] for m in METRICS}
        row[method]["failed_pours"] = [ev["before"]["failures"], ev["after"]["failures"]]
    trials = summary.get("test_trials")
    if trials:
        row["test_trials"] = {"seeds": trials["seeds"]}
        for method in generalizers:
            row["test_trials"][method] = {m: [trials[method]["before"]["mean"].get(m),
                                              trials[method]["after"]["mean"].get(m)] for m in METRICS}
    return row


def paired(before, after) -> dict:
    b, a = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
    d = paired_difference(a, b)
    out = {"before": [float(b.mean()), float(b.std(ddof=1)) if len(b) > 1 else 0.0],
           "after": [float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0],
           "difference": d["mean"]}
    if len(a) > 1:
        out["ci95"] = [d["ci_low"], d["ci_high"]]
    return out


def aggregate(rows: list[dict]) -> dict:
    epa = np.array([r["executions_per_accepted"] for r in rows], dtype=float)
    out = {
        "seeds": [r["seed"] for r in rows],
        "accepted": int(sum(r["accepted"] for r in rows)),
        "design_points": int(sum(r["design_points"] for r in rows)),
        "executions_per_accepted": [float(epa.mean()), float(epa.std(ddof=1)) if len(epa) > 1 else 0.0],
    }
    for method in ("gpr", "lwr"):
        if all(method in r for r in rows):
            out[method] = {m: paired([r[method][m][0] for r in rows], [r[method][m][1] for r in rows])
                           for m in METRICS}
    n_trials = {len(r["test_trials"]["seeds"]) for r in rows if "test_trials" in r}
    if len(n_trials) == 1 and all("test_trials" in r for r in rows):
        out["test_trials"] = {"trials": n_trials.pop()}
        for method in ("gpr", "lwr"):
            if all(method in r["test_trials"] for r in rows):
                out["test_trials"][method] = {
                    m: paired([r["test_trials"][method][m][0] for r in rows],
                              [r["test_trials"][method][m][1] for r in rows]) for m in METRICS}
    return out


def plot(rows: list[dict], path: Path) -> None:
    """Per seed: GPR's and LWR's fill error and spill (truth) before and after, and executions per accepted movement."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.6), layout="constrained")
    axes = fig.subplots(1, 3)
    seeds = [r["seed"] for r in rows]
    x = np.arange(len(rows))
    for ax, metric, title in ((axes[0], "fill_error_l_true", "fill error |0.2 l - glass|"),
                              (axes[1], "spill_l_true", "spill")):
        for j, (method, colour) in enumerate((("gpr", "tab:blue"), ("lwr", "tab:orange"))):
            if not all(method in r for r in rows):
                continue
            before = [r[method][metric][0] for r in rows]
            after = [r[method][metric][1] for r in rows]
            off = (j - 0.5) * 0.38
            ax.bar(x + off, before, 0.36, color=colour, alpha=0.3, label=f"{method.upper()} before")
            ax.bar(x + off, after, 0.18, color=colour, label=f"{method.upper()} after")
        ax.axhline({"fill_error_l_true": 0.02, "spill_l_true": 0.005}[metric], color="k", ls=":", lw=1,
                   label="target after")
        ax.set_xticks(x, [str(s) for s in seeds])
        ax.set_xlabel("seed")
        ax.set_ylabel("litres (simulator's truth)")
        ax.set_title(title)
    axes[0].legend(fontsize=7)
    epa = [r["executions_per_accepted"] for r in rows]
    axes[2].bar(x, epa, 0.5, color="tab:green")
    for xi, r in zip(x, rows):
        axes[2].text(xi, r["executions_per_accepted"], f"{r['accepted']}/{r['design_points']}", ha="center",
                     va="bottom", fontsize=8)
    axes[2].axhline(6, color="k", ls=":", lw=1)
    axes[2].set_xticks(x, [str(s) for s in seeds])
    axes[2].set_xlabel("seed (accepted / design points)")
    axes[2].set_title("executions per accepted movement")
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder of the seed folders (created)")
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2, 3, 4])
    ap.add_argument("--add", type=int, default=40, help="new movements per seed (the paper: 40)")
    ap.add_argument("--quick", action="store_true", help="fewer test queries")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--test-trials", type=int, default=1, metavar="N",
                    help="trials of every test query (reproduce --test-trials; default 1)")
    ap.add_argument("--collect", action="store_true", help="run nothing; report the finished seed folders")
    ap.add_argument("--json", type=Path, default=None, help="also write the report here")
    ap.add_argument("--plot", type=Path, default=None, help="also draw the seeds' results into this PNG")
    args = ap.parse_args(argv)

    from kinpractice.cli import main as cli

    args.out.mkdir(parents=True, exist_ok=True)
    if not args.collect:
        for seed in args.seeds:
            cmd = ["reproduce", "pouring", "--seed", str(seed), "--add", str(args.add), "--workers", str(args.workers),
                   "--out", str(args.out / f"seed-{seed}"), "--test-trials", str(args.test_trials)]
            cmd += ["--quick"] if args.quick else []
            code = cli(cmd)
            if code:
                return code
    rows = []
    for path in sorted(args.out.glob("seed-*/summary.json"), key=lambda p: int(p.parent.name.split("-")[1])):
        rows.append(seed_row(json.loads(path.read_text())))
    if not rows:
        print(f"no finished seed folder under {args.out}", file=sys.stderr)
        return 2
    report = {"scenario": "pouring_seeds", "command": "kinpractice reproduce pouring --seed S --add N --workers W --test-trials T",
              "add": args.add, "quick": args.quick, "runs": rows, "over_seeds": aggregate(rows)}
    text = json.dumps(report, indent=1)
    if args.json is not None:
        args.json.write_text(text + "\n")
    if args.plot is not None:
        plot(rows, args.plot)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
