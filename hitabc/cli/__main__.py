"""`python -m hitabc.cli`: the console script."""

from hitabc.cli.app import main

main()
