"""``python -m lapsim``: the same command line as the ``lapsim`` script."""

if __name__ == "__main__":
    from lapsim.cli import script

    script()
