"""`python -m hitabc`: the command line, as the `hitabc` script runs it."""

from hitabc.cli import main

main()
