"""``python -m lapsim.cli``: the same command line as the ``lapsim`` script."""

if __name__ == "__main__":
    from lapsim.cli.entry import script

    script()
