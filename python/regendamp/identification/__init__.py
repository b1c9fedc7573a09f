"""System identification (docs/identification.md): the plant fitted to logged movements
(`plant`), the damper circuit to circuit-test measurements (`circuit`), the estimates'
uncertainty (`estimates`), and the files `identify` writes (here)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..store import Store, jsonable
from .circuit import CIRCUIT_FIELDS, CircuitIdentification, identify_circuit
from .plant import PLANT_FIELDS, PlantIdentification, identify_plant

__all__ = [
    "CIRCUIT_FIELDS",
    "PLANT_FIELDS",
    "CircuitIdentification",
    "PlantIdentification",
    "identified_toml",
    "identify_circuit",
    "identify_plant",
    "save",
]


def identified_toml(values: dict[str, float], header: str) -> str:
    """A set-up file naming only `values` (dotted paths), grouped into their tables."""
    tables: dict[str, list[str]] = {}
    for path, v in values.items():
        section, _, key = path.rpartition(".")
        tables.setdefault(section, []).append(f"{key} = {float(v)!r}")
    lines = [f"# {line}" for line in header.splitlines()]
    for section, entries in tables.items():
        lines += ["", f"[{section}]", *entries]
    return "\n".join(lines) + "\n"


def _plant_series(r: PlantIdentification, movements: int = 4) -> list[dict[str, Any]]:
    """The fitted segments' predictions of the first movements, laid end to end in time."""
    from .. import _core
    from .plant import SIGNALS

    p = r.plot_data["problem"]
    x = r.plot_data["x"]
    npar = len(p.fields)
    dt = p.prior["task.dt"]
    out, seg, offset = [], 0, 0.0
    for i, m in enumerate(p.moves):
        s = p.setup_at(x[:npar], m.n_d)
        names = [c for c, _, _ in SIGNALS][: m.y.shape[1]]
        idx = [i_ for c, i_, _ in SIGNALS][: m.y.shape[1]]
        pred = []
        for a, b in m.segments:
            st = _core.segment_sensitivities(s, x[npar + 6 * seg : npar + 6 * seg + 6], m.u[a:b])["states"]
            last = b == m.segments[-1][1]
            pred.append(st[: b - a + (1 if last else 0)][:, idx])
            seg += 1
        if i < movements:
            n = len(m.y)
            out.append({"t": offset + dt * np.arange(n), "y": m.y, "pred": np.vstack(pred), "signals": names})
            offset += dt * n
    return out


def save(
    result: PlantIdentification | CircuitIdentification,
    out: Path | str,
    *,
    formats: tuple[str, ...] = ("png",),
) -> list[Path]:
    """identified.toml, identification.json and the fit figure into `out`, all or none
    (one store unit, `identify_plant` or `identify_circuit`, with its manifest)."""
    from ..plots import identification as figures

    s = result.summary
    unit = "identify_plant" if isinstance(result, PlantIdentification) else "identify_circuit"
    checksum = s.get("log_sha256") or s.get("table_sha256") or ""
    header = (
        f"regendamp {s['command']}: the fitted fields only (every other field keeps the prior's);\n"
        f"from {s.get('log') or s.get('table') or 'a frame'} (sha256 {checksum or 'n/a'}), seed {s['seed']}.\n"
        "Estimates, intervals and the undetermined parameters: identification.json."
    )
    toml = identified_toml(result.identified, header)
    text = json.dumps(s, indent=2, allow_nan=False, default=jsonable)
    store = Store(out)
    with store.writing():
        with store.transaction(
            unit,
            command=s["command"],
            key=checksum[:16] or "frame",
            run={"data_sha256": checksum} if checksum else {},
            setup=s["prior_setup"],
            seed=s["seed"],
        ) as tx:
            tx.text(toml, "identified.toml")
            tx.text(text, "identification.json")
            if isinstance(result, PlantIdentification):
                series = _plant_series(result)
                tx.figure(
                    "identification_fit",
                    formats,
                    lambda paths: figures.plant_fit_figure(series, paths, "identify plant"),
                )
            else:
                d = result.plot_data
                t = d["table"]
                tx.figure(
                    "identification_fit",
                    formats,
                    lambda paths: figures.circuit_fit_figure(
                        t["u"].to_numpy(float),
                        t["d_hat_mean"].to_numpy(float),
                        t["d_hat_std"].to_numpy(float),
                        d["fit"]["d"],
                        d["static"],
                        paths,
                    ),
                )
            names = tx.names()
    return [store.path(n) for n in names]
