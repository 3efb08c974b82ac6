"""Training speed of the label-free online methods against GAIL, in the same process.

Each method trains ``--steps`` environment steps on HalfCheetah-v5 from the UID authors' D2 HalfCheetah
files (imported into a temporary file), at the defaults but with evaluation effectively off, one torch
thread, and the runs one after the other in this process; reported: ``steps_per_second`` of each run's
summary (environment steps per second of training time), the scoring time before training (from the
whole call's wall time, which includes it), and the ratio to GAIL's.

Target (issue 24): every new online method trains at >= 80% of GAIL's steps/s.

    python benchmarks/label_free_speed.py                      # 100,000 steps each
    python benchmarks/label_free_speed.py --steps 20000        # a quick check

uid-ref runs with --alpha auto (as in experiments/label-free.toml); its reference (BC and the noisy rollouts)
is built before training, like the filter methods' scores. The last line is
``gail N steps/s; gail-filter M (ratio R); ...; --alpha auto against uid-gail: ratio R``. Numbers depend on
the machine and on whatever else it runs: compare runs made in one call on an idle machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

#: (label, method, extra settings): UID-GAIL with --alpha auto against UID-GAIL at a fixed alpha
ARMS = (("gail", "gail", {}), ("gail-filter", "gail-filter", {}), ("gail-weight", "gail-weight", {}),
        ("uid-gail", "uid-gail", {}), ("uid-gail --alpha auto", "uid-gail", {"alpha_estimate": "bbe"}),
        ("uid-ref", "uid-ref", {"alpha_estimate": "bbe"}), ("ril-co", "ril-co", {}))
METHODS = tuple(a[0] for a in ARMS)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--data", default=os.environ.get("UIDIL_SHARED_DATA", str(Path(__file__).resolve().parents[2]
                                                                             / "shared" / "data")))
    args = ap.parse_args(argv)
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig
    from uidil.data import import_uid_h5, save

    files = sorted(Path(args.data).glob("uid-official/TRAJ_h5_D2/HalfCheetah-v2/*.h5"))
    if not files:
        print(f"no UID authors' D2 HalfCheetah files under {args.data} (set --data)", file=sys.stderr)
        return 2
    speed: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        demos = Path(tmp) / "d2.h5"
        save(import_uid_h5([str(f) for f in files], task="HalfCheetah-v5"), demos)
        for label, method, extra in ARMS:
            out = Path(tmp) / f"{label.split()[0]}-{len(speed)}"
            cfg = TrainConfig(method=method, demos=str(demos), steps=args.steps, out=str(out),
                              eval_every=10 * args.steps, torch_threads=1, **extra)
            t0 = time.perf_counter()
            s = train_run(cfg, progress=False)
            wall = time.perf_counter() - t0
            speed[label] = float(s["steps_per_second"])
            print(f"{label}: {speed[label]:,.0f} steps/s over {s['steps']:,} steps; the whole call {wall:.1f} s "
                  f"(with the one-time scoring or reference before training)", flush=True)
    base = speed["gail"]
    print(f"gail {base:,.0f} steps/s; " + "; ".join(f"{m} {speed[m]:,.0f} (ratio {speed[m] / base:.2f})"
                                                  for m in METHODS[1:])
          + f"; --alpha auto against uid-gail: ratio {speed['uid-gail --alpha auto'] / speed['uid-gail']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
