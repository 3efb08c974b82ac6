"""Issue 36's comparison, cell by cell: the recommended label-free method (bc-select, at the frozen settings of
FROZEN.md) against every baseline at equal care, with the field's published numbers beside them.

Inputs: the summary.csv files of `uid report` (default: this folder's), this folder's choice.csv (what bc-select's
choice is worth: `python results/fair-play/choice.py`) and, for VILD's cells, the reference numbers of
`../shared/data/vild/README.md` (computed from the VILD authors' released logs; read from that file, never typed
here).

Per cell: every group's mean +- sample std (ddof=1) over seeds of the paper's number (the mean of the last 100
evaluations; an offline run's final policy's evaluation on 100 episodes), its share of the optimal demonstrator's
return, the environment steps it used outside evaluation, and for bc-select the one-sided Welch p (H1: bc-select is
better) and the two-sided Welch p against each baseline, one-sided p Holm-corrected over every test of the table.
Then issue 36's targets, each cell outside Table 2's four marked met or not.

    python results/fair-play/compare.py [SUMMARY.csv ...] > results/fair-play/compare.md
"""

from __future__ import annotations

import csv
import math
import re
import sys
from collections import defaultdict
from pathlib import Path

from uidil.analysis import holm, mean_std, welch

HERE = Path(__file__).resolve().parent
VILD_README = HERE.parents[2] / "shared" / "data" / "vild" / "README.md"
RECOMMENDED = "bc-select"
TABLE2 = {"D1", "D2-realigned", "D2"}  # Table 2's cells (D2: the files as stored)
#: VILD's README names its sets "HalfCheetah normal"; our cells are (task, "VILD-normal")
VILD_CELL = re.compile(r"^(HalfCheetah|Walker2d) (normal|SDNTN)$")


#: cells mixed from a shipped set: the optimal demonstrator's return is its source's in that set (five whole
#: episodes), not the mixed file's (at 10% of 4,000 pairs it holds 400 optimal pairs, part of one episode, whose
#: return is a fraction of the demonstrator's and below a worse source's)
MIXED_FROM = {
    "D1-10pct": "hopper-v5-d1",
    "D1-50pct": "hopper-v5-d1",
    "D2-10pct": "hopper-v5-d2",
    "D2-50pct": "hopper-v5-d2",
}


def optimal_return(cell: tuple[str, str], row_value: float | None) -> float | None:
    """The optimal demonstrator's return for ``cell``: the shipped set's optimal source for a mixed cell, else the
    report's ``best_demo_return`` (the best source of the cell's file)."""
    if cell[1] in MIXED_FROM:
        from uidil.api import load_demonstrations as load

        table = {r["name"]: r["mean_return"] for r in load(MIXED_FROM[cell[1]]).source_table()}
        return float(table["optimal"])
    return row_value


def number(row: dict[str, str]) -> float:
    """The paper's number of a run: the mean of its last 100 evaluations, else its final return."""
    return float(row.get("return_last100") or row["final_return"])


def role(row: dict[str, str]) -> str:
    """The row a run belongs to in the comparison (BC split by its care, GAIL by its penalty)."""
    m, g = row["method"], row["group"]
    if m == "bc":
        if "bc_ensemble=3" in g:
            return "BC careful (holdout 0.2, ensemble 3)"
        return "BC (holdout 0.2)" if "bc_holdout=0.2" in g else "BC (as the paper)"
    if m == "gail":
        gp = row.get("grad_penalty") or ""
        return f"GAIL (penalty {float(gp):g})" if gp else "GAIL"
    return {"uid-gail": "UID-GAIL (alpha 0.7)", "uid-ref": "uid-ref (alpha auto)"}.get(m, m)


def vild_references(path: Path = VILD_README) -> dict[tuple[str, str], dict[str, float]]:
    """The table "Reference numbers from VILD's released training logs" of VILD's README: (task, cell) -> {column:
    number}, e.g. ("HalfCheetah-v5", "VILD-normal") -> {"VILD (with IDs)": 4559.0, "COBC (label-free)": 3016.0, ...}."""
    if not path.is_file():
        return {}
    text = path.read_text()
    part = text[text.index("## Reference numbers") :] if "## Reference numbers" in text else ""
    lines = [ln for ln in part.splitlines() if ln.startswith("|")]
    if len(lines) < 3:
        return {}
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    out: dict[tuple[str, str], dict[str, float]] = {}
    for ln in lines[2:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        m = VILD_CELL.match(cells[0])
        if m:
            out[(f"{m.group(1)}-v5", f"VILD-{m.group(2)}")] = {h: float(v) for h, v in zip(head[1:], cells[1:])}
    return out


def read_choice(path: Path) -> dict[tuple[str, str], dict[str, list[float]]]:
    """choice.csv: per bc-select run, the selection rollouts' mean return of the chosen candidate, of a random one
    (the mean over candidates), of the best one (oracle) and of the ensemble of every candidate clone."""
    out: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    if not path.is_file():
        return out
    with open(path) as f:
        for r in csv.DictReader(f):
            for k in ("chosen", "random", "oracle", "all_ensemble"):
                if r.get(k):
                    out[(r["task"], r["demos"])][k].append(float(r[k]))
    return out


def fmt_p(p: float) -> str:
    return "-" if math.isnan(p) else (f"{p:.4f}" if p >= 0.0001 else f"{p:.1e}")


#: (task, demonstration set) -> the comparison's row (:func:`role`) -> one value per run
PerRow = dict[tuple[str, str], dict[str, list[float]]]


def read_summaries(paths: list[str]) -> tuple[PerRow, PerRow, dict[tuple[str, str], float]]:
    """The runs of the summary.csv files ``paths``, per cell and row (:func:`role`): their numbers, their
    environment steps, and each cell's optimal demonstrator's return (:func:`optimal_return`)."""
    groups: PerRow = defaultdict(lambda: defaultdict(list))
    env_steps: PerRow = defaultdict(lambda: defaultdict(list))
    optimal: dict[tuple[str, str], float] = {}
    seen: set[tuple[str, str, str, str]] = set()
    for p in paths:
        with open(p) as f:
            for row in csv.DictReader(f):
                cell = (row["task"], row["demos"])
                r = role(row)
                if (*cell, r, row["seed"]) in seen:  # the same run in two reports: the first file's counts
                    continue
                seen.add((*cell, r, row["seed"]))
                groups[cell][r].append(number(row))
                if row.get("env_steps"):
                    env_steps[cell][r].append(float(row["env_steps"]))
                if cell not in optimal:
                    best = optimal_return(cell, float(row["best_demo_return"]) if row.get("best_demo_return") else None)
                    if best is not None:
                        optimal[cell] = best
    return groups, env_steps, optimal


def main(paths: list[str]) -> int:
    paths = paths or [str(HERE / "summary.csv"), str(HERE / "reused.csv")]
    paths = [p for p in paths if Path(p).is_file()]
    groups, env_steps, optimal = read_summaries(paths)
    refs = vild_references()
    choice = read_choice(HERE / "choice.csv")

    print("# bc-select against baselines at equal care (issue 36)\n")
    print(
        f"`python results/fair-play/compare.py {' '.join(paths)}`. Frozen settings: [FROZEN.md](FROZEN.md). Mean +- "
        "sample std (ddof=1) over seeds of the paper's number (the mean of the last 100 evaluations; offline: the "
        "final policy on 100 episodes); % opt: of the optimal demonstrator's return (its whole file; a deterministic "
        "clone can pass 100% of a stochastic demonstrator; Hopper's mixed cells: the optimal source of the shipped set, "
        "five whole episodes); env steps: environment steps outside evaluation (mean "
        "per run; empty for runs made before summaries recorded them). p: Welch's test of bc-select against the "
        "row, one-sided (H1: bc-select is better) and two-sided; Holm: the one-sided p corrected over every test "
        "of this file. VILD's references: the VILD authors' logs (5M environment steps on gym -v2 tasks), read "
        f"from `{VILD_README.relative_to(HERE.parents[2])}`.\n"
    )
    tests: list[tuple[tuple[str, str], str, float, float]] = []
    for cell in sorted(groups):
        gs = groups[cell]
        if RECOMMENDED not in gs:
            continue
        for r in gs:
            if r != RECOMMENDED:
                tests.append((cell, r, welch(gs[RECOMMENDED], gs[r], "greater")[1], welch(gs[RECOMMENDED], gs[r])[1]))
    adjusted = dict(zip([(t[0], t[1]) for t in tests], holm([t[2] for t in tests]), strict=True))
    verdicts: list[str] = []
    for cell in sorted(groups):
        gs, opt = groups[cell], optimal.get(cell, math.nan)
        print(f"## {cell[0]} {cell[1]} (optimal demonstrator {opt:.0f})\n")
        print("| method | mean ± std | seeds | % opt | env steps | p one-sided | Holm | p two-sided |")
        print("|---|---|---|---|---|---|---|---|")
        for r in sorted(gs, key=lambda g: -mean_std(gs[g])[0]):
            m, s, n = mean_std(gs[r])
            es = env_steps[cell].get(r)
            es_txt = f"{sum(es) / len(es):,.0f}" if es else ""
            t = next((t for t in tests if t[0] == cell and t[1] == r), None)
            ps = (fmt_p(t[2]), fmt_p(adjusted[(cell, r)]), fmt_p(t[3])) if t else ("", "", "")
            name = f"**{r}**" if r == RECOMMENDED else r
            print(f"| {name} | {m:.0f} ± {s:.0f} | {n} | {100 * m / opt:.0f}% | {es_txt} | {' | '.join(ps)} |")
        if cell in refs:
            print(
                "\nVILD's reference numbers (their logs, gym -v2):",
                ", ".join(f"{k} {v:.0f}" for k, v in refs[cell].items()),
            )
        ch = choice.get(cell)
        if ch and ch.get("chosen"):
            parts = [
                f"{k.replace('_', ' ')} {mean_std(ch[k])[0]:.0f} ± {mean_std(ch[k])[1]:.0f}"
                for k in ("chosen", "random", "oracle", "all_ensemble")
                if ch.get(k)
            ]
            print(
                f"\nbc-select's choice ({len(ch['chosen'])} runs, the selection rollouts' returns, 5 episodes each: "
                "indicative): " + ", ".join(parts)
            )
        print()
        if cell[1] not in TABLE2 and RECOMMENDED in gs:
            verdicts.append(targets(cell, gs, opt, refs.get(cell), adjusted))
    if verdicts:
        print("## Issue 36's targets on the cells outside Table 2\n")
        print(
            "Per cell: at least VILD's number (VILD's cells; 3 of 4 needed); above COBC and above GAIL at its better "
            "penalty with one-sided Welch p < 0.05 (uncorrected; Holm in the tables above); never below the better "
            "BC by more than 3% of the optimal demonstrator; above it with p < 0.05 where it is below 80%.\n"
        )
        print("| cell | >= VILD | > COBC | > GAIL (better) | >= better BC - 3% | > better BC where it < 80% |")
        print("|---|---|---|---|---|---|")
        print("\n".join(verdicts))
    return 0


def targets(
    cell: tuple[str, str],
    gs: dict[str, list[float]],
    opt: float,
    ref: dict[str, float] | None,
    adjusted: dict[tuple[tuple[str, str], str], float],
) -> str:
    """One row of the targets table for ``cell``: each target "yes" / "no" with the numbers that decide it."""
    me = gs[RECOMMENDED]
    mean = mean_std(me)[0]

    def beats(r: str | None) -> str:
        if r is None or r not in gs:
            return "not run"
        p = welch(me, gs[r], "greater")[1]
        return f"{'yes' if p < 0.05 else 'no'} (p {fmt_p(p)})"

    vild = "-"
    if ref and "VILD (with IDs)" in ref:
        v = ref["VILD (with IDs)"]
        vild = f"{'yes' if mean >= v else 'no'} ({mean:.0f} vs {v:.0f})"
    gails = [r for r in gs if r.startswith("GAIL") and len(gs[r]) >= 2]  # a penalty with one seed so far: not yet
    best_gail = max(gails, key=lambda r: mean_std(gs[r])[0]) if gails else None
    bcs = [r for r in gs if r.startswith("BC")]
    best_bc = max(bcs, key=lambda r: mean_std(gs[r])[0]) if bcs else None
    margin = below = "not run"
    if best_bc:
        bc_mean = mean_std(gs[best_bc])[0]
        gap = 100 * (mean - bc_mean) / opt
        margin = f"{'yes' if gap >= -3 else 'no'} ({gap:+.1f}% of opt)"
        below = beats(best_bc) if bc_mean < 0.8 * opt else f"n/a (BC at {100 * bc_mean / opt:.0f}%)"
    gail = beats(best_gail)
    if len(gails) == 1:  # the better penalty is not known until both ran
        gail += f", {best_gail.removeprefix('GAIL ').strip('()')} only"
    return f"| {cell[0]} {cell[1]} | {vild} | {beats('cobc')} | {gail} | {margin} | {below} |"


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
