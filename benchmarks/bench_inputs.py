"""Benchmark: what loading input and refusing bad input cost.

Run from the repository root: ``.venv/bin/python benchmarks/bench_inputs.py``; add
``--corpus`` for the refused runs of the robustness corpus too (221 processes, one to two
minutes on 2 cores). Prints figures; asserts nothing.

These are the timing claims that were assertions of the default test suite (which now checks
only what the code does): each line gives the figure, the bound the test asserted, and a ratio
to a baseline measured in the same run, since the machines are noisy. Times are CPU time
(``time.process_time``; for a subprocess its user + system time from ``os.wait4``), which other
jobs on the machine change less than wall time, the best of several repeats.

- ``list_tracks()`` (every bundled track at its default step) and ``load_track("Monza",
  step=1.0)``; baseline: ``numpy.loadtxt`` of Monza's CSV file.
- ``load_vehicle("fsae")`` in a fresh process, and whether that imported pint; baseline:
  ``tomllib`` reading the same file in that process.
- The readers' early refusals: a track file over the size limit, a YAML alias bomb, 10,000
  identical cones (the corpus' files); baseline: reading the bundled FSG cone map.
- ``--corpus``: the CPU time of each refused ``python -m lapsim`` run (median and the largest,
  against the 2 s the corpus test asserted); baseline: ``python -m lapsim --version``.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # the corpus lives in tests/robustness

REPEATS = 5
#: What the corpus test asserted of each refused run's CPU time. [s]
CORPUS_CPU_CLAIM = 2.0


def cpu_best(fn, repeat: int = REPEATS) -> float:
    """The least CPU time of ``repeat`` calls of ``fn``. [s]"""
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        fn()
        best = min(best, time.process_time() - start)
    return best


def refused(fn) -> None:
    from lapsim.errors import LapsimError

    try:
        fn()
    except LapsimError:
        return
    raise RuntimeError("expected the input to be refused")


def shown(seconds: float) -> str:
    return f"{seconds * 1e3:.1f} ms" if seconds >= 1e-3 else f"{seconds * 1e6:.0f} us"


def report(what: str, cpu: float, bound: float | None, base: float, base_name: str) -> None:
    claim = f" (the test asserted < {bound:g} s)" if bound is not None else ""
    print(f"{what}: {shown(cpu)} CPU{claim}; {cpu / base:.3g}x {base_name} ({shown(base)})")


def loading() -> None:
    import numpy as np

    from lapsim.io.track_catalog import data_path, list_tracks, load_track

    monza = data_path("racetrack-database/tracks/Monza.csv")
    base = cpu_best(lambda: np.loadtxt(monza, delimiter=",", comments="#"))
    load_track("Monza", step=1.0)  # imports and caches out of the figures
    report(
        "list_tracks() (every bundled track)",
        cpu_best(list_tracks, 3),
        2.0,
        base,
        "loadtxt of Monza.csv",
    )
    report(
        "load_track('Monza', step=1.0)",
        cpu_best(lambda: load_track("Monza", step=1.0)),
        0.2,
        base,
        "loadtxt of Monza.csv",
    )


def vehicle_in_a_fresh_process() -> None:
    code = textwrap.dedent(
        """
        import sys, time, tomllib
        from importlib import resources
        import lapsim.io.vehicle_files as vf
        path = resources.files("lapsim").joinpath("data", "vehicles", "fsae.toml")
        start = time.process_time()
        tomllib.loads(path.read_text(encoding="utf-8"))
        base = time.process_time() - start
        start = time.process_time()
        vf.load_vehicle("fsae")
        print(time.process_time() - start, base, "pint" in sys.modules)
        """
    )
    runs = []
    for _ in range(REPEATS):
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        cpu, base, pint = out.stdout.split()
        runs.append((float(cpu), float(base), pint))
    cpu, base, pint = min(runs)
    report(
        f"load_vehicle('fsae') in a fresh process (pint imported: {pint})",
        cpu,
        0.2,
        base,
        "tomllib reading fsae.toml",
    )


def refusals(root: Path) -> None:
    from lapsim.io import cones, text, track_files
    from lapsim.io.track_catalog import data_path
    from tests.robustness import corpus

    wanted = {
        "fssim-alias-bomb",
        "eufs-20000-identical-cones",
        "eufs-5000-identical-cones-each-side",
    }
    chosen = corpus.write(root, [c for c in corpus.cases() if c.id in wanted])
    files = {c.id: root / c.files[0][0] for c in chosen}
    big = root / "big.csv"
    with big.open("wb") as fh:
        fh.truncate(text.MAX_TABLE_BYTES + 1)
    fsg = data_path("fsae-cones/amz-fssim/FSG.yaml")
    base = cpu_best(lambda: cones.read_fssim_yaml(fsg))
    name = "reading FSG.yaml"
    report(
        "a track file 1 byte over the size limit, refused",
        cpu_best(lambda: refused(lambda: track_files.read_text(big))),
        0.5,
        base,
        name,
    )
    bomb = files["fssim-alias-bomb"]
    report(
        "the YAML alias bomb of the corpus, refused",
        cpu_best(lambda: refused(lambda: cones.read_fssim_yaml(bomb))),
        0.5,
        base,
        name,
    )
    for case, what, bound in (
        ("eufs-5000-identical-cones-each-side", "10,000 identical cones, refused", 1.0),
        ("eufs-20000-identical-cones", "20,000 identical cones, refused", None),
    ):
        path = files[case]
        report(
            what,
            cpu_best(lambda path=path: refused(lambda: cones.read_cone_track(path))),
            bound,
            base,
            name,
        )


def child_cpu(argv: list[str], cwd: Path, env: dict[str, str]) -> float:
    """User + system CPU time of one ``python -m lapsim`` process. [s]"""
    proc = subprocess.Popen(
        [sys.executable, "-m", "lapsim", *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        stdin=subprocess.DEVNULL,
        cwd=cwd,
        env=env,
    )
    _, _, usage = os.wait4(proc.pid, 0)
    return usage.ru_utime + usage.ru_stime


def corpus_runs(root: Path) -> None:
    from tests.robustness import corpus
    from tests.robustness.test_cli_corpus import child_environment, run_case

    env = child_environment()
    chosen = corpus.write(root / "corpus")
    base = min(child_cpu(["--version"], root, env) for _ in range(REPEATS))
    cpu = {}
    for c in chosen:
        run = run_case(c, root / "corpus")
        cpu[c.id] = run.cpu
    worst = max(cpu, key=cpu.__getitem__)
    median = statistics.median(cpu.values())
    print(
        f"robustness corpus, {len(cpu)} refused runs: median {median * 1e3:.0f} ms CPU "
        f"({median / base:.1f}x `lapsim --version`, {base * 1e3:.0f} ms), largest "
        f"{cpu[worst] * 1e3:.0f} ms ({cpu[worst] / base:.1f}x) for {worst} (the test "
        f"asserted < {CORPUS_CPU_CLAIM:g} s each)"
    )
    slowest = sorted(cpu, key=cpu.__getitem__, reverse=True)[:5]
    print("  slowest: " + ", ".join(f"{i} {cpu[i] * 1e3:.0f} ms" for i in slowest))


def main(argv: list[str]) -> None:
    loading()
    vehicle_in_a_fresh_process()
    with tempfile.TemporaryDirectory() as tmp:
        refusals(Path(tmp) / "files")
        if "--corpus" in argv:
            corpus_runs(Path(tmp))


if __name__ == "__main__":
    main(sys.argv[1:])
