"""report.html: self-contained (no network reference), every figure embedded, the summary's numbers shown."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest

from kinpractice.experiments.report import comparison_rows, write_report


def _png(path, colour):
    from PIL import Image

    Image.fromarray(np.full((8, 12, 3), colour, dtype=np.uint8)).save(path, format="PNG")
    return path


def _pouring_summary():
    return {
        "task": "pouring", "seed": 3, "method": "gpr", "quick": True,
        "units": {"reward": "1", "fill_error_l": "l", "spill_l": "l"},
        "sizes": {"demonstrations": 8, "new_query_points": 4, "test_queries": 6},
        "search": {"threshold": 0.9, "max_executions": 10, "n_rollouts": 5},
        "before": {"examples": 8, "mean": {"reward": 0.61234, "fill_error_l": 0.0712345, "spill_l": 0.0298765},
                   "failures": 1},
        "after": {"examples": 12, "mean": {"reward": 0.84321, "fill_error_l": 0.0187654, "spill_l": 0.0012345},
                  "failures": 0},
        "expansion": {"design_points": 4, "accepted": 4, "total_executions": 37, "executions_per_accepted": 9.25,
                      "history": [{"accepted": True, "executions": 9}]},
        "paper": {"source": "the structured-exploration paper, section IV", "demonstrations": 8,
                  "new_movements": 40, "executions_per_new_movement": 10,
                  "fill_error_l": {"before": 0.08, "after": 0.02}, "spill_l": {"before": 0.03, "after": 0.0}},
        "other_generalizers": {"lwr": {"before": {"examples": 8, "mean": {"reward": 0.5555}, "failures": 2},
                                       "after": {"examples": 12, "mean": {"reward": 0.7777}, "failures": 0}}},
        "wall_time_s": 123.45,
    }


def _leaves(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _leaves(v)
    elif isinstance(value, list):
        for v in value:
            yield from _leaves(v)
    else:
        yield value


def test_pouring_report_is_self_contained_with_figures_and_numbers(tmp_path):
    (tmp_path / "figures").mkdir()
    figs = {"fig3": "figures/fig3.png", "fig5": str(_png(tmp_path / "figures" / "fig5.png", (200, 30, 30)))}
    _png(tmp_path / "figures" / "fig3.png", (10, 120, 240))
    summary = _pouring_summary()
    out = write_report(summary, figs, tmp_path / "report.html")
    text = out.read_text(encoding="utf-8")
    assert not re.search(r"https?://", text), "the report must not reference any network resource"
    assert "<script" not in text and "<link" not in text and "@import" not in text
    # Every figure is embedded byte for byte.
    for rel in ("figures/fig3.png", "figures/fig5.png"):
        assert base64.b64encode((tmp_path / rel).read_bytes()).decode("ascii") in text
    assert text.count("data:image/png;base64,") == 2
    # The paper's numbers and ours side by side (4 significant digits in the table).
    table = text[text.index('<table class="comparison">'): text.index("</table>")]
    for number in ("0.08", "0.07123", "0.02", "0.01877", "0.03", "0.02988", "0.001234", "40", "9.25"):
        assert f">{number}<" in table, number
    # Every number of the summary is in the page (the full summary section holds them exactly).
    for leaf in _leaves(summary):
        if isinstance(leaf, (int, float)) and not isinstance(leaf, bool):
            assert json.dumps(leaf) in text, leaf
    # The settings of the run.
    assert ">threshold<" in text and ">max_executions<" in text and ">gpr<" in text


def test_comparison_rows_mark_better_and_worse():
    rows = {r["quantity"]: r for r in comparison_rows(_pouring_summary())}
    assert rows["fill_error_l, before practice"]["paper"] == 0.08
    assert rows["fill_error_l, before practice"]["ours"] == 0.0712345
    assert rows["spill_l, after practice"]["ours"] == 0.0012345
    assert rows["new movements"]["ours"] == 4 and rows["executions per new movement"]["ours"] == 9.25


def test_throwing_report_compares_latent_and_cdmp(tmp_path):
    case = {"runs": 2, "runs_with_hit": 2, "mean_throws_to_first_hit": 3.5, "std_throws_to_first_hit": 0.5,
            "max_throws_to_first_hit": 4, "mean_throws_to_first_hit_misses_as_budget_plus_1": 3.5,
            "initial_error": 0.4321, "final_error": 0.0123, "best_error": 0.0101, "error_unit": "m", "failed_throws": 0,
            "n_iterations": 10}
    summary = {
        "task": "throwing", "seeds": {"collection": 0, "learning": 0},
        "sizes": {"runs": 2, "iterations": 10, "model": {"latent_dim": 4, "training_throws": 200}},
        "learning": {"latent": {"exact": case}, "cdmp": {"exact": {**case,
                                                                    "mean_throws_to_first_hit_misses_as_budget_plus_1": 7.25}}},
        "latent_faster_everywhere": True,
        "paper": {"source": "the autoencoder paper", "comparison_model": {"latent_dim": 4, "training_throws": 200},
                  "runs_per_case": 25, "claim": "latent space converges faster than CDMP space for every reward system"},
        "figures": {"fig4": "fig4.png"}, "wall_time_s": 9.5,
    }
    _png(tmp_path / "fig4.png", (0, 0, 0))
    text = write_report(summary, summary["figures"], tmp_path / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"https?://", text)
    assert "3.5 (CDMP space: 7.25)" in text and "latent space converges faster" in text
    assert ">0.4321<" in text  # the learning table shows the initial error
    assert base64.b64encode((tmp_path / "fig4.png").read_bytes()).decode("ascii") in text


def test_missing_figure_is_a_value_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        write_report(_pouring_summary(), {"fig3": "nope.png"}, tmp_path / "report.html")
    assert not (tmp_path / "report.html").exists()


def _chromium():
    import shutil

    return next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"),
                             shutil.which("google-chrome")) if p), None)


@pytest.mark.gui
def test_report_renders_in_a_real_browser_with_its_figures(tmp_path):
    """Headless Chromium shows the page: the screenshot has the embedded figure's colour in it."""
    import subprocess

    from PIL import Image

    browser = _chromium()
    if browser is None:
        pytest.skip("no chromium (apt-get install chromium); the browser check needs it")
    (tmp_path / "figures").mkdir()
    colour = (10, 120, 240)
    big = tmp_path / "figures" / "fig3.png"
    Image.fromarray(np.full((300, 400, 3), colour, dtype=np.uint8)).save(big, format="PNG")
    page = write_report(_pouring_summary(), {"fig3": "figures/fig3.png"}, tmp_path / "report.html")
    shot = tmp_path / "shot.png"
    # No network at all: the proxy is a closed port, so any fetch the page tried would fail.
    run = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                          "--disable-background-networking", "--disable-component-update", "--disable-sync",
                          "--proxy-server=127.0.0.1:9", f"--user-data-dir={tmp_path / 'profile'}",
                          "--window-size=1200,3000", f"--screenshot={shot}", page.as_uri()],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and shot.exists(), run.stderr[-2000:]
    pixels = np.asarray(Image.open(shot).convert("RGB"))
    assert pixels.shape[:2] == (3000, 1200)
    # The figure is drawn: a block of its exact colour, at least a tenth of its own area.
    match = np.all(pixels == np.array(colour, dtype=np.uint8), axis=2)
    assert match.sum() >= 0.1 * 300 * 400
    # And the page has text on it (dark pixels), not only the figure.
    assert (pixels.max(axis=2) < 80).sum() > 1000
