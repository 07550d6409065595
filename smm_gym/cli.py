"""The ``smm-gym`` command: list envs and scenarios, run a controller on an env."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from smm_gym.controllers.registry import CONTROLLERS, make_controller
from smm_gym.envs.registration import DESCRIPTIONS
from smm_gym.harness import full_env_id, make_env, run_episode
from smm_gym.scenarios import SCENARIOS, get_scenario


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
    width = max(map(len, DESCRIPTIONS))
    for env_id, text in DESCRIPTIONS.items():
        print(f"{env_id:<{width}}  {text}")
    print("\ncontrollers:")
    for name, (_, text) in CONTROLLERS.items():
        print(f"  {name:<12} {text}")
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
    env_id = full_env_id(args.env)
    if env_id not in DESCRIPTIONS:
        raise ValueError(f"unknown env {args.env!r}: `smm-gym list` shows the registered ids")
    scenario = get_scenario(args.scenario)
    scenario.check_env(env_id)
    env_kwargs = {**scenario.env_kwargs, **_key_values(args.env_arg, "--env-arg")}
    controller_kwargs = _key_values(args.controller_arg, "--controller-arg")
    env = make_env(env_id, args.max_steps, **env_kwargs)
    try:
        for index, spec in enumerate(scenario.episodes(args.seed, args.episodes)):
            policy = make_controller(args.controller, **controller_kwargs)
            result = run_episode(env, policy, spec, scenario=scenario.name, episode=index)
            if args.json:
                print(json.dumps(result.to_dict()), flush=True)
            else:
                _print_result(result)
    finally:
        env.close()
    return 0


def _print_result(r) -> None:
    status = "success" if r.success else f"FAIL ({r.failure or r.stop_reason})"
    print(f"[{r.env} | {r.controller} | {r.scenario} #{r.episode} {r.label} seed={r.seed}]")
    print(
        f"  initial: {1e3 * r.initial_translation_error:9.2f} mm {r.initial_rotation_error:8.3f}"
        f" deg   final: {1e3 * r.final_translation_error:8.4f} mm "
        f"{r.final_rotation_error:8.5f} deg"
    )
    print(
        f"  iterations: {r.iterations} ({r.stop_reason}), success step: {r.steps_to_success}, "
        f"{r.ms_per_step:.3f} ms/step ({r.policy_ms_per_step:.3f} ms in the policy)  {status}",
        flush=True,
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smm-gym", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="registered env ids and controllers").set_defaults(func=_cmd_list)
    sub.add_parser("scenarios", help="named scenario sets").set_defaults(func=_cmd_scenarios)
    run = sub.add_parser("run", help="run a controller on an env over a scenario")
    run.add_argument("--env", required=True, help="env id, e.g. FreeCamera6DoF-v0")
    run.add_argument("--controller", required=True, choices=sorted(CONTROLLERS))
    run.add_argument("--scenario", default="random", choices=sorted(SCENARIOS))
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
    run.set_defaults(func=_cmd_run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"smm-gym: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
