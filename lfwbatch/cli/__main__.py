"""``python -m lfwbatch.cli``: the same as the ``lfwbatch`` console script."""

from lfwbatch.cli import main

main()
