"""Writing flight results: flight.csv (Arrow's CSV writer, quadplan.tables) and metrics.json."""

from __future__ import annotations

import json
from pathlib import Path

from .simulate import FlightResult


def write_flight(res: FlightResult, out: Path) -> list[Path]:
    """flight.csv and metrics.json under out; returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    res.write_csv(out / "flight.csv")
    meta = {**res.metrics, "vehicle": res.vehicle, "controller": res.controller, "gains": res.gains}
    (out / "metrics.json").write_text(json.dumps(meta, indent=2, default=float) + "\n")
    return [out / "flight.csv", out / "metrics.json"]
