"""results/curation/README.md from the per-episode tables of results/curation/run.sh (issue 40).

For each file and scorer: Spearman's correlation of the episode scores with the hidden episode returns, the
episode-length baseline's (shorter is better, and longer is better: on locomotion a falling demonstrator's
episodes are the short ones), and the curation value: the mean hidden episode return of the best-scoring episodes
kept until half the transitions (as `uid demos filter --keep-share 0.5` keeps them), against the whole file's and
against the half that length alone would keep. The hidden returns are read for this analysis only.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from scipy.stats import spearmanr

HERE = Path(__file__).resolve().parent
FILES = {
    "hc-d1": "HalfCheetah D1 (UID authors)",
    "hc-d2": "HalfCheetah D2 as stored",
    "hc-d2-realigned": "HalfCheetah D2 re-paired",
    "w2d-d1": "Walker2d D1 (UID authors)",
    "w2d-d2": "Walker2d D2 as stored",
    "w2d-d2-realigned": "Walker2d D2 re-paired",
    "hc-vild-normal": "HalfCheetah VILD normal",
    "hc-vild-sdntn": "HalfCheetah VILD SDNTN",
    "w2d-vild-normal": "Walker2d VILD normal",
    "w2d-vild-sdntn": "Walker2d VILD SDNTN",
    "nut-human": "Nut Assembly, 10 RoboTurk humans",
}
SCORERS = ("bc-likelihood", "bc-disagreement", "loo-consistency")


def read(path: Path) -> list[dict[str, float]]:
    with path.open() as f:
        return [
            {"length": float(r["length"]), "score": float(r["score"]), "ret": float(r["return (hidden)"])}
            for r in csv.DictReader(f)
        ]


def rho(x: list[float], y: list[float]) -> float:
    if len(set(x)) < 2 or len(set(y)) < 2:
        return math.nan
    return float(spearmanr(x, y)[0])


def kept_return(rows: list[dict[str, float]], key: str, share: float = 0.5) -> float:
    """Mean hidden return per episode of the episodes kept best-first by ``key`` until ``share`` of the transitions."""
    order = sorted(rows, key=lambda r: -r[key])
    total = sum(r["length"] for r in rows)
    kept, n = [], 0.0
    for r in order:
        if n >= share * total:
            break
        kept.append(r)
        n += r["length"]
    return sum(r["ret"] for r in kept) / len(kept)


def fmt(x: float, digits: int = 2) -> str:
    return "n/a" if math.isnan(x) else f"{x:.{digits}f}"


def main() -> None:
    lines = [
        "# Curation on the field's files: does the score beat episode length? (issue 40)",
        "",
        "Made by `bash results/curation/run.sh && python results/curation/table.py` (each scorer at its defaults:",
        "3,000 gradient steps per clone, seed 0, the whole file). rho: Spearman's correlation of the episode scores",
        "with the hidden episode returns (read for this analysis only); length: the same for minus each episode's",
        "length / its length; kept half: the mean hidden episode return of the best-scoring half of the transitions",
        "(`uid demos filter --keep-share 0.5`), of the whole file, and of the half length alone keeps (the better of",
        "shorter-first and longer-first, so generous to the baseline). n/a: every episode has the same length.",
        "beats length?: the score's rho above the better direction of length's (what `uid demos score` prints).",
        "",
        "| file | episodes | scorer | rho | length rho (shorter / longer) | beats length? | kept half: score / all / length |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, label in FILES.items():
        for by in SCORERS:
            path = HERE / "tables" / f"{name}.{by}.csv"
            if not path.is_file():
                continue
            rows = read(path)
            rets = [r["ret"] for r in rows]
            short = rho([-r["length"] for r in rows], rets)
            for r in rows:
                r["short"], r["long"] = -r["length"], r["length"]
            everything = sum(rets) / len(rets)
            by_length = math.nan if math.isnan(short) else max(kept_return(rows, "short"), kept_return(rows, "long"))
            r_score = rho([r["score"] for r in rows], rets)
            beats = "n/a" if math.isnan(short) else ("yes" if r_score > abs(short) else "**no**")
            lines.append(
                f"| {label} | {len(rows)} | {by} | {fmt(r_score)} | {fmt(short)} / {fmt(-short)} | {beats} | "
                f"{kept_return(rows, 'score'):.0f} / {everything:.0f} / {fmt(by_length, 0)} |"
            )
    notes = HERE / "NOTES.md"  # what the table shows, written by hand after reading it
    if notes.is_file():
        lines += ["", notes.read_text().rstrip()]
    (HERE / "README.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
