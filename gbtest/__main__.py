"""``python -m gbtest``: the command line, as the ``gbtest`` script runs it."""

from gbtest.cli import main

main()
