"""The ``pcassoc`` command (placeholder until the CLI lands)."""


def main() -> None:
    raise SystemExit("pcassoc: CLI not ready yet")
