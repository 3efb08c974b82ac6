"""Replay the ten RoboTurk Nut Assembly demonstrations open loop in robosuite/NutAssemblyRound.

For each file: put the simulation in its first state (``set_from_observation``), play its stored
actions (clipped to [-1, 1] by the task), and compare the replay with the file row by row
(:func:`uidil.envs.robosuite_nut.replay_demonstration`). Prints a markdown table and writes it into
README.md between the ``replay-table`` markers (the text around them is kept; a missing README gets
a skeleton). Takes about 30 s on a busy 2-core machine.

    python results/nutassembly-replay/run.py            # from the repository root
    python results/nutassembly-replay/run.py --no-write # print only
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import sys
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from uidil.envs.registry import make_env
from uidil.envs.robosuite_nut import TASK_ID, NutAssemblyRoundEnv, replay_demonstration

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[1].parent / "shared" / "data" / "roboturk-nutassembly-round"
START, END = "<!-- replay-table:start -->", "<!-- replay-table:end -->"


def read(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A UID-authors' file's observations, actions (as stored, unclipped) and 0/1 rewards."""
    with h5py.File(path, "r") as f:
        return f["expert_states"][()], f["expert_actions"][()], f["expert_rewards"][()]


def demo_id(path: Path) -> str:
    return path.stem.rsplit("ID", 1)[-1]


def cm(x: float) -> str:
    return f"{100 * x:.1f}"


def table(rows: list[dict[str, Any]]) -> str:
    head = (
        "| demo | rows | state-set error | reach stored | reach replayed | within reach stored | "
        "within reach replayed | indicator agrees | eef error 25% | 50% | 100% | mean | max | "
        "first row > 5 cm | one-step eef error (mm) | file's eef step (mm) | file's eef travel | nut moved |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        over = "-" if r["first_row_over_5cm"] is None else str(r["first_row_over_5cm"])
        lines.append(
            f"| {r['name']} | {r['steps']} | {r['state_error']:.1e} | {r['reach_stored']:.3f} | "
            f"{r['reach_replayed']:.3f} | {r['within_stored']} | {r['within_replayed']} | "
            f"{100 * r['indicator_agreement']:.0f}% | {cm(r['eef_error_25'])} | {cm(r['eef_error_50'])} | "
            f"{cm(r['eef_error_100'])} | {cm(r['eef_error_mean'])} | {cm(r['eef_error_max'])} | {over} | "
            f"{1000 * r['eef_error_one_step']:.2f} | {1000 * r['eef_step_stored']:.2f} | "
            f"{cm(r['eef_travel'])} | {cm(r['nut_moved'])} |"
        )
    mean = {
        k: float(np.mean([r[k] for r in rows]))
        for k in rows[0]
        if isinstance(rows[0][k], int | float)
        and not isinstance(rows[0][k], bool)
        and k not in ("within_file", "first_row_over_5cm")
    }
    n_over = sum(r["first_row_over_5cm"] is not None for r in rows)
    lines.append(
        f"| **mean** | {mean['steps']:.1f} | (max) {max(r['state_error'] for r in rows):.1e} | "
        f"{mean['reach_stored']:.3f} | {mean['reach_replayed']:.3f} | {mean['within_stored']:.1f} | "
        f"{mean['within_replayed']:.1f} | {100 * mean['indicator_agreement']:.0f}% | {cm(mean['eef_error_25'])} | "
        f"{cm(mean['eef_error_50'])} | {cm(mean['eef_error_100'])} | {cm(mean['eef_error_mean'])} | "
        f"{cm(mean['eef_error_max'])} | {n_over} of {len(rows)} files | {1000 * mean['eef_error_one_step']:.2f} | "
        f"{1000 * mean['eef_step_stored']:.2f} | "
        f"{cm(mean['eef_travel'])} | "
        f"{cm(mean['nut_moved'])} |"
    )
    return "\n".join(lines)


def atan2_only(env: NutAssemblyRoundEnv) -> None:
    """Make ``set_from_observation`` take the joint angles from atan2 alone, as it did before the
    quaternion picked joint 6's turn (for the comparison table)."""
    env._joint_angles = lambda obs: np.arctan2(obs[0:7], obs[7:14])  # type: ignore[method-assign]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help="folder of the ten RoboTurk .h5 files")
    ap.add_argument("--out", type=Path, default=HERE / "README.md", help="README to write the table into")
    ap.add_argument("--no-write", action="store_true", help="print the table only")
    args = ap.parse_args(argv)
    files = sorted(args.data.glob("*.h5"))
    if not files:
        print(f"no .h5 files in {args.data}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    env = make_env(TASK_ID)  # as training builds it (default keyword arguments)
    raw = env.unwrapped
    rows, turned = [], []
    for path in files:
        states, actions, rewards = read(path)
        row = replay_demonstration(env, states, actions, rewards, name=demo_id(path))
        if row["within_file"] != row["within_stored"]:
            print(
                f"warning: {path.name}: stored 0/1 rewards sum to {row['within_file']}, 10 x reach >= 0.3 "
                f"holds on {row['within_stored']} rows",
                file=sys.stderr,
            )
        rows.append(row)
        raw.set_from_observation(states[0])
        q6, q6_atan2 = float(raw.mj_data.qpos[raw._qpos][6]), float(np.arctan2(states[0, 6], states[0, 13]))
        if not np.isclose(q6, q6_atan2):
            turned.append((path, states, actions, rewards, row, q6_atan2, q6))
    # the same replay with the start's joint angles from atan2 alone, for the files where that differs
    compare = []
    if turned:
        atan2_only(raw)
        for path, states, actions, rewards, row, q6_atan2, q6 in turned:
            old = replay_demonstration(env, states, actions, rewards, name=demo_id(path))
            compare.append((row, old, q6_atan2, q6))
        del raw._joint_angles
    env.close()
    seconds = time.perf_counter() - t0
    versions = ", ".join(f"{p} {md.version(p)}" for p in ("robosuite", "mujoco", "numpy", "uidil"))
    block = [
        START,
        f"Measured {time.strftime('%Y-%m-%d')} by `python results/nutassembly-replay/run.py` ({versions}; "
        f"{len(files)} files, {seconds:.0f} s). Distances in cm; reach = 10 x the reach stage, per row, in [0, 1]; "
        '"within reach" counts rows with reach >= 0.3 (the `reward=binary` indicator: the files\' 0/1 reward).',
        "",
        table(rows),
    ]
    if compare:
        block += [
            "",
            "Joint 6's turn at the start: the files where `set_from_observation` now takes joint 6 as atan2 + "
            "or - 2 pi (the turn the hand quaternion's sign asks for), replayed again with atan2's angle alone "
            "(the adapter's state setting before this change):",
            "",
            "| demo | start joint 6 (rad): atan2 / chosen | within reach replayed: atan2 / chosen | "
            "eef error mean: atan2 / chosen | max: atan2 / chosen |",
            "|---|---|---|---|---|",
        ]
        for row, old, q6_atan2, q6 in compare:
            block.append(
                f"| {row['name']} | {q6_atan2:.3f} / {q6:.3f} | {old['within_replayed']} / "
                f"{row['within_replayed']} | {cm(old['eef_error_mean'])} / {cm(row['eef_error_mean'])} | "
                f"{cm(old['eef_error_max'])} / {cm(row['eef_error_max'])} |"
            )
    block.append(END)
    text = "\n".join(block)
    print(text)
    if not args.no_write:
        old_text = (
            args.out.read_text()
            if args.out.exists()
            else ("# Replaying the RoboTurk Nut Assembly demonstrations open loop\n\n" + START + "\n" + END + "\n")
        )
        if START not in old_text or END not in old_text:
            print(f"{args.out} has no {START} ... {END} block; not written", file=sys.stderr)
            return 2
        before, rest = old_text.split(START, 1)
        after = rest.split(END, 1)[1]
        args.out.write_text(before + text + after)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
