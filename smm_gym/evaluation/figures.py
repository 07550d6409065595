"""Figures of stored results: success-rate curves, the paper-style panel, episode animations."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import cv2
import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np

from smm_gym.evaluation.harness import make_env
from smm_gym.evaluation.metrics import wilson_interval
from smm_gym.geometry import make_pose

DISPLACEMENT_BINS = (0.0, 0.075, 0.15, 0.25, 0.35, 0.45, 0.6, 1.0)  # m
OVERLAP_BINS = tuple(np.linspace(0.0, 1.0, 11))


def success_curve(
    records: list[dict[str, Any]],
    key: str,
    bins: tuple[float, ...],
    path: Path,
    xlabel: str,
    title: str,
) -> Path:
    """Success rate (1 mm / 0.1 deg) with Wilson 95 % bars against a per-episode quantity."""
    by_controller: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        by_controller[r["controller"]].append(r)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    plot_rates(ax, dict(sorted(by_controller.items())), key, bins)
    return _save_rates(fig, ax, path, xlabel, title)


def plot_rates(
    ax: Any, by_name: dict[str, list[dict[str, Any]]], key: str, bins: tuple[float, ...]
) -> None:
    """One line per name on ``ax``: the success rate per bin of ``key`` with Wilson 95 % bars,
    the lines dodged apart; episodes whose ``key`` is not finite (invalid starts) are left out."""
    edges = np.asarray(bins)
    centres = 0.5 * (edges[1:] + edges[:-1])
    dodge = 0.15 * np.min(np.diff(edges)) / max(len(by_name), 1)
    for rank, (name, rows) in enumerate(by_name.items()):
        rows = [r for r in rows if np.isfinite(r[key])]
        values = np.array([r[key] for r in rows])
        success = np.array([r["success"] for r in rows])
        index = np.digitize(values, edges[1:-1])
        xs, ys, lo, hi = [], [], [], []
        for b in range(len(centres)):
            n = int(np.sum(index == b))
            if n == 0:
                continue
            k = int(np.sum(success[index == b]))
            low, high = wilson_interval(k, n)
            xs.append(centres[b] + (rank - len(by_name) / 2) * dodge)
            ys.append(k / n)
            lo.append(max(k / n - low, 0.0))  # Wilson bounds sit at p to rounding when p = 0 or 1
            hi.append(max(high - k / n, 0.0))
        ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=name)


def _save_rates(fig, ax, path: Path, xlabel: str, title: str) -> Path:
    """Label, grid and legend of a success-rate plot, written to ``path``."""
    ax.set(xlabel=xlabel, ylabel="success rate (1 mm, 0.1 deg)", ylim=(-0.05, 1.05), title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def severity_curve(
    records: list[dict[str, Any]], severity: dict[str, float], path: Path, xlabel: str
) -> Path:
    """Success rate (1 mm / 0.1 deg) with Wilson 95 % bars against the severity of each
    record's scenario (``severity``: scenario name -> severity), one line per controller."""
    by_controller: dict[str, dict[float, list[bool]]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        if r["scenario"] in severity:
            by_controller[r["controller"]][severity[r["scenario"]]].append(bool(r["success"]))
    return rate_curve(by_controller, path, xlabel, f"success rate against {xlabel}")


def rate_curve(
    cells: dict[str, dict[float, list[bool]]],
    path: Path,
    xlabel: str,
    title: str,
    log_x: bool = False,
) -> Path:
    """Success rates with Wilson 95 % bars against ``x``: ``cells[name][x]`` holds the
    successes of one line's point."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for name, points in sorted(cells.items()):
        xs = sorted(points)
        ks, ns = [sum(points[x]) for x in xs], [len(points[x]) for x in xs]
        ys = [k / n for k, n in zip(ks, ns, strict=True)]
        bounds = [wilson_interval(k, n) for k, n in zip(ks, ns, strict=True)]
        lo = [max(y - b[0], 0.0) for y, b in zip(ys, bounds, strict=True)]
        hi = [max(b[1] - y, 0.0) for y, b in zip(ys, bounds, strict=True)]
        ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=name)
    if log_x:
        ax.set_xscale("log")
    return _save_rates(fig, ax, path, xlabel, title)


def _episode_images(record: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(initial, final, desired) clean views of a recorded episode, re-rendered."""
    env = make_env(record["env"], 1, **record.get("env_kwargs", {}))
    traj = record["trajectory"]
    base = env.unwrapped
    views = [
        base.render_view(make_pose(p[:3], p[3:]))
        for p in (traj["camera"][0], traj["desired_camera"])
    ]
    # the final view; an arm's last pose can be one it cannot be put in (a collision ends the
    # episode there): the last recorded pose it can
    for p in traj["camera"][::-1]:
        try:
            views.insert(1, base.render_view(make_pose(p[:3], p[3:])))
            break
        except ValueError:
            continue
    env.close()
    return tuple(v[..., 0] if v.shape[-1] == 1 else v for v in views)


def episode_panel(record: dict[str, Any], path: Path) -> Path:
    """The seed paper's figure layout for one episode: initial, final and desired images,
    I - I* at the end, linear and angular velocities, feature error norm, camera path."""
    initial, final, desired = _episode_images(record)
    traj = record["trajectory"]
    twist = np.array(traj["twist"]) if traj["twist"] else np.zeros((0, len(traj["twist_axes"])))
    t = np.arange(len(twist)) * traj["dt"]
    camera = np.array(traj["camera"])
    fig = plt.figure(figsize=(12, 6), dpi=100)
    cmap = "gray" if initial.ndim == 2 else None
    for i, (image, title) in enumerate(
        ((initial, "initial image"), (final, "final image"), (desired, "desired image"))
    ):
        ax = fig.add_subplot(2, 4, i + 1)
        ax.imshow(image, cmap=cmap, vmin=0, vmax=255)
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    ax = fig.add_subplot(2, 4, 4)
    diff = final.astype(np.int16) - desired.astype(np.int16)
    ax.imshow(diff if diff.ndim == 2 else diff.mean(-1), cmap="gray", vmin=-128, vmax=128)
    ax.set_title("I - I* (final)", fontsize=9)
    ax.axis("off")
    axes = traj["twist_axes"]
    for slot, kind, unit in ((5, "v", "m/s"), (6, "w", "rad/s")):
        ax = fig.add_subplot(2, 4, slot)
        for j, name in enumerate(axes):
            if name.startswith(kind):
                ax.plot(t, twist[:, j], label=name)
        ax.set(
            xlabel="time (s)",
            ylabel=unit,
            title="linear velocity" if kind == "v" else "angular velocity",
        )
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    ax = fig.add_subplot(2, 4, 7)
    ax.semilogy(t, np.maximum(traj["feature_error_norm"], 1e-300) if len(t) else [])
    ax.set(xlabel="time (s)", title="feature error norm")
    ax.grid(alpha=0.3)
    ax = fig.add_subplot(2, 4, 8, projection="3d")
    ax.plot(camera[:, 0], camera[:, 1], camera[:, 2])
    ax.scatter(*camera[0, :3], marker="o", label="start")
    ax.scatter(*traj["desired_camera"][:3], marker="*", s=60, label="desired")
    ax.set_title("camera path (m)", fontsize=9)
    ax.legend(fontsize=7)
    status = "converged" if record["success"] else f"failed ({record['failure'] or 'stop'})"
    fig.suptitle(
        f"{record['controller']} on {record['env']}, {record['scenario']} "
        f"{record['label']}: {1e3 * record['final_translation_error']:.3f} mm, "
        f"{record['final_rotation_error']:.4f} deg, {record['iterations']} it., "
        f"{status}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def episode_animation(record: dict[str, Any], path: Path, every: int = 2, scale: int = 2) -> Path:
    """Animated GIF of an episode: current | desired | (I - I*)/2 + 128, with the error curve."""
    from PIL import Image

    env = make_env(record["env"], 1, **record.get("env_kwargs", {}))
    traj = record["trajectory"]
    desired = env.unwrapped.render_view(
        make_pose(traj["desired_camera"][:3], traj["desired_camera"][3:])
    )
    errors = np.log10(np.maximum(np.array(traj["feature_error_norm"] or [1.0]), 1e-12))
    frames = []
    for k in range(0, len(traj["camera"]), every):
        p = traj["camera"][k]
        current = env.unwrapped.render_view(make_pose(p[:3], p[3:]))
        diff = np.clip((current.astype(np.int16) - desired) // 2 + 128, 0, 255).astype(np.uint8)
        strip = np.concatenate([current, desired, diff], axis=1)
        strip = cv2.cvtColor(strip, cv2.COLOR_GRAY2RGB) if strip.shape[-1] == 1 else strip
        strip = cv2.resize(strip, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        frames.append(Image.fromarray(_with_curve(strip, errors, k)))
    env.close()
    duration = max(20, int(1000 * traj["dt"] * every))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=duration, loop=0)
    return path


def _with_curve(strip: np.ndarray, errors: np.ndarray, step: int) -> np.ndarray:
    h, w = 60, strip.shape[1]
    plot = np.full((h, w, 3), 255, np.uint8)
    if len(errors) > 1 and np.ptp(errors) > 0:
        x = np.linspace(0, w - 1, len(errors))
        y = (h - 5) - (errors - errors.min()) / np.ptp(errors) * (h - 10)
        points = np.stack([x, y], -1).astype(np.int32)
        cv2.polylines(plot, [points], False, (40, 40, 200), 1)
        k = min(max(step - 1, 0), len(errors) - 1)
        cv2.circle(plot, tuple(int(c) for c in points[k]), 3, (200, 40, 40), -1)
    cv2.putText(plot, f"step {step}", (4, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1)
    return np.concatenate([strip, plot], axis=0)
