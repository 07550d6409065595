"""The results page (``smm-gym report``): a self-contained static site, ``index.html`` and its
``assets/``, built from stored records and tuning studies alone; no server, opens from
``file://``.

Contents: the headline table and one table per cell (click a column title to sort), success
against displacement and overlap, one episode per controller and cell (an animated GIF and its
pose-error curves), and each tuning study's history and parameter importances (Optuna's plotly
figures, with the ``tune`` extra).
"""

from __future__ import annotations

import html
import math
import os
import re
import warnings
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from smm_gym.evaluation.figures import (
    DISPLACEMENT_BINS,
    OVERLAP_BINS,
    episode_animation,
    success_curve,
)
from smm_gym.evaluation.headline import HEADLINE_KEYS, headline_rows
from smm_gym.evaluation.leaderboard import SUCCESS_KEYS, row_label, summarize
from smm_gym.evaluation.results import (
    MalformedRecordWarning,
    atomic_text,
    read_records,
    record_key,
)
from smm_gym.geometry import so3_exp

#: Frames per episode GIF at most (every k-th step is drawn).
GIF_FRAMES = 24

STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1, h2, h3 { font-weight: 600; } table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
th, td { padding: 3px 8px; border-bottom: 1px solid #ddd; text-align: right; }
th:first-child, td:first-child { text-align: left; }
table.sortable th { cursor: pointer; user-select: none; background: #f4f4f4; }
table.sortable th[data-dir="asc"]::after { content: " \\25B2"; }
table.sortable th[data-dir="desc"]::after { content: " \\25BC"; }
.figures img { max-width: 48%; } details { margin: 0.3em 0 0.8em; }
.episode img { vertical-align: top; margin-right: 1em; max-width: 45%; } .note { color: #666; }
"""

SORT_SCRIPT = """
for (const table of document.querySelectorAll("table.sortable")) {
  table.querySelectorAll("th").forEach((th, column) => th.addEventListener("click", () => {
    const dir = th.dataset.dir === "desc" ? "asc" : "desc";
    table.querySelectorAll("th").forEach((other) => delete other.dataset.dir);
    th.dataset.dir = dir;
    const key = (row) => row.cells[column].dataset.v ?? row.cells[column].textContent;
    const rows = [...table.tBodies[0].rows].sort((a, b) => {
      const x = key(a), y = key(b), nx = parseFloat(x), ny = parseFloat(y);
      const order = isNaN(nx) || isNaN(ny) ? x.localeCompare(y) : nx - ny;
      return dir === "asc" ? order : -order;
    });
    rows.forEach((row) => table.tBodies[0].appendChild(row));
  }));
}
"""


def tuning_studies(directory: Path) -> list[Path]:
    """The Optuna studies of a results directory (``tuning/*.db``)."""
    return sorted(directory.glob("tuning/*.db"))


def load_records(paths: list[Path]) -> tuple[list[dict[str, Any]], list[str]]:
    """The well-formed records of the JSONL ``paths`` (the last of each key kept) and one line
    per malformed line or unreadable file."""
    problems: list[str] = []
    records: dict[tuple, dict[str, Any]] = {}
    for path in paths:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", MalformedRecordWarning)
            try:
                found = read_records(path)
            except (OSError, UnicodeDecodeError) as exc:
                problems.append(f"{path}: unreadable ({exc})")
                found = []
        problems += [str(w.message) for w in caught if w.category is MalformedRecordWarning]
        for record in found:
            records[record_key(record)] = record
    return list(records.values()), problems


def write_report(
    records: list[dict[str, Any]],
    directory: str | Path,
    *,
    title: str = "smm-gym results",
    studies: Sequence[Path] = (),
    problems: Sequence[str] = (),
    episodes: bool = True,
) -> Path:
    """Write ``directory/index.html`` and ``directory/assets/``; the page's path. ``studies``:
    Optuna SQLite files; ``episodes``: draw each controller's episode per cell (the GIFs are
    kept between runs, named by the record they show)."""
    out = Path(directory)
    assets = out / "assets"
    assets.mkdir(parents=True, exist_ok=True)
    parts = [f"<h1>{_e(title)}</h1>", _summary_line(records)]
    if problems:
        items = "".join(f"<li>{_e(p)}</li>" for p in problems)
        parts.append(f"<h2>Skipped input</h2><ul class='note'>{items}</ul>")
    if records:
        parts += [
            "<h2>Headline</h2>",
            "<p class='note'>Each rate is the mean of a controller's per-cell rates, with a "
            "stratified-bootstrap 95 % interval; precise: below 1 mm and 0.1 deg; 1 cm: below "
            "1 cm and 1 deg; Inria: below 10 % of the initial errors or 1 cm / 1 deg.</p>",
            _headline_table(records),
            "<h2>Success against displacement and overlap</h2>",
            _curves(records, assets),
            "<h2>Cells</h2>",
            *_cells(records, assets, episodes),
        ]
    parts += _studies(studies, assets)
    with_plotly = studies and (assets / "plotly.min.js").exists()
    plotly = "<script src='assets/plotly.min.js'></script>" if with_plotly else ""
    page = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>{_e(title)}</title><style>{STYLE}</style>{plotly}</head><body>"
        + "\n".join(parts)
        + f"<script>{SORT_SCRIPT}</script></body></html>\n"
    )
    return _write_text(out / "index.html", page)


def _summary_line(records: list[dict[str, Any]]) -> str:
    if not records:
        return "<p>No records: nothing to tabulate.</p>"
    cells = {(r["env"], r["scenario"]) for r in records}
    controllers = {r["controller"] for r in records}
    versions = sorted({str(r.get("meta", {}).get("suite", "?")) for r in records})
    return (
        f"<p>{len(records)} episodes of {len(controllers)} controllers on {len(cells)} cells "
        f"(smm-gym {', '.join(versions)}).</p>"
    )


def _headline_table(records: list[dict[str, Any]]) -> str:
    header = ["controller", "cells", "episodes", *(f"{t} %" for t in HEADLINE_KEYS.values())]
    header += ["median iterations", "ms/step"]
    body = []
    for row in headline_rows(records):
        cells = [_td(row_label(row)), _td(row["cells"]), _td(row["episodes"])]
        for key in HEADLINE_KEYS:
            rate, (low, high) = row[key]["rate"], row[key]["ci95"]
            cells.append(_td(f"{100 * rate:.0f} [{100 * low:.0f}, {100 * high:.0f}]", rate))
        cells += [_td(_g(row["median_iterations"])), _td(f"{row['ms_per_step']:.2f}")]
        body.append(cells)
    return _table(header, body, "headline")


def _curves(records: list[dict[str, Any]], assets: Path) -> str:
    figures = (
        (
            "initial_translation_error",
            DISPLACEMENT_BINS,
            "displacement",
            "initial translation error (m)",
        ),
        ("initial_visible_fraction", OVERLAP_BINS, "overlap", "initial overlap (visible fraction)"),
    )
    images = []
    for key, bins, name, label in figures:
        path = success_curve(
            records, key, bins, assets / f"success_vs_{name}.png", label, f"success against {name}"
        )
        images.append(f"<img src='assets/{path.name}' alt='success against {name}'>")
    return f"<div class='figures'>{''.join(images)}</div>"


def _cells(records: list[dict[str, Any]], assets: Path, episodes: bool) -> list[str]:
    by_cell: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        by_cell[(r["env"], r["scenario"])].append(r)
    header = ["controller", "episodes", *SUCCESS_KEYS, "median iterations", "ms/step"]
    parts = []
    for (env, scenario), rs in sorted(by_cell.items()):
        anchor = _slug(f"{env}-{scenario}")
        body = []
        for row in summarize(rs):
            cells = [_td(row_label(row)), _td(row["episodes"])]
            for key in SUCCESS_KEYS:
                low, high = row[f"{key}_ci"]
                cells.append(
                    _td(f"{100 * row[key]:.0f} [{100 * low:.0f}, {100 * high:.0f}]", row[key])
                )
            cells += [_td(_g(row["iterations"])), _td(f"{row['ms_per_step']:.2f}")]
            body.append(cells)
        parts.append(f"<h3 id='{anchor}'>{_e(env)}, {_e(scenario)}</h3>")
        parts.append(_table(header, body, anchor))
        if episodes:
            parts += _episodes(rs, assets)
    return parts


def _episodes(records: list[dict[str, Any]], assets: Path) -> list[str]:
    """One ``<details>`` per controller: its first stored episode with a trajectory."""
    first: dict[str, dict[str, Any]] = {}
    for r in sorted(records, key=lambda r: r["episode"]):
        if r.get("trajectory") and r["controller"] not in first:
            first[r["controller"]] = r
    parts = []
    for controller, record in sorted(first.items()):
        stem = _slug(
            f"{controller}-{record['env']}-{record['scenario']}-{record['episode']}-"
            f"{record['config'][:10]}"
        )
        gif, curve = assets / f"{stem}.gif", assets / f"{stem}.png"
        if not gif.exists():
            steps = len(record["trajectory"]["camera"])
            tmp = gif.with_suffix(".tmp.gif")
            episode_animation(record, tmp, every=max(1, math.ceil(steps / GIF_FRAMES)), scale=1)
            os.replace(tmp, gif)
        if not curve.exists():
            error_curves(record, curve)
        outcome = "precise" if record["success"] else (record["failure"] or record["stop_reason"])
        parts.append(
            f"<details class='episode'><summary>{_e(controller)}: episode {record['episode']} "
            f"({_e(record.get('label', ''))}), {outcome}, {record['iterations']} iterations"
            f"</summary><img src='assets/{gif.name}' alt='{_e(controller)} episode' "
            f"loading='lazy'><img src='assets/{curve.name}' alt='{_e(controller)} errors' "
            "loading='lazy'></details>"
        )
    return parts


def error_curves(record: dict[str, Any], path: Path) -> Path:
    """Translation (mm) and rotation (deg) error of the camera to its desired pose per
    iteration of a recorded episode, on log axes, as a PNG."""
    trajectory = record["trajectory"]
    camera = np.asarray(trajectory["camera"], dtype=np.float64)
    desired = np.asarray(trajectory["desired_camera"], dtype=np.float64)
    translation = 1e3 * np.linalg.norm(camera[:, :3] - desired[:3], axis=1)
    target = so3_exp(desired[3:])
    rotation = [
        math.degrees(math.acos(np.clip((np.trace(target.T @ so3_exp(row[3:])) - 1) / 2, -1, 1)))
        for row in camera
    ]
    fig, ax = plt.subplots(figsize=(4.4, 2.6), dpi=100)
    ax.semilogy(np.maximum(translation, 1e-4), label="translation (mm)")
    ax.semilogy(np.maximum(rotation, 1e-5), label="rotation (deg)")
    ax.axhline(1.0, color="grey", lw=0.6, ls=":")
    ax.set(xlabel="iteration", title="pose error")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def _studies(studies: Sequence[Path], assets: Path) -> list[str]:
    if not studies:
        return []
    try:
        import optuna
        import plotly.offline
    except ImportError:
        return ["<h2>Tuning studies</h2><p>Install the <code>tune</code> extra to show them.</p>"]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    plotly_js = assets / "plotly.min.js"
    if not plotly_js.exists():
        _write_text(plotly_js, plotly.offline.get_plotlyjs())
    parts = ["<h2>Tuning studies</h2>"]
    for path in studies:
        storage = f"sqlite:///{path}"
        for name in optuna.get_all_study_names(storage):
            study = optuna.load_study(study_name=name, storage=storage)
            done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
            parts.append(f"<h3>{_e(name)} ({len(done)} trials, {_e(path.name)})</h3>")
            if not done:
                parts.append("<p class='note'>No completed trial.</p>")
                continue
            best = study.best_trial
            rows = [[_td(k), _td(_g(v))] for k, v in sorted(best.params.items())]
            parts.append(f"<p>Best value {_g(best.value)} (trial {best.number}):</p>")
            parts.append(_table(["parameter", "value"], rows, _slug(f"{name}-best")))
            figures = [optuna.visualization.plot_optimization_history(study)]
            if len(done) > 1 and best.params:
                figures.append(optuna.visualization.plot_param_importances(study))
            parts += [f.to_html(full_html=False, include_plotlyjs=False) for f in figures]
    return parts


def _table(header: list[str], rows: list[list[str]], name: str) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join(f"<tr>{''.join(row)}</tr>" for row in rows)
    return (
        f"<table class='sortable' id='t-{name}'><thead><tr>{head}</tr></thead>"
        f"<tbody>{body}</tbody></table>"
    )


def _td(text: Any, value: float | None = None) -> str:
    """A cell; ``value`` is what the column sorts by when the text is not a number."""
    sort = "" if value is None or math.isnan(value) else f" data-v='{value:.6g}'"
    return f"<td{sort}>{_e(text)}</td>"


def _g(value: Any) -> str:
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:g}"
    return str(value)


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.-]+", "_", text).strip("_")


def _write_text(path: Path, text: str) -> Path:
    with atomic_text(path) as handle:
        handle.write(text)
    return path
