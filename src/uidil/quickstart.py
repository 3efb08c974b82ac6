"""``uid quickstart``: UID-GAIL vs GAIL on HalfCheetah-v5 from a D2 demonstration set."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from rich.console import Console
from rich.table import Table

from uidil.config import TrainConfig, apply_preset
from uidil.data.shipped import shipped_dataset
from uidil.errors import UidError

TASK = "HalfCheetah-v5"
SHIPPED = "halfcheetah-v5-d2.h5"
HINT = ("pass a uidil demonstration file or the folder of the UID authors' D2 HalfCheetah files, e.g. "
        "'uid quickstart ../shared/data/uid-official/TRAJ_h5_D2/HalfCheetah-v2' (four files, "
        "*_normal0.00.h5 ... *_normal0.60.h5)")


def run_quickstart(demos_dir: Path | None, out: Path, steps: int, seed: int, preset: str, overwrite: bool,
                   console: Console) -> dict[str, dict]:
    from uidil.algorithms.run import train_run
    from uidil.data import import_uid_h5, save
    from uidil.reports import plot_learning_curves

    shipped = shipped_dataset(SHIPPED)
    if demos_dir is None and shipped is None:
        raise UidError(f"no demonstration set given and none shipped with this installation: {HINT}")
    source = Path(demos_dir) if demos_dir is not None else shipped
    files = sorted(source.glob("*.h5")) if source.is_dir() else []
    if source.is_dir() and not files:
        raise UidError(f"no .h5 files in {source}: {HINT}")
    base = apply_preset(TrainConfig(task=TASK, steps=steps, seed=seed), preset,
                        explicit={"steps"} if preset == "paper" or steps != 1_000_000 else set())
    runs = {m: out / m for m in ("uid-gail", "gail")}
    for d in runs.values():
        if (d / "config.json").exists() and not overwrite:
            raise UidError(f"{d} already holds a run; pass --overwrite or another --out")
    if files:
        demo_file = out / "demos-d2.h5"
        save(import_uid_h5([str(f) for f in files], task=TASK), demo_file, overwrite=True)
    else:
        demo_file = source  # a uidil demonstration file (checked when training starts)
    console.print(f"demonstrations: {source}")
    summaries = {}
    for method, d in runs.items():
        cfg = dataclasses.replace(base, method=method, demos=str(demo_file), out=str(d))
        summaries[method] = train_run(cfg, overwrite=overwrite)
    table = Table("method", "final return", "steps", "train steps/s", title=f"{TASK}, D2 demonstrations, seed {seed}")
    for method, s in summaries.items():
        table.add_row(method, f"{s['final_return']:.1f}", f"{s['steps']:,}", f"{s['steps_per_second']:,.0f}")
    console.print(table)
    plot = plot_learning_curves(list(runs.values()), out / "learning-curves.png", title=f"{TASK}, D2")
    console.print(f"learning curves: {plot}")
    return summaries
