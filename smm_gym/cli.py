"""The ``smm-gym`` command: list envs, controllers and scenarios, run controllers, build the
leaderboard and the results page, train and tune."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from smm_gym import __version__
from smm_gym.baselines.common import ALGORITHMS
from smm_gym.controllers.registry import CONTROLLERS, FAMILIES, PRESETS
from smm_gym.controllers.settings import TUNED
from smm_gym.envs.registration import DESCRIPTIONS, PLUGIN_ENV_IDS
from smm_gym.evaluation.figures import episode_animation
from smm_gym.evaluation.harness import check_env_id, full_env_id
from smm_gym.evaluation.leaderboard import SUITES, build, run_suite, suite_tasks
from smm_gym.evaluation.paper_claims import markdown as claims_markdown
from smm_gym.evaluation.report import load_records, tuning_studies, write_report
from smm_gym.evaluation.reproduce import DEFAULT_CONTROLLERS, TABLES, markdown, reproduce
from smm_gym.evaluation.results import atomic_text, read_records
from smm_gym.evaluation.runner import evaluate, stored_records
from smm_gym.evaluation.scenarios import SCENARIOS
from smm_gym.evaluation.tuning import (
    DEFAULT_EPISODES,
    DEFAULT_TRIALS,
    SELECTION_EPISODES,
    ship,
    tune,
    tuned_configuration,
)


def _key_values(pairs: Sequence[str], flag: str) -> dict[str, Any]:
    """``["a=1", "b=[2, 3]", "c=camera"]`` -> ``{"a": 1, "b": [2, 3], "c": "camera"}``."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"{flag} takes KEY=VALUE, got {pair!r}")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        out[key] = tuple(value) if isinstance(value, list) else value
    return out


def _cmd_list(args: argparse.Namespace) -> int:
    if args.presets:
        for base, presets in PRESETS.items():
            print(f"presets of {base} ({base}@PRESET; {base}@tuned and {base}@published too):")
            width = max(map(len, presets)) + len(base) + 1
            for preset, (_, text) in presets.items():
                print(f"  {base + '@' + preset:<{width}}  {text}")
        return 0
    width = max(map(len, DESCRIPTIONS))
    print("environments:")
    for env_id, text in DESCRIPTIONS.items():
        print(f"  {env_id:<{width}}  {text}")
    for env_id, origin in PLUGIN_ENV_IDS.items():
        print(f"  {env_id:<{width}}  plug-in env (from {origin})")
    width = max(map(len, CONTROLLERS))
    print("\ncontrollers (C@tuned and C@published: their tuned and published settings):")
    for family in dict.fromkeys(FAMILIES.values()):
        print(f"  {family}:")
        for name in (n for n, f in FAMILIES.items() if f == family):
            print(f"    {name:<{width}}  {CONTROLLERS[name][1]}")
    print("\n`smm-gym list --presets` shows the named readings (smm@PRESET) of the SMM study.")
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    for s in SCENARIOS.values():
        count = len(s.offsets) + len(s.absolute) or "N"
        print(
            f"{s.name:<14} v{s.version}  {count:>3} episodes  [{', '.join(s.families)}]  "
            f"{s.description}"
        )
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    env_id = check_env_id(args.env)
    if args.record is not None:
        Path(args.record).mkdir(parents=True, exist_ok=True)
    printer = _print_json if args.json else _print_result
    records = evaluate(
        args.controller,
        env_id,
        args.scenario,
        episodes=args.episodes,
        seed=args.seed,
        max_steps=args.max_steps,
        env_kwargs=_key_values(args.env_arg, "--env-arg"),
        controller_kwargs=_key_values(args.controller_arg, "--controller-arg"),
        output=args.output,
        workers=args.workers,
        progress=printer,
        ray_address=args.ray,
    )
    if args.record is not None:
        for r in records:
            name = f"{r['controller']}_{r['env'].split('/')[-1]}_{r['scenario']}_{r['episode']}"
            print(f"recorded {episode_animation(r, Path(args.record) / f'{name}.gif')}")
    return 0


def _print_json(record: dict[str, Any]) -> None:
    print(json.dumps({k: v for k, v in record.items() if k != "trajectory"}), flush=True)


def _print_result(r: dict[str, Any]) -> None:
    status = "success" if r["success"] else f"FAIL ({r['failure'] or r['stop_reason']})"
    print(
        f"[{r['env']} | {r['controller']} | {r['scenario']} #{r['episode']} {r['label']} "
        f"seed={r['seed']}]"
    )
    print(
        f"  initial: {1e3 * r['initial_translation_error']:9.2f} mm "
        f"{r['initial_rotation_error']:8.3f} deg   final: "
        f"{1e3 * r['final_translation_error']:8.4f} mm {r['final_rotation_error']:8.5f} deg"
    )
    print(
        f"  iterations: {r['iterations']} ({r['stop_reason']}), success step: "
        f"{r['steps_to_success']}, {r['ms_per_step']:.3f} ms/step "
        f"({r['policy_ms_per_step']:.3f} ms in the policy)  {status}",
        flush=True,
    )


def _cmd_leaderboard(args: argparse.Namespace) -> int:
    controllers = tuple(args.controllers.split(",")) if args.controllers else None
    if args.from_path is not None:
        records = read_records(args.from_path)
        if args.suite is not None:  # only this suite's episodes, of this version
            records, missing = stored_records(suite_tasks(args.suite, controllers), records)
            if not records:
                raise ValueError(
                    f"{args.from_path} holds no episode of the {args.suite!r} suite of smm-gym "
                    f"{__version__}: run `smm-gym leaderboard --suite {args.suite}` first"
                )
            if missing:
                print(f"{missing} episodes of the {args.suite!r} suite are not stored: left out")
    else:
        records = run_suite(
            args.suite or "quick", args.output, args.workers, controllers, ray_address=args.ray
        )
    directory = args.dir or (
        "results" if args.suite in (None, "quick") else f"results/{args.suite}"
    )
    written = build(records, directory, readme=args.readme)
    if not args.no_report:
        written["report"] = write_report(
            records,
            Path(directory, "report"),
            title=f"smm-gym: the {args.suite or 'quick'} suite",
            studies=tuning_studies(Path(directory)) or tuning_studies(Path("results")),
        )
    for kind, path in written.items():
        print(f"{kind:<13} {path}")
    return 0


def _cmd_claims(args: argparse.Namespace) -> int:
    out = Path(args.out)
    prefix = os.path.relpath(Path(args.results), out.parent).replace(os.sep, "/") + "/"
    with atomic_text(out) as handle:
        handle.write(claims_markdown(Path(args.results), prefix))
    print(f"claims        {out}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    directory = Path(args.results_dir)
    paths = [Path(p) for p in args.records] if args.records else sorted(directory.glob("*.jsonl"))
    records, problems = load_records(paths)
    if args.suite is not None:
        records, missing = stored_records(suite_tasks(args.suite), records)
        if missing:
            problems.append(f"{missing} episodes of the {args.suite!r} suite are not stored")
    for problem in problems:
        print(f"smm-gym report: {problem}", file=sys.stderr)
    if not paths:
        print(f"smm-gym report: no record store (*.jsonl) in {directory}", file=sys.stderr)
    page = write_report(
        records,
        Path(args.out) if args.out else directory / "report",
        title=f"smm-gym results: {directory}",
        studies=tuning_studies(directory),
        problems=problems,
        episodes=not args.no_episodes,
    )
    print(f"report        {page} ({len(records)} episodes)")
    return 0


def _cmd_demos(args: argparse.Namespace) -> int:
    from smm_gym.baselines.demos import record_demos

    dataset = record_demos(
        args.controller,
        args.env,
        args.split,
        args.episodes,
        name=args.name,
        directory=args.dir,
        seed=args.seed,
        progress_bar=not args.no_progress,
    )
    print(
        f"wrote the Minari dataset {dataset.spec.dataset_id!r} ({dataset.total_episodes} "
        f"episodes, {dataset.total_steps} steps); clone it with: smm-gym train --algo bc "
        f"--env {args.env} --dataset {dataset.spec.dataset_id}"
    )
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    try:
        from smm_gym.baselines.train import train
    except ImportError as exc:
        raise ValueError(f"training needs the rl extra (pip install 'smm-gym[rl]'): {exc}") from exc
    out = args.out or f"runs/{args.algo}_{full_env_id(args.env).split('/')[-1]}_{args.seed}"
    path = train(
        args.algo,
        args.env,
        args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        out_dir=out,
        progress_bar=not args.no_progress,
        subprocess=args.subproc,
        **{
            k: v
            for k, v in (
                ("teacher", args.teacher),
                ("base", args.base),
                ("from_student", args.from_student),
                ("init_student", args.init_student),
                ("dataset", args.dataset),
                (
                    "recipe_overrides" if args.algo == "posereg" else "overrides",
                    _key_values(args.recipe_arg, "--recipe-arg"),
                ),
            )
            if v
        },
    )
    print(
        f"saved {path}; evaluate it with: smm-gym run --env {args.env} "
        f"--controller sb3:{path} --scenario paper-table1"
    )
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    results = reproduce(
        args.table, tuple(args.controllers.split(",")), args.max_steps, args.workers
    )
    print(markdown(args.table, results))
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    with tqdm(total=args.budget, unit="trial", desc=f"tune {args.controller}") as bar:

        def progress(done: int, budget: int, best: float) -> None:
            bar.n = done
            bar.set_postfix(best=f"{best:.4f}")
            bar.refresh()

        fixed = _key_values(args.fix, "--fix")
        study = tune(
            args.controller,
            args.budget,
            episodes=args.episodes,
            directory=args.dir,
            seed=args.seed,
            fixed=fixed,
            selection_episodes=args.selection_episodes,
            workers=args.workers,
            ray_address=args.ray,
            progress=progress,
        )
    record = tuned_configuration(study, args.controller, args.episodes, args.seed, fixed)
    scores = record["selection"]["scores"] or {}
    _, precise, median = scores.get(
        record["trial"], (None, record["tune_precise"], record["tune_median_iterations"])
    )
    episodes = record["selection"]["episodes"] or args.episodes
    print(
        f"selected {record['trial']} of {len(study.trials)} trials: precise {precise:.1%}, "
        f"median {median:.0f} iterations over {episodes} tune episodes: "
        f"{json.dumps(record['params'])}"
    )
    if args.ship is not None:
        print(f"tuned configuration: {ship(record, args.ship)}")
    return 0


def _add_execution(parser: argparse.ArgumentParser, output: str | None, workers: int) -> None:
    """Where records go and where episodes run."""
    parser.add_argument(
        "--output",
        default=output,
        help="append one JSON line per episode here (resumed if present)",
    )
    parser.add_argument("--workers", type=int, default=workers, help="parallel episode processes")
    parser.add_argument(
        "--ray",
        nargs="?",
        const="local",
        metavar="ADDRESS",
        help="run episodes on Ray (a local instance without ADDRESS)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smm-gym", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    listing = sub.add_parser("list", help="registered env ids and controllers")
    listing.add_argument("--presets", action="store_true", help="the methods' named presets")
    listing.set_defaults(func=_cmd_list)
    sub.add_parser("scenarios", help="named scenario sets").set_defaults(func=_cmd_scenarios)
    run = sub.add_parser("run", help="run a controller on an env over a scenario")
    run.add_argument("--env", required=True, help="env id, e.g. FreeCamera6DoF-v0")
    run.add_argument(
        "--controller",
        required=True,
        help=f"a method ({', '.join(CONTROLLERS)}), at a setting (C@tuned, C@published) or "
        "preset (C@PRESET: `smm-gym list --presets`); sb3:PATH (a saved model) or "
        "module:factory",
    )
    run.add_argument(
        "--scenario",
        default="random",
        help="a named set (`smm-gym scenarios`) or a .toml / .json file of starts",
    )
    run.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="number of episodes (default: the scenario's list, 10 for random)",
    )
    run.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    run.add_argument("--max-steps", type=int, default=600, help="step limit per episode")
    run.add_argument("--json", action="store_true", help="one JSON object per episode")
    run.add_argument(
        "--env-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="env constructor argument (JSON value), repeatable",
    )
    run.add_argument(
        "--controller-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="controller parameter (JSON value), repeatable",
    )
    _add_execution(run, output=None, workers=1)
    run.add_argument("--record", metavar="DIR", help="write an animated GIF per episode")
    run.set_defaults(func=_cmd_run)
    board = sub.add_parser("leaderboard", help="run a suite and write the comparison table")
    board.add_argument(
        "--suite",
        choices=sorted(SUITES),
        help="the suite to run (default quick); with --from, rebuild only its episodes",
    )
    _add_execution(board, output="results/results.jsonl", workers=2)
    board.add_argument(
        "--from",
        dest="from_path",
        metavar="JSONL",
        help="rebuild from stored records without running anything",
    )
    board.add_argument(
        "--dir", help="where the table and figures go (default results/, results/SUITE)"
    )
    board.add_argument("--controllers", help="comma-separated, instead of the suite's")
    board.add_argument(
        "--readme", metavar="PATH", help="also replace the leaderboard section of this README"
    )
    board.add_argument("--no-report", action="store_true", help="skip the results page")
    board.set_defaults(func=_cmd_leaderboard)
    report = sub.add_parser("report", help="write the results page (static HTML) from records")
    report.add_argument(
        "results_dir", nargs="?", default="results", help="its *.jsonl stores and tuning/*.db"
    )
    report.add_argument("--records", nargs="+", metavar="JSONL", help="these stores instead")
    report.add_argument("--suite", choices=sorted(SUITES), help="only this suite's episodes")
    report.add_argument("--out", help="the page's directory (default RESULTS_DIR/report)")
    report.add_argument(
        "--no-episodes", action="store_true", help="no episode GIFs and error curves"
    )
    report.set_defaults(func=_cmd_report)
    claims = sub.add_parser("claims", help="the seed paper's claims judged on the boards")
    claims.add_argument("--results", default="results", help="the boards' directory")
    claims.add_argument("--out", default="docs/paper-claims.md")
    claims.set_defaults(func=_cmd_claims)
    tr = sub.add_parser("train", help="train a learned baseline (rl extra)")
    tr.add_argument(
        "--algo",
        required=True,
        choices=ALGORITHMS,
        help="RL from images (ppo, sac), a student taught by a controller (dagger), a "
        "controller plus a learned residual (residual), a pose-regression CNN with PBVS "
        "(posereg), behaviour cloning from a Minari dataset (bc)",
    )
    tr.add_argument("--env", required=True)
    tr.add_argument(
        "--timesteps", type=int, default=None, help="default: the recipe's (the shipped model's)"
    )
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--n-envs", type=int, default=None, help="parallel envs")
    tr.add_argument("--subproc", action="store_true", help="step them in SubprocVecEnv workers")
    tr.add_argument("--teacher", help="dagger: the teaching controller (default: the recipe's)")
    tr.add_argument("--base", help="residual: the base controller (default: the recipe's)")
    tr.add_argument(
        "--from-student",
        metavar="RUN",
        help="dagger: fine-tune the student saved in RUN (its model.zip and model.json) "
        "instead of running the DAgger rounds again",
    )
    tr.add_argument(
        "--init-student",
        metavar="RUN",
        help="dagger: start the rounds from the student saved in RUN (a bc or dagger run)",
    )
    tr.add_argument(
        "--recipe-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="replace a key of the recipe (baselines/hyperparams/ALGO.toml; VALUE as JSON), "
        "recorded in the model's metadata; repeatable",
    )
    tr.add_argument("--dataset", help="bc: the Minari dataset (smm-gym demos) to clone")
    tr.add_argument("--out", help="run directory (default runs/ALGO_ENV_SEED)")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.set_defaults(func=_cmd_train)
    demos = sub.add_parser(
        "demos", help="record a controller's episodes as a Minari dataset (offline extra)"
    )
    demos.add_argument("--controller", required=True)
    demos.add_argument("--env", required=True)
    demos.add_argument("--split", default="tune", help="tune (default) or test")
    demos.add_argument("--episodes", type=int, default=10)
    demos.add_argument("--name", help="dataset id (default smm_gym/ENV/CONTROLLER-SPLIT-v0)")
    demos.add_argument("--dir", help="Minari's datasets root (default MINARI_DATASETS_PATH)")
    demos.add_argument("--seed", type=int, default=0, help="of the scenes' draw")
    demos.add_argument("--no-progress", action="store_true", help="no progress bar")
    demos.set_defaults(func=_cmd_demos)
    tune = sub.add_parser(
        "tune", help="tune a controller on the tune split (Optuna TPE, resumable)"
    )
    tune.add_argument("--controller", required=True)
    tune.add_argument(
        "--budget", type=int, default=DEFAULT_TRIALS, help=f"trials (default {DEFAULT_TRIALS})"
    )
    tune.add_argument(
        "--episodes",
        type=int,
        default=DEFAULT_EPISODES,
        help=f"tune-split episodes per trial (default {DEFAULT_EPISODES})",
    )
    tune.add_argument(
        "--selection-episodes",
        type=int,
        default=SELECTION_EPISODES,
        help="more tune episodes for each finalist of the selection stage "
        f"(default {SELECTION_EPISODES}; 0: the best trial as it is)",
    )
    tune.add_argument("--seed", type=int, default=0, help="the sampler's seed")
    tune.add_argument(
        "--fix",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="hold a parameter out of the search (VALUE as JSON), repeatable",
    )
    tune.add_argument("--dir", default="results/tuning", help="the study files' directory")
    tune.add_argument("--workers", type=int, default=2, help="parallel episode processes")
    tune.add_argument(
        "--ray", nargs="?", const="local", metavar="ADDRESS", help="run episodes on Ray"
    )
    tune.add_argument(
        "--ship",
        nargs="?",
        const=str(TUNED),
        metavar="DIR",
        help="write the selected configuration as C@tuned's file (default: the package's "
        "controllers/tuned/)",
    )
    tune.set_defaults(func=_cmd_tune)
    rep = sub.add_parser("reproduce", help="the seed paper's table beside this suite's runs")
    rep.add_argument("table", choices=sorted(TABLES))
    rep.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS))
    rep.add_argument("--max-steps", type=int, default=800)
    rep.add_argument("--workers", type=int, default=1)
    rep.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # plug-ins by import path resolve from the working directory, as with ``python -m``
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"smm-gym: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
