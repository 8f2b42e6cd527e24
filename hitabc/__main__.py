"""`python -m hitabc`: the command line, as the `hitabc` script runs it."""

from .cli import main

main()
