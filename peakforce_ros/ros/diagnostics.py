"""diagnostic_msgs statuses: levels by name, KeyValue pairs from and to dicts."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

LEVEL_NAMES = {DiagnosticStatus.OK: "OK", DiagnosticStatus.WARN: "WARN", DiagnosticStatus.ERROR: "ERROR"}


def diagnostic_status(name: str, hardware_id: str, level: bytes, message: str, values: dict) -> DiagnosticStatus:
    """A DiagnosticStatus; ``values`` (name -> number or text) become KeyValue pairs (numbers with 6 significant digits)."""
    pairs = []
    for key, value in values.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        pairs.append(KeyValue(key=key, value=text))
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id, values=pairs)


def diagnostic_values(status: DiagnosticStatus) -> dict:
    """The KeyValue pairs of a DiagnosticStatus as a dict of strings."""
    return {pair.key: pair.value for pair in status.values}
