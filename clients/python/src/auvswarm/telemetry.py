"""Telemetry (the server's ``VehicleState`` rows, fetched as ``telemetry.csv``) turned into
columns of numpy arrays, or a pandas frame with the columns of ``telemetry.csv``."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

#: Six-channel float fields, earth frame for ``eta``, ``x2_hat``, ``dl_*``, ``z1`` and the
#: bounds, body frame for ``v``, ``u`` and the commands; ``null`` (does not apply) becomes NaN.
VEC6_FIELDS = (
    "eta", "v", "x2_hat", "dl_true", "dl_hat", "z1", "rho", "lower", "upper", "s", "u",
    "tau_cmd", "tau_act",
)
#: Three-channel float fields (NED, m or m/s); ``null`` becomes NaN.
VEC3_FIELDS = ("slot", "vc")
#: Per-channel flags.
FLAG6_FIELDS = ("saturated", "triggered")
#: Per-row flags.
FLAG_FIELDS = ("bound_violation", "comm", "active", "faulted")

#: The ``telemetry.csv`` column names of each field, in the CSV's order.
CSV_COLUMNS: dict[str, list[str]] = {
    "t": ["t"],
    "vehicle": ["vehicle"],
    "eta": ["x", "y", "z", "phi", "theta", "psi"],
    "v": ["u", "v", "w", "p", "q", "r"],
    **{f: [f"{f}_{k}" for k in range(1, 7)] for f in (
        "x2_hat", "dl_true", "dl_hat", "z1", "rho", "lower", "upper", "s")},
    "u": [f"u_cmd_{k}" for k in range(1, 7)],
    "tau_cmd": [f"tau_cmd_{k}" for k in range(1, 7)],
    "tau_act": [f"tau_act_{k}" for k in range(1, 7)],
    "triggered": [f"trig_{k}" for k in range(1, 7)],
    "parent": ["parent"],
    "active": ["active"],
    "vc": ["vc_n", "vc_e", "vc_d"],
    "bound_violation": ["bound_violation"],
    "comm": ["comm"],
    "faulted": ["faulted"],
    "slot": ["slot_n", "slot_e", "slot_d"],
    "saturated": [f"sat_{k}" for k in range(1, 7)],
    # Over the acoustic channel, the age of the parent message the command used, s; NaN on
    # the ideal channel and out of formation.
    "message_age_s": ["message_age_s"],
}


def from_csv(data: bytes) -> dict[str, np.ndarray]:
    """The server's ``telemetry.csv`` bytes as columns: ``t`` (n,), ``vehicle`` (n,), each
    vector field (n, 6) or (n, 3) float64 (NaN where the server has no value), flags bool,
    ``parent`` int64 with -1 where the follower is out of the tree.

    The CSV carries every bit (shortest round-trip form) and parses several times faster
    than the JSON rows; numpy's parser rounds correctly, so the arrays are the server's
    numbers exactly."""
    header, _, body = data.partition(b"\n")
    index = {name: i for i, name in enumerate(header.decode().strip().split(","))}
    missing = [c for cols in CSV_COLUMNS.values() for c in cols if c not in index]
    if missing:
        raise ValueError(f"telemetry CSV without the columns {missing}")
    if body.strip():
        # An empty cell is a value that does not apply: NaN. Twice, for runs of empty cells.
        filled = body.replace(b",,", b",nan,").replace(b",,", b",nan,")
        filled = filled.replace(b",\n", b",nan\n")
        if filled.endswith(b","):
            filled += b"nan"
        matrix = np.loadtxt(io.BytesIO(filled), delimiter=",", dtype=np.float64, ndmin=2)
    else:
        matrix = np.empty((0, len(index)))
    out: dict[str, np.ndarray] = {}
    for field, names in CSV_COLUMNS.items():
        block = matrix[:, [index[n] for n in names]]
        if len(names) == 1:
            block = block[:, 0]
        if field in FLAG6_FIELDS or field in FLAG_FIELDS:
            out[field] = block != 0.0
        elif field == "vehicle":
            out[field] = block.astype(np.int64)
        elif field == "parent":
            out[field] = np.where(np.isnan(block), -1, block).astype(np.int64)
        else:
            out[field] = np.ascontiguousarray(block)
    return out


def frame(cols: dict[str, np.ndarray]) -> Any:
    """The columns as a pandas ``DataFrame`` named like ``telemetry.csv`` (``x``, ``z1_3``,
    ``tau_act_6``, ...); ``parent`` is a nullable integer (``<NA>`` out of the tree)."""
    try:
        import pandas as pd
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "telemetry(..., frame=True) needs pandas: pip install 'auvswarm[pandas]'") from exc
    data: dict[str, Any] = {}
    for field, names in CSV_COLUMNS.items():
        values = cols[field]
        if field == "parent":
            data["parent"] = pd.array(
                [pd.NA if p < 0 else int(p) for p in values], dtype="Int64")
        elif values.ndim == 1:
            data[names[0]] = values
        else:
            for k, name in enumerate(names):
                data[name] = values[:, k]
    return pd.DataFrame(data)
