"""Export episodes to the formats robotics tools open: MCAP (Foxglove) and Rerun.

``to_mcap(episode, path)`` (:mod:`encircle.export.mcap`) writes Foxglove's JSON message
schemas into an MCAP file; ``to_rerun(episode, path)`` (:mod:`encircle.export.rerun`) logs
to a Rerun ``.rrd`` recording. Both read a recorded :class:`~encircle.Episode` only, put
step ``t`` at ``t`` seconds / step ``t`` (``dt = 1 s``), and need an optional extra
(``pip install "encircle[mcap]"`` / ``"encircle[rerun]"``): without it they raise
:class:`~encircle.errors.EncoderUnavailableError`. Importing this package imports neither
library.
"""

from __future__ import annotations

from encircle.export.mcap import to_mcap
from encircle.export.rerun import to_rerun

__all__ = ["to_mcap", "to_rerun"]
