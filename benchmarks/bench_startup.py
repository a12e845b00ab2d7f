"""Benchmark: how long a ``lapsim`` process takes in all, start-up included.

Run with ``make bench`` (or ``python benchmarks/bench_startup.py``). Prints tables; asserts
nothing. Every figure is the wall time of a whole process (``subprocess.run``), the best of
``--repeat`` runs after one untimed run (which fills the disk cache, the numba cache and the
listings of ``tracks`` and ``cars``), with the median beside it. The machine is noisy, so
each command's runs alternate with runs of the floors it is compared with, measured over the
same stretch, and the processor time each process used is printed beside its wall time (on a
loaded machine the processor time of a one-thread command is close to its wall time on an
idle one):

- ``python -c pass``: the interpreter alone;
- the numba floor: a process that imports numba and calls one cached ``@njit`` function
  (numba's import and its target's set-up, with SciPy's BLAS check): every command that runs
  a kernel pays it;
- the matplotlib floor: ``import matplotlib.pyplot`` (Agg); the figures are drawn by a worker
  process started with the command (:mod:`lapsim.cli.figures`), so that import overlaps the
  computation.

Targets (issue 18): a command that runs no kernel (``--version``, ``--help`` of a command,
``tracks``, ``cars``, ``cars --show``, a usage error) under 0.3 s; a kernel command
(``simulate`` Monza / STI, with and without plots) under 0.25 s above the numba floor.

``--versus SRC`` also runs every lapsim command with ``PYTHONPATH=SRC`` (the ``src`` folder
of another checkout, e.g. the commit before a change), alternating with this one, and prints
both.

``--first-use`` measures what a user's first runs cost instead: ``lapsim warmup`` from an
empty numba cache (a fresh ``NUMBA_CACHE_DIR``), its processor time beside its wall time, and
then each method twice on ``fsg`` with ``fsae`` (the first run and a warm run).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SIMULATE = ["simulate", "--track", "Monza", "--car", "subaru-wrx-sti-2010"]
FIRST_USE_METHODS = ("centerline", "shortest", "mincurv", "gates", "mintime")
#: Seconds a command that runs no kernel may take, and a kernel command above the numba floor.
QUICK_TARGET, KERNEL_TARGET = 0.3, 0.25


def lapsim_command() -> list[str]:
    """The ``lapsim`` script beside this interpreter (what a user runs), else ``-m lapsim``."""
    script = Path(sys.executable).with_name("lapsim")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "lapsim"]


#: The least a process that runs numba-compiled code from numba's cache takes.
NUMBA_FLOOR = """from numba import njit


@njit(cache=True)
def one(x):
    return x + 1.0


one(1.0)
"""


def floors(out: Path) -> dict[str, list[str]]:
    floor = out / "numba_floor.py"
    floor.write_text(NUMBA_FLOOR, encoding="utf-8")
    return {
        "python": [sys.executable, "-c", "pass"],
        "numba": [sys.executable, str(floor)],
        "matplotlib": [
            sys.executable,
            "-c",
            "import matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot",
        ],
    }


def quick_cases(lapsim: list[str]) -> list[tuple[str, list[str]]]:
    """Commands that run no kernel (each must end with exit code 0 or 2)."""
    return [
        ("lapsim --version", [*lapsim, "--version"]),
        ("lapsim --help", [*lapsim, "--help"]),
        ("lapsim simulate --help", [*lapsim, "simulate", "--help"]),
        ("lapsim setup springs --help", [*lapsim, "setup", "springs", "--help"]),
        ("lapsim tracks", [*lapsim, "tracks"]),
        ("lapsim cars", [*lapsim, "cars"]),
        ("lapsim cars --show subaru-wrx-sti-2010", [*lapsim, "cars", "--show", SIMULATE[4]]),
        ("usage error: --step-m abc", [*lapsim, *SIMULATE, "--out", "o", "--step-m", "abc"]),
        (
            "usage error: unknown track",
            [*lapsim, "simulate", "--track", "Monzza", "--car", "fsae", "--out", "o"],
        ),
        ("usage error: --method bogus", [*lapsim, "optimize", *SIMULATE[1:], "-o", "o", "-m", "x"]),
    ]


def kernel_cases(lapsim: list[str], out: Path) -> list[tuple[str, list[str]]]:
    return [
        (
            "simulate Monza STI --no-plots",
            [*lapsim, *SIMULATE, "--out", str(out / "s1"), "--no-plots"],
        ),
        ("simulate Monza STI (plots)", [*lapsim, *SIMULATE, "--out", str(out / "s2")]),
    ]


def run(argv: list[str], env: dict[str, str] | None = None, codes=(0,)) -> tuple[float, float]:
    """Wall time of one process and the processor time it (and the processes it waited for)
    used; raises if it ends with another exit code. [s]"""
    cpu = _children_cpu()
    started = time.perf_counter()
    res = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=tempfile.gettempdir())
    elapsed = time.perf_counter() - started
    if res.returncode not in codes:
        raise RuntimeError(f"{' '.join(argv)} exited {res.returncode}: {res.stderr.strip()}")
    return elapsed, _children_cpu() - cpu


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def wall(argv: list[str], env: dict[str, str] | None = None, codes=(0,)) -> float:
    """Wall time of one process. [s]"""
    return run(argv, env, codes)[0]


def timed(argv, envs: dict[str, dict | None], floor: list[str], repeat: int, codes=(0,)):
    """Best wall time, median wall time and best processor time of ``argv`` in each
    environment, and the best wall and processor times of ``floor``, each run alternating
    with the others. [s]"""
    for env in envs.values():
        run(argv, env, codes)  # untimed: fills the caches
    runs: dict[str, list[tuple[float, float]]] = {tag: [] for tag in envs}
    base: list[tuple[float, float]] = []
    for _ in range(repeat):
        base.append(run(floor))
        for tag, env in envs.items():
            runs[tag].append(run(argv, env, codes))
    results = {
        tag: (min(w for w, _ in t), statistics.median(w for w, _ in t), min(c for _, c in t))
        for tag, t in runs.items()
    }
    return results, (min(w for w, _ in base), min(c for _, c in base))


def _table(title, cases, envs, floor, floor_name, target, repeat, codes=(0,)) -> None:
    print(f"\n{title}")
    print(
        f"{'command':46s} {'best s':>7s} {'median':>7s} {'- ' + floor_name:>9s} {'cpu s':>6s} "
        f"{'- ' + floor_name:>9s} {'target':>7s}"
    )
    for label, argv in cases:
        results, (base, base_cpu) = timed(argv, envs, floor, repeat, codes)
        for tag, (best, median, cpu) in results.items():
            excess = best - base
            shown = excess if floor_name == "numba" else best
            ok = "ok" if shown < target else "OVER"
            print(
                f"{label + tag:46s} {best:7.3f} {median:7.3f} {excess:9.3f} {cpu:6.3f} "
                f"{cpu - base_cpu:9.3f} {ok:>7s}"
            )


def startup(repeat: int, versus: str | None) -> None:
    lapsim = lapsim_command()
    envs: dict[str, dict | None] = {"": None}
    if versus:
        envs[" [versus]"] = dict(os.environ, PYTHONPATH=versus)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        floor = floors(out)
        print(
            f"lapsim start-up: wall time of a whole process, best of {repeat} ({os.cpu_count()} "
            f"CPUs, load average {os.getloadavg()[0]:.2f} at the start)"
        )
        if versus:
            print(f"[versus]: with PYTHONPATH={versus}")
        for name, argv in floor.items():
            wall(argv)  # untimed (the numba floor compiles its function once)
            print(f"  floor {name:12s} {min(wall(argv) for _ in range(repeat)):6.3f} s")
        _table(
            f"commands that run no kernel (target: under {QUICK_TARGET} s)",
            quick_cases(lapsim),
            envs,
            floor["python"],
            "python",
            QUICK_TARGET,
            repeat,
            codes=(0, 2),
        )
        _table(
            f"kernel commands (target: under {KERNEL_TARGET} s above the numba floor)",
            kernel_cases(lapsim, out),
            envs,
            floor["numba"],
            "numba",
            KERNEL_TARGET,
            repeat,
        )
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")


def first_use() -> None:
    lapsim = lapsim_command()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba-cache"))
        print(
            f"first use with an empty numba cache ({os.cpu_count()} CPUs, load average "
            f"{os.getloadavg()[0]:.2f})"
        )
        cpu = _children_cpu()
        seconds = wall([*lapsim, "warmup"], env)
        print(f"lapsim warmup: {seconds:.1f} s wall, {_children_cpu() - cpu:.1f} s of processor")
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
            first = wall(argv, env)
            warm = wall([*argv[:-1], str(Path(tmp) / f"{method}-2")], env)
            print(f"{method:24s} {first:8.2f} {warm:8.2f} {first - warm:8.2f}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="timed runs per command")
    parser.add_argument(
        "--versus", metavar="SRC", help="also run each command with PYTHONPATH=SRC, alternating"
    )
    parser.add_argument(
        "--first-use",
        action="store_true",
        help="measure the warm-up and the first run of each method instead",
    )
    args = parser.parse_args()
    if args.first_use:
        first_use()
    else:
        startup(args.repeat, args.versus)


if __name__ == "__main__":
    main()
