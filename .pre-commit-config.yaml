# pre-commit hooks: the checks of `make lint` on each commit.
#
#   make dev                      # the project venv, with ruff and mypy at the lock's versions
#   pip install pre-commit        # once, anywhere (pipx, a venv of your own); not in the lock
#   pre-commit install            # in this clone: run the hooks before every `git commit`
#   pre-commit run --all-files    # or: run them now, on every file
#
# Every hook is local and runs the tool of the project venv (.venv/bin), so the versions are
# the ones requirements.lock pins and `make lint` and CI use, and pre-commit fetches nothing:
# no hook repository is cloned, no tool environment is built. Without .venv a hook fails with
# "Executable `.venv/bin/...` not found": run `make dev`.
#
# ruff format rewrites the staged files in place (then `git add` them and commit again). Until
# the tree has been formatted once as a whole, it reformats every Python file a commit touches.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy
        # the files and settings of [tool.mypy] in pyproject.toml (src/lapsim), as `make lint`;
        # run whole, not on the staged files, so that a change's effect on other modules shows
        entry: .venv/bin/mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
        require_serial: true
