"""A reproduction's ``report.html``: the paper's numbers beside ours, the figures, the run's settings.

One self-contained file (figures as base64 ``data:`` URIs, CSS inline, no
script, no font or stylesheet fetched), so it opens from disk, from an e-mail
attachment or a CI artefact alike. :func:`write_report` takes the summary a
reproduction writes to ``summary.json``; it understands the two summary
layouts of this package (the structured-exploration reproduction: ``before``
/ ``after`` evaluations against ``paper`` metrics; the autoencoder one:
``learning`` per space and reward) and shows any other summary's numbers in
the settings and full-summary sections.

Only the standard library is imported here: every module of
:mod:`kinpractice.experiments` is imported when the command line starts.
"""

from __future__ import annotations

import base64
import html
import json
import os
from pathlib import Path
from typing import Any, Iterable, Mapping

__all__ = ["REPORT_NAME", "comparison_rows", "write_report"]

REPORT_NAME = "report.html"

_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 70em;
       padding: 0 1.5em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { font-size: 1.25em; margin-top: 1.8em;
     border-bottom: 1px solid #ccc; padding-bottom: 0.2em; }
p.sub { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.95em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.7em; text-align: left; vertical-align: top; }
th { background: #f0f2f5; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.better td.ours { background: #e6f4e6; } tr.worse td.ours { background: #fbeaea; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { color: #444; font-size: 0.9em; }
table.kv td:first-child { color: #555; white-space: nowrap; }
pre { background: #f6f8fa; padding: 1em; overflow-x: auto; font-size: 0.8em; }
"""


def _fmt(value: Any) -> str:
    """A number as a person reads it (4 significant digits); anything else as text."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if value is None:
        return "-"
    return str(value)


def _get(d: Mapping, *keys, default=None):
    for k in keys:
        if not isinstance(d, Mapping) or k not in d:
            return default
        d = d[k]
    return d


def comparison_rows(summary: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Rows (quantity, paper, ours, unit, lower_is_better) comparing the paper's numbers with the run's.

    Structured-exploration layout: for every metric the paper gives before
    and after practice, the run's mean at the same stage; then the sizes
    (demonstrations, new movements, executions per new movement).
    Autoencoder layout: the sizes of the comparison and, per reward, the
    mean throws to the first hit in latent and in CDMP space (the paper's
    claim: fewer in latent space for every reward).
    """
    paper = summary.get("paper") or {}
    rows: list[dict[str, Any]] = []
    units = summary.get("units") or {}
    if "before" in summary and "after" in summary:
        for metric, ref in paper.items():
            if not (isinstance(ref, Mapping) and {"before", "after"} <= set(ref)):
                continue
            for stage, label in (("before", "before practice"), ("after", "after practice")):
                rows.append({"quantity": f"{metric}, {label}", "paper": ref[stage],
                             "ours": _get(summary, stage, "mean", metric), "unit": units.get(metric, ""),
                             "lower_is_better": True})
        for name, paper_key, ours in (
            ("demonstrations", "demonstrations", _get(summary, "sizes", "demonstrations")),
            ("new movements", "new_movements", _get(summary, "expansion", "accepted")),
            ("executions per new movement", "executions_per_new_movement",
             _get(summary, "expansion", "executions_per_accepted")),
        ):
            if paper_key in paper:
                rows.append({"quantity": name, "paper": paper[paper_key], "ours": ours, "unit": "",
                             "lower_is_better": name == "executions per new movement"})
    elif "learning" in summary:
        model = paper.get("comparison_model") or {}
        ours_model = _get(summary, "sizes", "model") or {}
        for key in ("latent_dim", "training_throws"):
            if key in model:
                rows.append({"quantity": f"comparison autoencoder {key.replace('_', ' ')}", "paper": model[key],
                             "ours": ours_model.get(key), "unit": "", "lower_is_better": None})
        if "runs_per_case" in paper:
            rows.append({"quantity": "learning runs per case", "paper": paper["runs_per_case"],
                         "ours": _get(summary, "sizes", "runs"), "unit": "", "lower_is_better": None})
        learning = summary.get("learning") or {}
        key = "mean_throws_to_first_hit_misses_as_budget_plus_1"
        for reward in sorted(set(learning.get("latent", {})) | set(learning.get("cdmp", {}))):
            lat, cd = _get(learning, "latent", reward, key), _get(learning, "cdmp", reward, key)
            rows.append({"quantity": f"throws to first hit, {reward} reward, in latent space",
                         "paper": "fewer than in CDMP space", "ours": lat, "unit": "throws",
                         "reference": cd, "lower_is_better": True})
        if "claim" in paper:
            rows.append({"quantity": "latent space converges faster for every reward", "paper": paper["claim"],
                         "ours": summary.get("latent_faster_everywhere"), "unit": "", "lower_is_better": None})
    return rows


def _comparison_table(summary: Mapping[str, Any]) -> str:
    rows = comparison_rows(summary)
    if not rows:
        return "<p>The summary has no paper numbers to compare with.</p>"
    out = ['<table class="comparison"><tr><th>quantity</th><th>paper</th><th>this run</th><th>unit</th></tr>']
    for r in rows:
        paper, ours = r["paper"], r["ours"]
        ref = r.get("reference")
        cls = ""
        target = ref if ref is not None else paper
        if r["lower_is_better"] and isinstance(ours, (int, float)) and isinstance(target, (int, float)) \
                and not isinstance(ours, bool):
            cls = ' class="better"' if ours <= target else ' class="worse"'
        ours_text = _fmt(ours) if ref is None else f"{_fmt(ours)} (CDMP space: {_fmt(ref)})"
        out.append(f'<tr{cls}><td>{html.escape(r["quantity"])}</td><td class="num">{html.escape(_fmt(paper))}</td>'
                   f'<td class="num ours">{html.escape(ours_text)}</td><td>{html.escape(str(r["unit"]))}</td></tr>')
    out.append("</table>")
    return "\n".join(out)


def _learning_table(summary: Mapping[str, Any]) -> str:
    learning = summary.get("learning")
    if not isinstance(learning, Mapping) or not learning:
        return ""
    cols = ("runs", "runs_with_hit", "mean_throws_to_first_hit", "std_throws_to_first_hit",
            "mean_throws_to_first_hit_misses_as_budget_plus_1", "std_throws_to_first_hit_misses_as_budget_plus_1",
            "initial_error", "final_error", "best_error",
            "error_unit", "failed_throws")
    out = ["<h3>Learning per space and reward</h3>", "<table><tr><th>space</th><th>reward</th>"]
    out += [f"<th>{html.escape(c.replace('_', ' '))}</th>" for c in cols]
    out.append("</tr>")
    for space, per_reward in learning.items():
        for reward, case in (per_reward or {}).items():
            out.append(f"<tr><td>{html.escape(space)}</td><td>{html.escape(reward)}</td>")
            out += [f'<td class="num">{html.escape(_fmt(_get(case, c)))}</td>' for c in cols]
            out.append("</tr>")
    out.append("</table>")
    return "\n".join(out)


def _table(title: str, header: list[str], rows: list[list[Any]], note: str = "") -> str:
    out = [f"<h3>{html.escape(title)}</h3>"]
    if note:
        out.append(f"<p>{html.escape(note)}</p>")
    out.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>")
    for r in rows:
        out.append("<tr>" + "".join(f'<td class="num">{html.escape(_fmt(v))}</td>' for v in r) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _collection_table(summary: Mapping[str, Any]) -> str:
    c = summary.get("collection")
    if not isinstance(c, Mapping) or "targets_learned" not in c:
        return ""
    spec = _get(c, "pca_spectrum", "cumulative") or {}
    rows = [["targets", c.get("targets")],
            [f"targets whose first throw missed by more than {_fmt(c.get('must_learn_error'))}",
             c.get("targets_to_learn")],
            ["... of them learned (a hit within the budget)", c.get("targets_learned")],
            ["roll-outs stored", c.get("done")], ["hits", c.get("hits")], ["failed throws", c.get("failures")],
            ["failure fraction", c.get("failure_fraction")]]
    rows += [[f"failures: {k}", v] for k, v in (c.get("failures_by_reason") or {}).items()]
    rows += [[f"PCA of the standardized vectors: variance in the first {k} components", v] for k, v in spec.items()]
    ratios = _get(c, "pca_spectrum", "explained_variance_ratio") or []
    rows.append(["explained-variance ratios, first 10", ", ".join(f"{v:.3f}" for v in ratios[:10])])
    return _table("Roll-out database", ["quantity", "value"], rows)


def _study_table(summary: Mapping[str, Any]) -> str:
    study = summary.get("study")
    if not isinstance(study, Mapping) or "table" not in study:
        return ""
    rows = [[r["model"], r["database_size"], r["latent_dim"], r.get("position_mse_m2"), r.get("position_mse_m2_std"),
             r.get("orientation_mse_rad2"), r.get("orientation_mse_rad2_std")] for r in study["table"]]
    note = (f"Test throws: {study.get('n_test')} throws of the held-out targets {study.get('test_targets')} "
            f"(split {study.get('split')}); mean and spread over training seeds {study.get('training_seeds')}. "
            "mean_throw: every test throw replaced by the mean training throw.")
    return _table("Reconstruction study (Fig. 3)", ["model", "database size", "L", "position MSE (m^2)", "std",
                                                    "orientation MSE (rad^2)", "std"], rows, note)


def _tuning_table(summary: Mapping[str, Any]) -> str:
    tuning = summary.get("tuning")
    if not isinstance(tuning, Mapping) or "spaces" not in tuning:
        return ""
    spread = tuning.get("landing_spread") or {}
    rows = []
    for space, t in tuning["spaces"].items():
        shifts = {s["factor"]: s for s in spread.get(space, [])}
        for g in t["grid"]:
            sp = shifts.get(g["factor"], {})
            rows.append([space, g["factor"], json.dumps(g["step"]), g["mean_censored"], g["runs_with_hit"],
                         g["failed_throws"], sp.get("mean_shift"), sp.get("failed"),
                         "chosen" if g["factor"] == t["chosen_factor"] else ""])
    matched = tuning.get("spread_matched") or {}
    note = (f"Same grid of factors and budget ({_fmt(tuning.get('budget_rollouts_per_space'))} roll-outs) for each "
            f"space, reward {tuning.get('reward')}, tuning seed {tuning.get('seed')}, {len(tuning.get('targets', []))} "
            "tuning targets away from the evaluation targets; score: mean throws to first hit, misses as budget + 1. "
            f"Latent factor matching the tuned CDMP step's landing spread: {_fmt(matched.get('factor'))}"
            f"{' (clamped to the grid)' if matched.get('clamped') else ''}.")
    return _table("Step tuning", ["space", "factor", "step", "score", "runs with hit", "failed throws",
                                  "landing shift of one sample", "failed samples", ""], rows, note)


def _paired_table(summary: Mapping[str, Any]) -> str:
    paired = summary.get("paired_differences")
    if not isinstance(paired, Mapping) or not paired:
        return ""
    rows = [[reward, name.replace("_minus_", " - "), d["n"], d["mean"], d["ci_low"], d["ci_high"]]
            for reward, per in paired.items() for name, d in per.items()]
    return _table("Paired differences of throws to first hit", ["reward", "comparison", "pairs", "mean",
                                                                 "95 % CI low", "95 % CI high"], rows,
                  "Paired over the same target and run seed; misses counted as budget + 1; Student-t interval.")


def _evaluation_table(summary: Mapping[str, Any]) -> str:
    before, after = summary.get("before"), summary.get("after")
    if not (isinstance(before, Mapping) and isinstance(after, Mapping)):
        return ""
    units = summary.get("units") or {}
    metrics = list(dict.fromkeys(list(before.get("mean", {})) + list(after.get("mean", {}))))
    out = ["<h3>Generalization before and after practice (means over the test queries)</h3>",
           "<table><tr><th>generalizer</th><th>stage</th><th>examples</th><th>failures</th>"]
    out += [f"<th>{html.escape(m)}{' (' + html.escape(units[m]) + ')' if units.get(m) else ''}</th>" for m in metrics]
    out.append("</tr>")
    stages = [(summary.get("method", "?"), "before", before), (summary.get("method", "?"), "after", after)]
    for method, ev in (summary.get("other_generalizers") or {}).items():
        stages += [(method, stage, ev[stage]) for stage in ("before", "after") if stage in ev]
    for method, stage, ev in stages:
        out.append(f"<tr><td>{html.escape(str(method))}</td><td>{stage}</td>"
                   f'<td class="num">{_fmt(ev.get("examples"))}</td><td class="num">{_fmt(ev.get("failures"))}</td>')
        out += [f'<td class="num">{html.escape(_fmt(_get(ev, "mean", m)))}</td>' for m in metrics]
        out.append("</tr>")
    out.append("</table>")
    trials = summary.get("test_trials")
    if isinstance(trials, Mapping) and trials.get("seeds"):
        out.append(f"<h3>Over {len(trials['seeds'])} trials of every test query (mean &plusmn; std of the "
                   "trials' means)</h3>")
        out.append("<table><tr><th>generalizer</th><th>stage</th>"
                   + "".join(f"<th>{html.escape(m)}</th>" for m in metrics) + "</tr>")
        for method, stage, _ in stages:
            ev = (trials.get(method) or {}).get(stage) or {}
            cells = [f'<td class="num">{html.escape(_fmt(_get(ev, "mean", m)))} &plusmn; '
                     f'{html.escape(_fmt(_get(ev, "std", m)))}</td>' for m in metrics]
            out.append(f"<tr><td>{html.escape(str(method))}</td><td>{stage}</td>{''.join(cells)}</tr>")
        out.append("</table>")
    return "\n".join(out)


def _kv_table(value: Any, depth: int = 0) -> str:
    """Nested mappings as nested two-column tables; short lists inline, long ones summarised."""
    if isinstance(value, Mapping):
        rows = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{_kv_table(v, depth + 1)}</td></tr>"
                       for k, v in value.items())
        return f'<table class="kv">{rows}</table>'
    if isinstance(value, (list, tuple)):
        if len(value) <= 12 and all(not isinstance(v, (Mapping, list, tuple)) for v in value):
            return html.escape(", ".join(_fmt(v) for v in value))
        return f"{len(value)} entries (in the full summary below)"
    return html.escape(_fmt(value))


#: Summary keys shown as the run's settings (when present).
_SETTINGS = ("task", "seed", "seeds", "method", "generalizer", "quick", "sizes", "search", "learning_config", "database", "model",
             "wall_time_s")


def _settings(summary: Mapping[str, Any]) -> dict[str, Any]:
    out = {k: summary[k] for k in _SETTINGS if k in summary}
    collection = summary.get("collection")
    if isinstance(collection, Mapping) and "config" in collection:
        out["collection config"] = collection["config"]
    return out


def _figure_html(name: str, path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    mime = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".jpeg": "image/jpeg",
            ".svg": "image/svg+xml"}.get(path.suffix.lower())
    if mime is None:
        raise ValueError(f"figure {path} is not a PNG, GIF, JPEG or SVG image")
    return (f'<figure id="{html.escape(name)}"><img alt="{html.escape(name)}" src="data:{mime};base64,{data}">'
            f"<figcaption>{html.escape(name)}: {html.escape(path.name)}</figcaption></figure>")


def write_report(summary: Mapping[str, Any], figures: Mapping[str, Any] | Iterable[Any], out_path,
                 *, title: str | None = None) -> Path:
    """Write ``report.html``: the paper's numbers and ours, the figures embedded, the settings, the summary.

    Parameters
    ----------
    summary : mapping
        What the reproduction wrote to ``summary.json`` (JSON-serialisable).
    figures : mapping name -> path, or iterable of paths
        Image files (PNG, GIF, JPEG, SVG) to embed, in order; relative paths
        are taken relative to the folder of ``out_path``.
    out_path : path
        The HTML file to write (atomically: a reader never sees half of it).
    title : str, optional
        Page title (default: "kinpractice reproduction: <task>").

    Returns
    -------
    Path
        ``out_path``.
    """
    out_path = Path(out_path)
    base = out_path.parent
    items = figures.items() if isinstance(figures, Mapping) else ((Path(f).stem, f) for f in figures)
    resolved = []
    for name, f in items:
        path = Path(f) if Path(f).is_absolute() else base / f
        if not path.is_file():
            raise ValueError(f"figure {name!r}: {path} does not exist")
        resolved.append((str(name), path))
    task = summary.get("task", "?")
    title = title or f"kinpractice reproduction: {task}"
    paper = summary.get("paper") or {}
    source = paper.get("source", "")
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f'<p class="sub">Paper: {html.escape(source)}' if source else '<p class="sub">',
        f"{' &middot; ' if source else ''}wall time {_fmt(summary.get('wall_time_s'))} s"
        f"{' &middot; quick run (fewer test queries or smaller sizes)' if summary.get('quick') else ''}</p>",
        "<h2>The paper and this run</h2>",
        _comparison_table(summary),
    ]
    claims = {k: v for k, v in paper.items() if isinstance(v, str) and k != "source"}
    if claims:
        parts.append("<p>The paper's statements:</p><ul>")
        parts += [f"<li>{html.escape(k)}: {html.escape(v)}</li>" for k, v in claims.items()]
        parts.append("</ul>")
    parts += [_collection_table(summary), _study_table(summary)]
    if isinstance(summary.get("study"), (str, Mapping, list)):
        study = summary["study"]
        findings = study.get("findings", study) if isinstance(study, Mapping) else study
        parts += ["<h3>Reconstruction study findings</h3>", _kv_table(findings)]
    parts += [_evaluation_table(summary), _tuning_table(summary), _learning_table(summary), _paired_table(summary)]
    parts.append("<h2>Figures</h2>")
    parts += [_figure_html(name, path) for name, path in resolved] or ["<p>No figures.</p>"]
    parts += ["<h2>Settings of this run</h2>", _kv_table(_settings(summary))]
    parts += ["<h2>Full summary</h2>", "<details><summary>summary.json</summary><pre>",
              html.escape(json.dumps(summary, indent=1)), "</pre></details>", "</body></html>"]
    text = "\n".join(p for p in parts if p)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    # Written beside the target and renamed over it (atomic); a plain open keeps the usual file mode.
    tmp = out_path.with_name(f".{out_path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, out_path)
    return out_path
