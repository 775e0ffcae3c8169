"""`python -m alignadv` is the `alignadv` command."""

from alignadv.cli import main

main()
