"""Benchmarks: each prints figures with the load average and asserts nothing."""


def described(doc: str | None) -> str:
    """A module docstring's first paragraph on one line, for argparse's description: its first
    line alone would cut a sentence that wraps."""
    return " ".join((doc or "").split("\n\n")[0].split())
