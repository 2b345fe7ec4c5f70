"""``python -m encircle.experiments``: the ``sweep`` and ``report`` commands on their own."""

from __future__ import annotations

from encircle.cli.experiments import main

if __name__ == "__main__":
    raise SystemExit(main())
