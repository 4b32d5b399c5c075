"""``python -m pcassoc`` runs the command line."""

from .cli import main

main()
