"""Wall time of the full default reaching sweep (4 conditions × 20 trials × 25 movements)
and the share of it spent in Python (everything outside the core's `reach_run`).

    python benchmarks/reach_sweep.py [--jobs N] [--trials 20] [--targets 25] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import regendamp
from regendamp import reaching


def one_run(jobs: int, trials: int, per_trial: int) -> tuple[float, float, int]:
    """What `regendamp reach` does, timed: draw, run every condition, write the files."""
    setup = reaching.with_targets(regendamp.ReachSetup.default(), trials=trials, per_trial=per_trial)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        targets = reaching.draw_targets(setup)
        _, results = reaching.run_into(out, setup, "all", targets, jobs=jobs)
        wall = time.perf_counter() - t0
        core = sum(r.core_seconds for r in results.values())
        iterations = sum(int(r.movements["iterations"].sum()) for r in results.values())
        return wall, core, iterations


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--jobs", type=int, default=0)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--targets", type=int, default=25)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    print(f"regendamp {regendamp.__version__} ({regendamp.BUILD_PROFILE} build), jobs={a.jobs or 'all cores'}")
    runs = [one_run(a.jobs, a.trials, a.targets) for _ in range(a.repeats)]
    walls = [w for w, _, _ in runs]
    med = statistics.median(walls)
    w, core, iters = runs[walls.index(med)]
    n = 4 * a.trials * a.targets
    print(f"{n} movements, {iters} iLQR iterations")
    print(f"wall time: median {med:.3f} s over {a.repeats} runs (min {min(walls):.3f}, max {max(walls):.3f})")
    print(
        f"in the Rust core: {core:.3f} s; in Python (I/O, tables, caching, orchestration): "
        f"{w - core:.3f} s = {100 * (w - core) / w:.1f} %"
    )


if __name__ == "__main__":
    main()
