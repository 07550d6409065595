"""Is SMM precise wherever the photometric servo is? Start by start, texture by texture.

Usage: python benchmarks/smm_precision.py [--controller smm] [--controller-kwargs JSON]
       [--textures NAME ...] [--photos NAME_OR_FILE ...] [--no-visp] [--workers N] [--out DIR]

Both controllers run from every start of ``paper-table1`` (5) and ``shells`` (48) on
Planar3DoF-v0 and FreeCamera6DoF-v0 and of ``paper-table2`` (10) on FreeCamera6DoF-v0, on the
default texture (``camera``), four other textures of the suite (astronaut, coffee, brick, moon)
and two photographs passed as user image files (scikit-image's ``immunohistochemistry`` and
``retina``, written to ``DIR/photos``), plus the ``visp`` scene; 800 iterations at most. For
each cell the table gives the starts on which ``photometric`` is precise (1 mm, 0.1 deg), how
many of those the controller is precise on, and the ones it misses. Episodes are stored in
``DIR/records.jsonl`` (a rerun resumes).

``--textures`` and ``--photos`` replace the two sets, for a check on scenes nobody tuned on: a
texture is a name of the suite's set, a photo either the name of an image bundled with
scikit-image or the path of an image file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import _common
import cv2
import numpy as np
import skimage.data

from smm_gym.evaluation.runner import evaluate
from smm_gym.textures import TEXTURE_NAMES

TEXTURES = ("camera", "astronaut", "coffee", "brick", "moon")
PHOTOS = ("immunohistochemistry", "retina")
#: (env, scenario) pairs run on every texture
CELLS = (
    ("Planar3DoF-v0", "paper-table1"),
    ("Planar3DoF-v0", "shells"),
    ("FreeCamera6DoF-v0", "paper-table1"),
    ("FreeCamera6DoF-v0", "paper-table2"),
    ("FreeCamera6DoF-v0", "shells"),
)
REFERENCE = "photometric"


def texture_name(text: str) -> str:
    """A texture of the suite's set, or an argparse error listing them."""
    if text not in TEXTURE_NAMES:
        raise argparse.ArgumentTypeError(
            f"unknown texture {text!r}; expected one of {TEXTURE_NAMES}"
        )
    return text


def photo_spec(text: str) -> str:
    """An image file that exists, or the name of a scikit-image photograph that loads offline."""
    if Path(text).is_file():
        return text
    if text not in skimage.data.__all__ or text == "download_all":
        raise argparse.ArgumentTypeError(
            f"photo {text!r} is neither an image file nor an image of skimage.data"
        )
    return text


def photo_files(specs: list[str], folder: Path) -> list[str]:
    """Image file paths: files as given, scikit-image photographs written once (atomically)."""
    paths = []
    for spec in specs:
        if Path(spec).is_file():
            paths.append(spec)
            continue
        path = folder / f"{spec}.png"
        if not path.exists():
            try:
                image = np.asarray(getattr(skimage.data, spec)())
            except Exception as exc:  # images fetched through pooch fail offline
                raise SystemExit(f"skimage.data.{spec} does not load here: {exc!r}") from exc
            if image.dtype != np.uint8 or image.ndim not in (2, 3):
                raise SystemExit(f"skimage.data.{spec} is not an 8-bit image ({image.dtype})")
            if image.ndim == 3:
                image = cv2.cvtColor(image[..., :3], cv2.COLOR_RGB2BGR)
            folder.mkdir(parents=True, exist_ok=True)
            partial = path.with_suffix(".tmp.png")
            cv2.imwrite(str(partial), image)
            partial.replace(path)
        paths.append(str(path))
    return paths


def cells(
    textures: list[str], photos: list[str], visp: bool = True
) -> list[tuple[str, str, str | None]]:
    """(env, scenario, texture) triples; ``None`` keeps the scenario's own scene (visp)."""
    textured = [(e, s, t) for t in (*textures, *photos) for e, s in CELLS]
    return [("FreeCamera6DoF-v0", "visp", None), *textured] if visp else textured


def json_object(text: str) -> dict:
    """A JSON object (the controller's keyword arguments), or an argparse error naming it."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON ({exc}): {text!r}") from exc
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object {{...}}, got {text!r}")
    return value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--controller", default="smm")
    parser.add_argument(
        "--controller-kwargs",
        type=json_object,
        default={},
        help='keyword arguments of the controller, as JSON: \'{"interaction": "current"}\'',
    )
    parser.add_argument("--textures", nargs="+", type=texture_name, default=list(TEXTURES))
    parser.add_argument("--photos", nargs="*", type=photo_spec, default=list(PHOTOS))
    parser.add_argument("--no-visp", action="store_true", help="leave out the visp scene")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("results/smm_precision"))
    args = parser.parse_args()
    photos = photo_files(args.photos, args.out / "photos")
    rows, total_ref, total_hit = [], 0, 0
    for env, scenario, texture in cells(args.textures, photos, visp=not args.no_visp):
        precise = {}
        for controller in (REFERENCE, args.controller):
            records = evaluate(
                controller,
                env,
                scenario,
                env_kwargs={} if texture is None else {"texture": texture},
                controller_kwargs=args.controller_kwargs if controller != REFERENCE else {},
                output=args.out / "records.jsonl",
                workers=args.workers,
                trajectories=False,
            )
            precise[controller] = {r["episode"] for r in records if r["success"]}
            starts = len(records)
        reference = precise[REFERENCE]
        missed = sorted(reference - precise[args.controller])
        label = "visp scene" if texture is None else Path(texture).stem
        rows.append(
            {
                "env": env.removesuffix("-v0"),
                "scenario": scenario,
                "texture": label,
                "starts": starts,
                REFERENCE: len(reference),
                args.controller: len(precise[args.controller]),
                "both": len(reference) - len(missed),
                "missed": missed,
            }
        )
        total_ref += len(reference)
        total_hit += len(reference) - len(missed)
    name = args.controller
    title = name + (f" {json.dumps(args.controller_kwargs)}" if args.controller_kwargs else "")
    print(
        f"{'texture':<21} {'env':<15} {'scenario':<13} {'starts':>6} {REFERENCE:>11} {name:>11} "
        f"{'where ' + REFERENCE + ' is':>18}  missed starts"
    )
    for r in rows:
        print(
            f"{r['texture']:<21} {r['env']:<15} {r['scenario']:<13} {r['starts']:>6} "
            f"{r[REFERENCE]:>11} {r[name]:>11} {r['both']:>14}/{r[REFERENCE]:<3}  "
            f"{r['missed'] or ''}"
        )
    print(f"\n{title} precise on {total_hit} of the {total_ref} starts where {REFERENCE} is.")
    print(
        json.dumps(
            {
                "benchmark": "smm_precision",
                "versions": _common.versions(),
                "controller": name,
                "controller_kwargs": args.controller_kwargs,
                "precise_where_reference": [total_hit, total_ref],
                "cells": rows,
            }
        )
    )


if __name__ == "__main__":
    main()
