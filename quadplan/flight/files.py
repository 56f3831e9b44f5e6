"""Writing flight results: flight.csv (Arrow's CSV writer, quadplan.tables) and metrics.json."""

from __future__ import annotations

from pathlib import Path

from ..outputs import final, json_text, staged
from .simulate import FlightResult


def write_flight(res: FlightResult, out: Path) -> list[Path]:
    """flight.csv and metrics.json under out, both or neither; returns the files written."""
    with staged(out) as tmp:
        res.write_csv(tmp / "flight.csv")
        meta = {**res.metrics, "vehicle": res.vehicle, "controller": res.controller, "gains": res.gains}
        (tmp / "metrics.json").write_text(json_text(meta))
    return final([out / "flight.csv", out / "metrics.json"], out)
