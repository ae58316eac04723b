"""``mrcps learn`` and ``mrcps explain``."""

from __future__ import annotations

import argparse
import copy
from typing import TYPE_CHECKING, Any, TextIO

from mrcps.cli_support import (
    add_steps,
    count,
    discard_reporters,
    input_file,
    number,
    on_interrupt,
    output_path,
    positive,
    progress_bar,
    seed,
    stable_json,
    write_output,
)
from mrcps.errors import ConfigError
from mrcps.sim.cli import add_advice_options, apply_advice
from mrcps.sim.scenario import BUILTIN, load_scenario

if TYPE_CHECKING:
    from mrcps.learning.train import TrainResult

__all__ = ["add_parsers", "run_explain", "run_learn"]


def add_parsers(sub: Any) -> None:
    """Add ``learn`` and ``explain`` to an ``argparse`` subparsers object."""
    p = sub.add_parser("learn", help="train a scenario's robots (bucket brigade + GA) and write the learned set")
    p.add_argument("scenario", help=f"a built-in scenario ({', '.join(BUILTIN)}) or a scenario .toml file")
    p.add_argument("--episodes", type=positive, default=20, metavar="N", help="learning episodes (default 20)")
    p.add_argument("--episode-steps", type=positive, default=600, metavar="N", help="steps per episode (default 600)")
    p.add_argument("--seed", type=seed, default=0, metavar="S", help="seed, an integer >= 0 (default 0)")
    start = p.add_mutually_exclusive_group()
    start.add_argument(
        "--from", dest="start", type=input_file, metavar="FILE.prs", help="start from this robot-relative program"
    )
    start.add_argument("--random", type=positive, metavar="K", help="start from K random productions")
    p.add_argument("--capacity", type=positive, default=4, metavar="M", help="list capacity while learning (default 4)")
    p.add_argument(
        "--restarts",
        type=positive,
        default=4,
        metavar="R",
        help="independent learning runs; the best on the validation seeds is kept (default 4)",
    )
    p.add_argument(
        "--initial-strength",
        type=number,
        default=10.0,
        metavar="S",
        help="strength given to --from productions not marked source=expert (default 10)",
    )
    p.add_argument(
        "--life-tax",
        type=number,
        default=0.01,
        metavar="T",
        help="life tax while learning (default 0.01; SCS's is 0, see docs)",
    )
    p.add_argument("--out", type=output_path(".prs"), metavar="LEARNED.prs", help="write robot 1's learned set here")
    p.add_argument(
        "--curve",
        type=output_path(".png", ".svg", ".pdf"),
        metavar="OUT.png",
        help="draw the learning curve, PNG/SVG/PDF (render extra)",
    )
    p.add_argument("--csv", action="store_true", help="with --curve: the plotted numbers beside it (OUT.csv)")
    add_advice_options(p)
    p.add_argument("--json", action="store_true", help="one JSON line: the curve, the validation, the output")
    e = sub.add_parser("explain", help="rank productions by their contribution to payoff over a run")
    e.add_argument("scenario", help=f"a built-in scenario ({', '.join(BUILTIN)}) or a scenario .toml file")
    e.add_argument(
        "--program", type=input_file, metavar="FILE.prs", help="judge this program instead of the scenario's"
    )
    add_steps(e, 1000)
    e.add_argument("--seed", type=seed, default=0, metavar="S", help="seed, an integer >= 0 (default 0)")
    e.add_argument("--json", action="store_true", help="one JSON line per production")
    # (matches) and (agenda) of one step (issue 14 item 5; mrcps.sim.explain)
    e.add_argument("--production", metavar="LABEL", help="which condition of LABEL matched which message at --step T")
    e.add_argument("--step", type=count, metavar="T", help="the step --production asks about")
    e.add_argument(
        "--agenda", type=count, metavar="T", help="every satisfied production at step T and what capacity did"
    )
    e.add_argument(
        "--capacity", type=positive, metavar="M", help="with --production/--agenda: run with list capacity M"
    )


def run_learn(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps learn``."""
    from mrcps.learning.adaptive import rules_of
    from mrcps.learning.bidding import BidParams
    from mrcps.learning.train import learned_program, train
    from mrcps.mrc.program import load_program
    from mrcps.mrc.tags import SECONDARY_BITS

    if args.episodes < 1 or args.episode_steps < 1:
        raise ConfigError("--episodes and --episode-steps must be >= 1")
    if args.curve:
        from mrcps.sim.figures import check_figure_path

        check_figure_path(args.curve, "--curve")
    scenario, judges = apply_advice(load_scenario(args.scenario), args)
    start = None
    if args.start:
        rules = rules_of(load_program(args.start))
        for r in rules:
            if r.source != "expert":
                r.strength = args.initial_strength
        start = [copy.deepcopy(rules) for _ in scenario.system.robots]
    curve: list[float] = []  # the payoff of every episode so far: what Ctrl-C prints

    def so_far() -> None:
        done = {"scenario": scenario.name, "interrupted": True, "episodes_done": len(curve)}
        if args.json:
            out.write(stable_json({**done, "curve": [round(v, 6) for v in curve]}) + "\n")
        else:
            last = f"; last episode payoff {curve[-1]:.2f}" if curve else ""
            out.write(f"interrupted after {len(curve)} episodes{last}\n")

    def progress(e: int, v: float) -> None:
        curve.append(v)
        if bar is not None:
            bar.update(1)

    on_interrupt(so_far)
    with progress_bar(args.episodes * args.restarts, "episode") as bar:
        result = train(
            scenario,
            restarts=args.restarts,
            bids=BidParams(life_tax=args.life_tax),
            judges=judges,
            episodes=args.episodes,
            seed=args.seed,
            start=start,
            random_count=args.random,
            episode_steps=args.episode_steps,
            capacity=args.capacity,
            progress=progress,
        )
    discard_reporters()
    payload = max(3, len(result.rules[0][0].action) - SECONDARY_BITS) if result.rules and result.rules[0] else 3
    text, kept, merged = learned_program(result.rules[0], payload, capacity=result.capacity)
    if args.out:
        write_output(args.out, text, "--out")
    if args.curve:
        from mrcps.sim.figures import learning_curve

        learning_curve(result.curve, args.curve, restarts=args.restarts, validation=result.validation,
                       scenario=scenario.name, csv=args.csv)  # fmt: skip
    if args.json:
        out.write(
            stable_json(
                {
                    "scenario": scenario.name,
                    "episodes": args.episodes,
                    "restarts": args.restarts,
                    "seed": args.seed,
                    "curve": [round(v, 6) for v in result.curve],
                    "validation": [[e, round(v, 6)] for e, v in result.validation],
                    "best": {
                        "restart": result.restart,
                        "episode": result.best_episode,
                        "validation": None if result.best_validation is None else round(result.best_validation, 6),
                    },
                    "improved": result.improved,
                    "productions": len(kept),
                    "duplicates_merged": merged,
                    "out": args.out,
                }
            )
            + "\n"
        )
    else:
        out.write(_summary(result, len(kept), merged, args) + "\n")
        if not args.out:
            out.write(text)
    return 0


def _summary(result: TrainResult, productions: int, merged: int, args: argparse.Namespace) -> str:
    """The last line of ``mrcps learn``: what was learned, or that nothing beat the starting set."""
    wrote = "wrote" if args.out else "printed"
    dups = f"{merged} duplicate{'s' if merged != 1 else ''} merged" if merged else ""
    best = result.best_validation
    if not result.improved and best is not None:
        kept = f"with {dups}" if dups else "unchanged"
        return (
            f"no candidate beat the starting set (validation payoff {best:.2f} at episode 0); "
            f"{wrote} it {kept} ({productions} productions)"
        )
    where = f" at episode {result.best_episode}" + (f" of restart {result.restart}" if args.restarts > 1 else "")
    return (
        f"learned {productions} productions over {args.episodes} episodes"
        + (f"; best validation payoff {best:.2f}{where}" if best is not None else "")
        + f"; last episode payoff {result.curve[-1]:.2f}"
        + (f"; {dups}" if dups else "")
    )


def run_explain(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``mrcps explain``: credit assignment on, GA off, one run; rank by payoff received."""
    if args.production or args.step is not None or args.agenda is not None or args.capacity is not None:
        return _explain_step(args, out)
    from mrcps.learning.adaptive import AdaptiveSimulation
    from mrcps.learning.ga import GAParams
    from mrcps.mrc.program import load_program

    scenario = load_scenario(args.scenario)
    if args.program:
        scenario = scenario.with_program(load_program(args.program))
    run = AdaptiveSimulation(scenario, seed=args.seed, ga=GAParams(period=0))
    for _ in run.run(args.steps):
        pass
    rows: list[dict[str, Any]] = []
    for j, rules in enumerate(run.rules, 1):
        for r in rules:
            rows.append(
                {
                    "robot": j,
                    "label": r.label,
                    "production": f"{', '.join(r.conditions)} / {r.action}",
                    "payoff": round(r.payoff, 6),
                    "wins": r.wins,
                    "strength": round(r.strength, 6),
                }
            )
    rows.sort(key=lambda x: (-x["payoff"], -x["wins"], x["robot"], x["label"]))
    if args.json:
        for row in rows:
            out.write(stable_json(row) + "\n")
        return 0
    out.write(f"{'robot':>5} {'label':<28} {'payoff':>10} {'wins':>6} {'strength':>10}  production\n")
    for row in rows:
        out.write(
            f"{row['robot']:>5} {row['label'][:28]:<28} {row['payoff']:>10.2f} {row['wins']:>6} "
            f"{row['strength']:>10.2f}  {row['production']}\n"
        )
    return 0


def _explain_step(args: argparse.Namespace, out: TextIO) -> int:
    """``--production LABEL --step T`` (CLIPS's ``(matches)``) or ``--agenda T``."""
    import json  # (kept local: this block merges apart from the rest of the module)

    from mrcps.analysis.explain import format_agenda, format_matches
    from mrcps.mrc.program import load_program
    from mrcps.sim.explain import explain_agenda, explain_production

    if (args.production is None) != (args.step is None) or (args.production is None) == (args.agenda is None):
        raise ConfigError("explain: give --production LABEL --step T, or --agenda T")
    if args.capacity is not None and args.capacity < 1:
        raise ConfigError(f"--capacity must be >= 1, got {args.capacity}")
    scenario = load_scenario(args.scenario)
    if args.program:
        scenario = scenario.with_program(load_program(args.program))
    over = {} if args.capacity is None else {"capacity": args.capacity}
    if args.production is not None:
        m, fired = explain_production(scenario, args.production, args.step, seed=args.seed, **over)
        out.write(json.dumps({**m.to_json(), "fired": fired}) + "\n" if args.json else format_matches(m))
        return 0
    a = explain_agenda(scenario, args.agenda, seed=args.seed, **over)
    out.write(json.dumps(a.to_json()) + "\n" if args.json else format_agenda(a))
    return 0
