"""The ``uid`` command line."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from uidil.cli_config import explicit_options, flag, with_config_options
from uidil.cli_demos import friendly
from uidil.errors import UidError

app = typer.Typer(
    name="uid",
    help="Imitation learning from imperfect, unlabeled demonstrations (UID, AAAI 2023).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
console = Console()


def _flags_without_type() -> None:
    """typer 0.2x prints ``<bool>`` beside every on/off flag (``--resume <bool>``), which reads as if the
    flag took a value: show no type for flags."""
    import typer.core

    show = typer.core.TyperOption.display_type_rich
    if getattr(show, "_uidil", False):
        return

    def display_type_rich(self, ctx):  # type: ignore[no-untyped-def]
        return None if self.is_flag else show(self, ctx)

    display_type_rich._uidil = True  # type: ignore[attr-defined]
    typer.core.TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]  # a deliberate patch of typer's method


_flags_without_type()


def _version(value: bool) -> None:
    if value:
        from uidil import __version__

        typer.echo(f"uid (uidil) {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """Imitation learning from imperfect, unlabeled demonstrations (UID, AAAI 2023)."""


TRAIN_FLAGS = [
    flag("overwrite", "Replace a run already in --out."),
    flag(
        "resume",
        "Continue the run in --out from its last checkpoint (only --steps, --device and --torch-threads may change).",
    ),
    flag("quiet", "No progress output."),
]


@app.command(context_settings={"max_content_width": 120})
@friendly
@with_config_options(TRAIN_FLAGS)
def train(ctx: typer.Context, **params) -> None:
    """Train an imitation learner on a demonstration set; writes a run folder.

    Every option is a field of the run's configuration (config.json; a sweep spec uses the same
    names). Setting one that the chosen method does not read is an error.
    """
    from uidil.cli_config import config_from_command_line

    cfg = config_from_command_line(ctx, params, params["resume"])
    batch = -(-cfg.batch_size // cfg.num_envs) * cfg.num_envs  # whole rollouts of every environment
    from uidil.algorithms.methods import get_method

    if get_method(cfg.method).budget == "steps" and cfg.steps % batch:
        console.print(
            f"note: training goes in batches of {batch:,} steps, so --steps {cfg.steps:,} trains "
            f"{-(-cfg.steps // batch) * batch:,}",
            highlight=False,
        )
    from uidil.algorithms.run import train_run

    summary = train_run(cfg, overwrite=params["overwrite"], resume=params["resume"], progress=not params["quiet"])
    speed = f", {summary['steps_per_second']:,.0f} training steps/s" if summary.get("steps_per_second") else ""
    console.print(
        f"{summary['method']} on {summary['task']} seed {summary['seed']}: final return "
        f"{summary['final_return']:.1f} ({_measure(summary)}){speed} "
        f"-> {cfg.out}"
    )


@app.command("eval")
@friendly
def evaluate(
    run_dir: Annotated[Path, typer.Argument(help="Run folder written by 'uid train'.")],
    episodes: Annotated[int, typer.Option(help="Evaluation episodes.")] = 10,
    seed: Annotated[int, typer.Option(help="Seed of the evaluation episodes (and of --stochastic's actions).")] = 12345,
    stochastic: Annotated[
        bool,
        typer.Option(
            help="Sample the actions from the policy, as it acted while "
            "training, instead of taking its mean action (the paper's "
            "evaluation).",
            show_default=False,
        ),
    ] = False,
    checkpoint: Annotated[
        str, typer.Option(help="latest (the end of training) or best (the best evaluation during training).")
    ] = "latest",
    video: Annotated[
        Path | None,
        typer.Option(
            help="Render --video-episodes episodes into this .mp4 instead "
            "(offscreen MuJoCo: pip install 'uidil\\[video]', and EGL or OSMesa: "
            "see docs/formats.md)."
        ),
    ] = None,
    video_episodes: Annotated[int, typer.Option(help="Episodes in the video.")] = 1,
    video_steps: Annotated[
        int | None, typer.Option(help="Stop each video episode after this many steps (default: the task's limit).")
    ] = None,
    size: Annotated[str, typer.Option(help="Video frame size WIDTHxHEIGHT.")] = "480x480",
    overwrite: Annotated[bool, typer.Option(help="Replace an existing --video file.", show_default=False)] = False,
) -> None:
    """Re-evaluate the policy saved in a run folder, or render its episodes into a video."""
    from uidil.evaluate import evaluate_run

    if stochastic and video is not None:
        raise UidError("--stochastic applies to the returns, not to --video (which renders the mean action)")
    if video is not None:
        from uidil.video import record_video

        try:
            width, height = (int(x) for x in size.lower().split("x"))
        except ValueError:
            raise UidError(f"--size expects WIDTHxHEIGHT such as 480x480, got {size!r}") from None
        info = record_video(
            run_dir,
            video,
            episodes=video_episodes,
            seed=seed,
            width=width,
            height=height,
            max_episode_steps=video_steps,
            overwrite=overwrite,
            checkpoint=checkpoint,
        )
        rets = ", ".join(f"{r:.1f}" for r in info["returns"])
        console.print(
            f"{info['path']}: {info['frames']} frames at {info['fps']} fps ({info['backend']}), episode returns {rets}",
            highlight=False,
        )
        return
    returns = evaluate_run(run_dir, episodes, seed, checkpoint, stochastic=stochastic)
    mode = "sampled actions" if stochastic else "mean action"
    console.print(
        f"{run_dir} ({checkpoint}, {mode}): return {returns.mean():.1f} +- {returns.std():.1f} over {episodes} "
        f"episodes (min {returns.min():.1f}, max {returns.max():.1f})"
    )


@app.command("export")
@friendly
def export(
    source: Annotated[
        Path, typer.Argument(help="Run folder written by 'uid train', or a policy file written by Policy.save.")
    ],
    # a default of ... makes typer require the option (mypy: not a Path)
    out: Annotated[Path, typer.Option(help="File to write, e.g. policy.onnx.", show_default=False)] = ...,  # type: ignore[assignment]
    format: Annotated[
        str, typer.Option(help="onnx (onnxruntime; pip install 'uidil\\[export]') or torchscript (torch.jit.load).")
    ] = "onnx",
    checkpoint: Annotated[
        str, typer.Option(help="A run folder's latest (the end of training) or best (the best evaluation).")
    ] = "latest",
    overwrite: Annotated[bool, typer.Option(help="Replace an existing --out file.", show_default=False)] = False,
) -> None:
    """Write a trained policy to a file that runs without uidil: ONNX or TorchScript.

    The model takes obs float32 [B, obs_dim] and returns action float32 [B, act_dim], the deterministic action of
    Policy.predict (observation normaliser, ensemble mean and clipping to the action bounds included). A policy
    trained with --bc-history K also takes history [B, K, obs_dim] (the K previous observations, newest first;
    at an episode's first observation, that observation K times) and returns next_history for the next step. A
    sequence clone (bc-rnn, bc-chunk) also takes state float32 [B, state_size] (zeros at an episode's start; the
    file's metadata gives state_size) and returns next_state for the next step.
    """
    from uidil.export import FORMATS, export_policy

    if format not in FORMATS:
        from uidil.errors import unknown_name

        raise unknown_name("format", format, FORMATS)
    if out.exists() and not overwrite and not out.is_dir():
        raise UidError(f"{out} exists: pass --overwrite to replace it")
    from uidil.api import load_policy

    policy = load_policy(source, checkpoint=checkpoint)
    path = export_policy(policy, out, format, overwrite=overwrite)
    past = f", history {policy.history} (inputs obs, history)" if policy.history else ""
    members = f", ensemble of {len(policy.networks)}" if len(policy.networks) > 1 else ""
    console.print(
        f"{path}: {format} policy for {policy.task}, obs [B, {policy.obs_dim}] -> action [B, {policy.act_dim}]"
        f"{members}{past}",
        highlight=False,
    )


@app.command()
@friendly
def methods(
    name: Annotated[
        str | None, typer.Argument(help="A method: list the settings it reads, by group, instead.", show_default=False)
    ] = None,
) -> None:
    """List the methods with a one-line description and their source paper; with a method's name, the
    'uid train' options it reads, by group."""
    from uidil.algorithms.methods import METHODS, get_method

    if name is None:
        table = Table("method", "description", "paper")
        for m in METHODS.values():
            table.add_row(m.name, m.description, m.paper)
        console.print(table)
        return
    from uidil.algorithms.reads import settings_by_group
    from uidil.cli_config import option_name
    from uidil.config import GROUPS

    method = get_method(name)
    console.print(f"{method.name}: {method.description} ({method.paper})", highlight=False)
    for group, fields in settings_by_group(name).items():
        console.print(f"{GROUPS[group]}: {', '.join(option_name(f) for f in fields)}", highlight=False, soft_wrap=True)


@app.command()
@friendly
def quickstart(
    demos_dir: Annotated[
        Path | None,
        typer.Argument(
            help="Folder of the UID authors' D2 HalfCheetah .h5 files, or a uidil demonstration file; without it, the "
            "D2 set shipped with uidil (halfcheetah-v5-d2)."
        ),
    ] = None,
    out: Annotated[
        Path,
        typer.Option(
            help="Folder for the runs, the table and the plot (a second call resumes or reuses what is there)."
        ),
    ] = Path("runs/quickstart"),
    methods: Annotated[
        str, typer.Option(help="Comma-separated methods to train ('uid methods' lists them).")
    ] = "bc,bc-select,gail,uid-gail",
    steps: Annotated[
        int,
        typer.Option(
            help="Environment steps of each online method (offline methods train their own gradient-step budget)."
        ),
    ] = 1_000_000,
    seed: Annotated[int, typer.Option(help="Seed.")] = 0,
    workers: Annotated[int, typer.Option(help="Methods trained at once, each in its own process (one per core).")] = 2,
    torch_threads: Annotated[int, typer.Option(help="Torch threads per method (1: one core each).")] = 1,
    preset: Annotated[str, typer.Option(help="paper or fast (every method end to end in seconds).")] = "paper",
    overwrite: Annotated[bool, typer.Option(help="Replace earlier quickstart runs in --out.")] = False,
    quiet: Annotated[bool, typer.Option(help="No progress bar.")] = False,
) -> None:
    """Train BC, bc-select, GAIL and UID-GAIL on HalfCheetah-v5 from one unlabeled D2 set, side by side.

    Prints the demonstrators' returns, then each method's return, its share of the optimal demonstrator's and
    its wall time; writes OUT/learning-curves.png (every method's curve, the demonstrators as dashed lines).
    """
    from uidil.experiments.cli import stop_on_signals
    from uidil.quickstart import run_quickstart

    stop_on_signals()  # SIGINT (also in a job started with &, which ignores it) and SIGTERM stop it as Ctrl-C does
    names = tuple(m.strip() for m in methods.split(",") if m.strip())
    if not names:
        raise UidError("--methods names no method; e.g. --methods bc,gail")
    try:
        run_quickstart(
            demos_dir,
            out,
            steps,
            seed,
            preset,
            overwrite,
            console,
            methods=names,
            workers=workers,
            torch_threads=torch_threads,
            progress=not quiet,
        )
    except KeyboardInterrupt:
        console.print(f"interrupted; the runs resume from their checkpoints with the same command (--out {out})")
        raise typer.Exit(130) from None


expert_app = typer.Typer(name="expert", help="Train experts by RL on the environment's reward.", no_args_is_help=True)
app.add_typer(expert_app, name="expert")


@expert_app.command("train")
@friendly
def expert_train(
    ctx: typer.Context,
    task: Annotated[str, typer.Option(help="Gymnasium task, e.g. HalfCheetah-v5.")] = "HalfCheetah-v5",
    algo: Annotated[str, typer.Option(help="trpo (the paper's) or ppo.")] = "trpo",
    steps: Annotated[int, typer.Option(help="Environment steps.")] = 5_000_000,
    checkpoint_every: Annotated[int, typer.Option(help="Keep the policy every this many steps (for D1).")] = 250_000,
    # a default of ... makes typer require the option (mypy: not a str)
    out: Annotated[str, typer.Option(help="Expert folder to create (or to continue, with --resume).")] = ...,  # type: ignore[assignment]
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    batch_size: Annotated[int, typer.Option(help="Transitions per update.")] = 5000,
    eval_every: Annotated[int, typer.Option(help="Evaluate every this many steps.")] = 25_000,
    torch_threads: Annotated[
        int, typer.Option(help="Torch threads for the updates (0: all cores; 1 on a shared machine).")
    ] = 0,
    env_kwarg: Annotated[list[str] | None, typer.Option(help="Gymnasium keyword KEY=VALUE (repeatable).")] = None,
    preset: Annotated[str, typer.Option(help="paper or fast.")] = "paper",
    overwrite: Annotated[bool, typer.Option(help="Replace an expert already in --out.")] = False,
    resume: Annotated[bool, typer.Option(help="Continue the expert in --out from its last checkpoint.")] = False,
    quiet: Annotated[bool, typer.Option(help="No progress bar.")] = False,
) -> None:
    """RL on the environment reward, keeping checkpoints with their evaluation return; resumable."""
    import dataclasses

    from uidil.algorithms.run import train_run as run_train
    from uidil.config import TrainConfig, apply_preset, resume_changes
    from uidil.envs.registry import parse_env_kwargs
    from uidil.runs import RunDir

    rename = {"algo": "learner", "env_kwarg": "env_kwargs"}
    explicit = {rename.get(k, k) for k in explicit_options(ctx)}
    given: dict[str, Any] = dict(
        task=task,
        steps=steps,
        seed=seed,
        out=out,
        learner=algo,
        checkpoint_every=checkpoint_every,
        batch_size=batch_size,
        eval_every=eval_every,
        torch_threads=torch_threads,
        env_kwargs=parse_env_kwargs(env_kwarg),
    )
    if resume:
        stored = TrainConfig.from_dict(RunDir(out).read_config())
        changed = resume_changes(stored, {k: v for k, v in given.items() if k in explicit})
        if changed:
            raise UidError(f"cannot resume {out} with a changed setting: {'; '.join(changed)}")
        cfg = dataclasses.replace(stored, out=out, **{k: given[k] for k in explicit & {"steps", "torch_threads"}})
    else:
        cfg = apply_preset(TrainConfig(method="rl", **given), preset, explicit)
    summary = run_train(cfg, overwrite=overwrite, resume=resume, progress=not quiet)
    console.print(
        f"expert on {cfg.task}: final return {summary['final_return']:.1f} after {summary['steps']:,} steps "
        f"({summary['wall_seconds']:.0f} s) -> {cfg.out}"
    )


def _mount_demos() -> None:
    from uidil.cli_demos import app as demos_app
    from uidil.experiments.cli import sweep_command
    from uidil.reports.cli import report_command

    app.add_typer(demos_app, name="demos", help="Import, inspect and mix demonstration sets.")
    app.command("sweep", context_settings={"max_content_width": 120})(sweep_command)
    app.command("report", context_settings={"max_content_width": 120})(report_command)


_mount_demos()


def reflow(doc: str) -> str:
    """A docstring with each paragraph on one line, so that the help's width decides where lines break, not the
    source's; lines that start a list item or are indented (examples) keep their own line."""
    import inspect

    out = []
    for para in inspect.cleandoc(doc).split("\n\n"):
        lines: list[str] = []
        for line in para.split("\n"):
            keep = line[:1].isspace() or line.lstrip().startswith(("- ", "* ", "$ ", "uid ")) or not lines
            if keep:
                lines.append(line)
            else:
                lines[-1] += " " + line.strip()
        out.append("\n".join(lines))
    return "\n\n".join(out)


def one_line_summaries(group: typer.Typer) -> None:
    """Give every command of ``group`` (and of its sub-groups) its docstring reflowed (``reflow``) as its help and,
    without a ``short_help``, the first paragraph on one line: ``uid --help``, ``uid demos --help`` and each
    command's help would otherwise break sentences where the source breaks its lines."""
    for info in group.registered_commands:
        doc = info.help or (info.callback.__doc__ if info.callback else None)
        if doc:
            info.help = reflow(doc)
            if info.short_help is None:
                info.short_help = info.help.split("\n\n")[0].replace("\n", " ")
    for sub in group.registered_groups:
        if sub.typer_instance is not None:
            one_line_summaries(sub.typer_instance)


one_line_summaries(app)


def main() -> None:
    try:
        app()
    except UidError as exc:  # pragma: no cover - commands catch their own
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)


def _measure(summary: dict) -> str:
    """What a summary's final_return is: the mean of the last evaluations, or the final policy's."""
    if summary.get("final_measure") == "the final policy's evaluation":
        return "the final policy's evaluation"
    return f"mean of last {summary['final_window']} evaluations"


if __name__ == "__main__":
    main()
