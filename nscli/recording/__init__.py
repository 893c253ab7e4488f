"""Exporters of a finished run: rerun recordings (``.rrd``) and MCAP logs (``.mcap``).

Both read :class:`~nscli.recording.data.RunData` after the control loop; nothing here
runs inside it.
"""

from .data import Level, RunData

RERUN_FILE = "recording.rrd"
MCAP_FILE = "log.mcap"
COMPARE_RERUN_FILE = "comparison.rrd"

__all__ = ["COMPARE_RERUN_FILE", "Level", "MCAP_FILE", "RERUN_FILE", "RunData"]
