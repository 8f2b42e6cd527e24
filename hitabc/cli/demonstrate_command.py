"""`hitabc demonstrate`: a scripted trainer's session recorded as a demonstration CSV
(docs/demonstrations.md), its seeds checked against the seed protocol (docs/results.md)."""

from __future__ import annotations

from typing import Any

import click

from hitabc.cli.app import INPUT, OUTPUT, cli, command, json_option, library_from, primitives_option
from hitabc.cli.reports import demo_report
from hitabc.cli.terminal import run_with_progress
from hitabc.cli.types import REPEATS, SEED, SOME_REPEATS, STEPS
from hitabc.cli.types import agent_counts as _counts
from hitabc.core.fileio import check_writable


@cli.command()
@click.argument("trainer", type=INPUT)
@click.option("--behavior", "-b", required=True, help="The behavior to demonstrate.")
@click.option(
    "--entry",
    "-e",
    default=None,
    help="The entry behavior whose runs the demonstration watches (e.g. Column); or --scenario.",
)
@click.option(
    "--scenario",
    "scenario",
    default=None,
    metavar="NAME",
    help="Demonstrate in a scenario of the trainer: its entry, world and placement "
    "(--agents overrides its counts).",
)
@click.option(
    "--agents",
    default=None,
    metavar="GROUP=N,...",
    callback=lambda c, p, v: None if v is None else _counts(c, p, v),
    help="Agents per group (default Mid=3; with --scenario: its counts).",
)
@click.option("--episodes", default=4, show_default=True, type=REPEATS, help="Episodes per round.")
@click.option(
    "--rounds",
    default=8,
    show_default=True,
    type=REPEATS,
    help="Most rounds of demonstrate-then-correct.",
)
@click.option(
    "--training-episodes",
    type=SOME_REPEATS,
    default=None,
    help="Episodes of the first round, training mode (default: --episodes; 0: "
    "only the --cover episodes).",
)
@click.option(
    "--steps", default=3000, show_default=True, type=STEPS, help="Most ticks per episode."
)
@click.option("--seed", default=0, type=SEED, show_default=True)
@click.option(
    "--corrections",
    default=2,
    show_default=True,
    type=REPEATS,
    help="Most corrections per state in one episode of testing mode.",
)
@click.option(
    "--before/--no-before",
    "before",
    default=False,
    show_default=True,
    help="With each switch of training mode, also record the tick before it as a "
    "continuation sample.",
)
@click.option(
    "--cover",
    "cover",
    default=0,
    show_default=True,
    type=SOME_REPEATS,
    metavar="N",
    help="After the training episodes, up to N more in training mode "
    "that record only switches of rules not shown yet.",
)
@click.option(
    "--grace",
    default=0,
    show_default=True,
    type=SOME_REPEATS,
    metavar="TICKS",
    help="Testing mode: let pass a disagreement the learner makes good within TICKS ticks.",
)
@click.option(
    "--skip-known",
    is_flag=True,
    help="Training mode: record a sample only where the transitions learned from "
    "the samples so far would not already do the same.",
)
@click.option(
    "--stay",
    default=0,
    show_default=True,
    type=SOME_REPEATS,
    metavar="TICKS",
    help="Go on TICKS ticks after the entry is done, so that the trainer shows Done as a "
    "state to stay in.",
)
@click.option(
    "-o",
    "--output",
    required=True,
    type=OUTPUT,
    help="The demonstration CSV to write ('-': stdout).",
)
@json_option
@primitives_option
@command
def demonstrate(
    trainer: str,
    behavior: str,
    entry: str | None,
    scenario: str | None,
    agents: dict[str, int] | None,
    episodes: int,
    training_episodes: int | None,
    rounds: int,
    steps: int,
    seed: int,
    corrections: int,
    before: bool,
    cover: int,
    grace: int,
    skip_known: bool,
    stay: int,
    output: str,
    as_json: bool,
    primitives: tuple[str, ...],
) -> None:
    """Record demonstrations of BEHAVIOR by the scripted TRAINER spec (its rules)."""
    if training_episodes == 0 and cover == 0:
        raise click.BadParameter(
            "0 training episodes records nothing without --cover N",
            param_hint="'--training-episodes'",
        )

    from hitabc.api.demonstrating import demo_setup
    from hitabc.cli.run_commands import _scenario_entry

    check_writable(output)  # before the recording, not after it
    lib = library_from(trainer, primitives)
    entry = _scenario_entry(lib, scenario, entry, "--entry")
    setup = demo_setup(
        lib,
        behavior,
        entry,
        agents if agents is not None else ({} if scenario else {"Mid": 3}),
        scenario,
        episodes=episodes,
        training_episodes=training_episodes,
        rounds=rounds,
        steps=steps,
        seed=seed,
        corrections_per_episode=corrections,
        before_samples=before,
        cover_episodes=cover,
        grace=grace,
        skip_known=skip_known,
        stay=stay,
    )
    _check_demonstration_seeds(setup.plan.seed_span())
    _record(setup.demonstrator(), output, rounds, as_json)


def _record(demo: Any, output: str, rounds: int, as_json: bool) -> None:
    """Run the session (a bar of rounds on a terminal only), write its CSV and report it,
    with the rules never shown."""
    behavior = demo.plan.behavior
    run_with_progress(demo, rounds)
    n = demo.write_csv(output)
    demo_report(behavior, n, demo.rounds_run, output, demo.uncovered(), as_json)


def _check_demonstration_seeds(span: range) -> None:
    """The seed protocol (docs/results.md): demonstrations never use evaluation seeds."""
    from hitabc.core import seeds

    last = span[-1]
    if seeds.seed_range(last) == "evaluation" or seeds.seed_range(span[0]) == "evaluation":
        raise click.BadParameter(
            f"this session would place episodes from seeds {span[0]}-{last}, which reach the "
            f"evaluation seeds ({seeds.describe()}); pick a smaller --seed",
            param_hint="'--seed'",
        )
    if seeds.seed_range(last) != "demonstration":
        click.echo(
            f"warning: this session places episodes from seeds {span[0]}-{last}, outside the "
            f"demonstration seeds ({seeds.describe()})",
            err=True,
        )
