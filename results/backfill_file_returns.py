"""Backfill ``file_mean_return`` into the committed run summaries that predate it.

Runs record, per demonstration source, the mean return over the whole file's episodes
(``demo_sources[i].file_mean_return``); the report names the optimal source and normalises returns by
it. Runs made before that field existed recorded only the training set's own mean, which is wrong where
the training set cuts a source's episodes (the authors' first 1,000 transitions of a re-paired D2 optimal
file are a 999-step and a 1-step episode: 2,125 instead of 4,129 on HalfCheetah), so the report no longer
reads it. This script rebuilds every demonstration file the specs in experiments/ make (as `uid sweep`
does, into a temporary folder), and gives each summary lacking the field the file returns of the built
file that makes *the same training set* (same sources, transitions and training-set returns:
uidil.algorithms.run.same_training_set). Summaries it cannot match are left as they are (and listed).

    python results/backfill_file_returns.py            # from the repository root, with ../shared/data
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from uidil.algorithms.run import file_demo_sources, same_training_set
from uidil.experiments.spec import load_spec
from uidil.experiments.sweep import prepare_demos


def main() -> int:
    root = Path(__file__).resolve().parent.parent
    todo = []
    for path in sorted((root / "results").glob("**/summary.json")):
        s = json.loads(path.read_text())
        ds = s.get("demo_sources")
        if isinstance(ds, list) and ds and not all("file_mean_return" in d for d in ds):
            todo.append((path, s))
    print(f"{len(todo)} summaries without file_mean_return")
    candidates: list[tuple[str, tuple[dict, ...]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for spec_path in sorted((root / "experiments").glob("*.toml")):
            try:
                spec = load_spec(spec_path)
                made = prepare_demos(spec, Path(tmp) / spec_path.stem, spec.runs)
            except Exception as exc:  # noqa: BLE001 - a spec whose files are absent here is skipped
                print(f"skip {spec_path.name}: {exc}")
                continue
            mixings = {(r.config.mixing, r.config.per_source) for r in spec.runs}
            for (name, task), f in made.items():
                for mixing, per_source in mixings:
                    got = file_demo_sources(str(f), mixing, per_source)
                    if got:
                        candidates.append((f"{spec_path.stem}:{name}:{task}:{mixing}", got))
        unmatched = []
        for path, s in todo:
            match = next((got for _, got in candidates if same_training_set(s["demo_sources"], list(got))), None)
            if match is None:
                unmatched.append(path)
                continue
            for d, g in zip(s["demo_sources"], match):
                d["file_mean_return"] = g.get("file_mean_return")
            path.write_text(json.dumps(s, indent=2) + "\n")
    print(f"filled {len(todo) - len(unmatched)}; unmatched {len(unmatched)}")
    for p in unmatched:
        print("  ", p.relative_to(root))
    return 0


if __name__ == "__main__":
    sys.exit(main())
