"""``python -m lapsim.cli.figure_worker``: a process that draws figures sent on its input.

Started by :class:`lapsim.cli.figures.WorkerFigures`. It imports matplotlib at once, then
reads jobs (pickled ``(figure, path, *args)``, each prefixed by its length) until its input
ends, and answers each with the pickled outcome: ``None`` or the exception drawing raised.
Its own output goes to stderr; stdout carries only the answers. When its input ends it exits
at once, without the interpreter's teardown (a tenth of a second with matplotlib loaded).
"""

from __future__ import annotations

import os
import pickle
import sys


def serve() -> None:
    from lapsim.cli.figures import draw, receive, send

    answers = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # a stray print cannot break the answers
    jobs = os.fdopen(os.dup(sys.stdin.fileno()), "rb")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot

    from lapsim.report import plots

    plots.warm_up()  # fonts loaded and a first figure drawn while the command computes
    while (data := receive(jobs)) is not None:
        outcome: BaseException | None = None
        try:
            draw(*pickle.loads(data))
        except Exception as exc:
            outcome = exc
        try:
            reply = pickle.dumps(outcome)
        except Exception:
            reply = pickle.dumps(RuntimeError(f"drawing failed: {outcome!r}"))
        send(answers, reply)
    answers.close()
    os._exit(0)  # every figure is written and closed; skip the interpreter's slow teardown


if __name__ == "__main__":
    serve()
