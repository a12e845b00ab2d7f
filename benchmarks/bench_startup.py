"""Benchmark: how long a ``lapsim`` process takes in all, start-up included.

Run with ``make bench`` (or ``python benchmarks/bench_startup.py``). Prints a table; asserts
nothing. Every figure is the wall time of a whole process (``subprocess.run``), the best of
``--repeat`` runs after one untimed run (which warms the numba cache and the disk cache), with
the spread (median and worst) beside it. Since the machines are noisy, each command's runs
alternate with runs of a baseline, a process that only imports numpy, and its best time is also
given as a ratio to the baseline's best over the same stretch; ``python -c pass`` shows what the
interpreter alone costs. ``--versus SRC`` also runs every command with ``PYTHONPATH=SRC`` (the
``src`` folder of another checkout, e.g. the commit before a change), alternating with this
one, and prints both.

Two floors show what the dependencies alone cost on the machine: a process that calls one
cached numba function (every ``simulate`` and ``optimize`` runs the compiled kernel), and one
that imports matplotlib's pyplot (the figures are drawn by a worker process started with the
command, :mod:`lapsim.cli.figures`, so that import overlaps the computation).

Targets (issue 8): ``lapsim --version`` under 0.3 s; ``simulate --track Monza --car formula
--no-plots`` under 0.8 s; ``optimize --track berlin_2018 --car tum-research-car --method
mincurv --step-m 3 --no-plots`` under 0.7 s, plots adding well under 0.5 s.

``--first-use`` measures what a user's first run of each method costs instead: with an empty
numba cache (a fresh ``NUMBA_CACHE_DIR``), ``lapsim warmup`` once, then each method twice on
``fsg`` with ``fsae`` (the first run and a warm run).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SIMULATE = ["simulate", "--track", "Monza", "--car", "formula"]
OPTIMIZE = [
    "optimize",
    "--track",
    "berlin_2018",
    "--car",
    "tum-research-car",
    "--method",
    "mincurv",
    "--step-m",
    "3",
]
BASELINE = [sys.executable, "-c", "import numpy"]
FIRST_USE_METHODS = ("centerline", "shortest", "mincurv", "gates", "mintime")


def lapsim_command() -> list[str]:
    """The ``lapsim`` script beside this interpreter (what a user runs), else ``-m lapsim``."""
    script = Path(sys.executable).with_name("lapsim")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "lapsim"]


#: The least a process that runs numba-compiled code from numba's cache takes: import numba and
#: call one cached function (numba's import and its target's set-up, with SciPy's BLAS check).
NUMBA_FLOOR = """from numba import njit


@njit(cache=True)
def one(x):
    return x + 1.0


one(1.0)
"""


def cases(out: Path) -> list[tuple[str, list[str]]]:
    lapsim = lapsim_command()
    floor = out / "numba_floor.py"
    floor.write_text(NUMBA_FLOOR, encoding="utf-8")
    return [
        ("python -c pass", [sys.executable, "-c", "pass"]),
        ("python -c 'import numpy' (baseline)", BASELINE),
        ("numba floor: one cached @njit call", [sys.executable, str(floor)]),
        (
            "matplotlib floor: import pyplot (Agg)",
            [
                sys.executable,
                "-c",
                "import matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot",
            ],
        ),
        ("lapsim --version", [*lapsim, "--version"]),
        (
            "lapsim simulate Monza formula --no-plots",
            [*lapsim, *SIMULATE, "--out", str(out / "s1"), "--no-plots"],
        ),
        ("lapsim simulate Monza formula (plots)", [*lapsim, *SIMULATE, "--out", str(out / "s2")]),
        (
            "lapsim optimize berlin mincurv --no-plots",
            [*lapsim, *OPTIMIZE, "--out", str(out / "o1"), "--no-plots"],
        ),
        ("lapsim optimize berlin mincurv (plots)", [*lapsim, *OPTIMIZE, "--out", str(out / "o2")]),
    ]


def wall(argv: list[str], env: dict[str, str] | None = None) -> float:
    """Wall time of one process; raises if it fails. [s]"""
    started = time.perf_counter()
    res = subprocess.run(argv, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - started
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {res.returncode}: {res.stderr.strip()}")
    return elapsed


def startup(repeat: int, versus: str | None) -> None:
    envs = {"": None}
    if versus:
        envs[" [versus]"] = dict(os.environ, PYTHONPATH=versus)
    baseline = BASELINE
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, argv in cases(Path(tmp)):
            runs = envs if "lapsim" in label else {"": None}
            for env in runs.values():
                wall(argv, env)  # untimed: warms the caches
            times: dict[str, list[float]] = {tag: [] for tag in runs}
            base: list[float] = []
            for _ in range(repeat):
                base.append(wall(baseline))
                for tag, env in runs.items():
                    times[tag].append(wall(argv, env))
            for tag, t in times.items():
                rows.append((label + tag, min(t), statistics.median(t), max(t), min(base)))
    print(
        f"lapsim start-up: wall time of a whole process, best of {repeat} "
        f"({os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the end)"
    )
    if versus:
        print(f"[versus]: with PYTHONPATH={versus}")
    print(
        f"{'command':50s} {'best s':>7s} {'median':>7s} {'worst':>7s} {'numpy':>7s} {'x numpy':>7s}"
    )
    for label, best, median, worst, base_best in rows:
        print(
            f"{label:50s} {best:7.3f} {median:7.3f} {worst:7.3f} {base_best:7.3f} "
            f"{best / base_best:7.2f}"
        )


def first_use() -> None:
    lapsim = lapsim_command()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba-cache"))
        print(f"first use with an empty numba cache ({env['NUMBA_CACHE_DIR']})")
        print(f"lapsim warmup: {wall([*lapsim, 'warmup'], env):.2f} s")
        print(f"{'fsg / fsae, --no-plots':24s} {'first s':>8s} {'warm s':>8s} {'diff':>8s}")
        for method in FIRST_USE_METHODS:
            argv = [
                *lapsim,
                "optimize",
                "--track",
                "fsg",
                "--car",
                "fsae",
                "--method",
                method,
                "--no-plots",
                "--out",
                str(Path(tmp) / method),
            ]
            first, warm = wall(argv, env), wall(argv, env)
            print(f"{method:24s} {first:8.2f} {warm:8.2f} {first - warm:8.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="timed runs per command")
    parser.add_argument(
        "--versus", metavar="SRC", help="also run each command with PYTHONPATH=SRC, alternating"
    )
    parser.add_argument(
        "--first-use",
        action="store_true",
        help="measure the first run of each method after a warm-up instead",
    )
    args = parser.parse_args()
    if args.first_use:
        first_use()
    else:
        startup(args.repeat, args.versus)


if __name__ == "__main__":
    main()
