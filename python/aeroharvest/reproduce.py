"""Reproduce the paper's tables and figures (``aeroharvest reproduce table3|fig8``).

Each function writes its outputs under ``out`` and returns the rows it wrote, so tests and notebooks can
use the numbers directly.
"""

from __future__ import annotations

import csv
import math
import os
import time
from pathlib import Path

import numpy as np

from .flutter import DEFAULT_WAKE_CHORDS, flutter_speed
from .harvester import Harvester
from .layout import single, vertical

#: Table 3 of Roccia et al. (2020): panels → (U_F m/s, θ/h °/mm, V/h V/mm, P/h² mW/mm²).
TABLE3 = {
    10: (9.055, 0.565656, 4.682675, 0.219288),
    20: (9.352, 0.559435, 4.671655, 0.218240),
    30: (9.451, 0.557263, 4.667887, 0.217876),
    40: (9.5, 0.556163, 4.666002, 0.217666),
    50: (9.53, 0.555494, 4.664844, 0.217571),
    60: (9.55, 0.555044, 4.664059, 0.217509),
}
#: Erturk et al. (2010) as quoted in Table 3: analytical and experimental flutter speeds (m/s).
ERTURK_ANALYTICAL = 9.56
ERTURK_EXPERIMENTAL = 9.30
#: Figure 8 / §5.2: flutter speeds of two vertical harvesters (d/b → m/s) and the single-harvester reference.
FIG8_PAPER = {1.0: 7.78, 2.0: 9.00}
FIG8_REFERENCE = 9.451
#: d/b values of ``reproduce fig8`` (denser where the paper's curve bends, below d/b = 5).
FIG8_SPACINGS = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 6.0, 7.0, 8.0, 10.0, 12.0, 14.0,
                 16.0, 18.0, 20.0)


def _pct(ours: float, ref: float) -> float:
    return 100.0 * (ours - ref) / ref


def partial_csv(path: Path) -> Path:
    """Where the rows of an unfinished table go (``fig8.csv`` -> ``fig8.partial.csv``)."""
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def _write_csv(path: Path, rows: list[dict], final: bool = True) -> None:
    """The rows written whole and then moved into place, never a half-written file. Called after every
    row with ``final=False``: the rows so far go to :func:`partial_csv`, so a crash or Ctrl-C part-way
    keeps them, beside the last complete table and its figure, which stay a matching pair; the final
    call writes ``path`` and removes the partial file."""
    target = path if final else partial_csv(path)
    tmp = target.with_name(target.name + ".tmp")
    try:
        with tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            for r in rows:
                w.writerow({k: ("" if v is None else v) for k, v in r.items()})
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    if final:
        partial_csv(path).unlink(missing_ok=True)


def table3(out: str | Path = "out", panels=tuple(TABLE3), wake_chords: float = DEFAULT_WAKE_CHORDS,
           progress: bool = True) -> list[dict]:
    """Table 3 (convergence with the mesh): paper against the linear UVLM, plus the Theodorsen limit.

    Writes ``table3.md`` and ``table3.csv`` in ``out`` (and ``table3.partial.csv`` after each mesh, so a
    stop part-way keeps the meshes done; removed at the end). Returns one dict per row.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    h = Harvester.erturk2010()
    th = flutter_speed(single(h), method="theodorsen")
    rows: list[dict] = []
    for N in panels:
        t0 = time.perf_counter()
        r = flutter_speed(single(h), panels=int(N), wake_chords=wake_chords, speed_range=(6.0, 14.0), grid=9)
        paper = TABLE3.get(int(N), (math.nan,) * 4)
        ours = (r.speed, r.pitch_plunge[0], r.voltage_plunge[0], r.power_plunge[0])
        row = {"panels": int(N)}
        for name, p, o in zip(("speed", "pitch_plunge", "voltage_plunge", "power_plunge"), paper, ours):
            row[f"{name}_paper"] = p
            row[f"{name}_ours"] = o
            row[f"{name}_diff_pct"] = _pct(o, p)
        row["frequency_hz"] = r.frequency
        row["speed_vs_theodorsen_pct"] = _pct(r.speed, th.speed)
        row["wake_doubling_change_pct"] = 100.0 * r.diagnostics.get("wake_doubling_change", math.nan)
        row["seconds"] = time.perf_counter() - t0
        rows.append(row)
        _write_csv(out / "table3.csv", rows, final=False)  # each mesh as it is done: a stop keeps them
        if progress:
            print(f"N = {N}: {r.speed:.5f} m/s (paper {paper[0]}), {row['seconds']:.1f} s", flush=True)
    theo = {
        "panels": "Theodorsen",
        "speed_paper": None, "speed_ours": th.speed, "speed_diff_pct": None,
        "pitch_plunge_paper": None, "pitch_plunge_ours": th.pitch_plunge[0], "pitch_plunge_diff_pct": None,
        "voltage_plunge_paper": None, "voltage_plunge_ours": th.voltage_plunge[0], "voltage_plunge_diff_pct": None,
        "power_plunge_paper": None, "power_plunge_ours": th.power_plunge[0], "power_plunge_diff_pct": None,
        "frequency_hz": th.frequency, "speed_vs_theodorsen_pct": 0.0, "wake_doubling_change_pct": None,
        "seconds": None,
    }
    rows.append(theo)
    _write_csv(out / "table3.csv", rows)
    (out / "table3.md").write_text(_table3_markdown(rows, th.speed, wake_chords))
    return rows


def _table3_markdown(rows: list[dict], theodorsen: float, wake_chords: float) -> str:
    def f(x, fmt):
        return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)

    lines = [
        "# Table 3: flutter onset against the mesh (one Erturk harvester)",
        "",
        (f"Linear eigen-analysis of the UVLM step map (Δt = Δx/U∞, flat wake of {wake_chords:g} chords), "
         "against Roccia et al. (2020), Table 3. Differences in %."),
        "",
        ("| N | U_F paper (m/s) | U_F ours (m/s) | Δ % | θ/h paper (°/mm) | ours | Δ % | V/h paper (V/mm) | ours "
         "| Δ % | P/h² paper (mW/mm²) | ours | Δ % | f (Hz) | U_F vs Theodorsen % |"),
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['panels']} | {f(r['speed_paper'], '.3f')} | {f(r['speed_ours'], '.4f')} | "
            f"{f(r['speed_diff_pct'], '+.3f')} | {f(r['pitch_plunge_paper'], '.6f')} | "
            f"{f(r['pitch_plunge_ours'], '.6f')} | {f(r['pitch_plunge_diff_pct'], '+.3f')} | "
            f"{f(r['voltage_plunge_paper'], '.6f')} | {f(r['voltage_plunge_ours'], '.6f')} | "
            f"{f(r['voltage_plunge_diff_pct'], '+.3f')} | {f(r['power_plunge_paper'], '.6f')} | "
            f"{f(r['power_plunge_ours'], '.6f')} | {f(r['power_plunge_diff_pct'], '+.3f')} | "
            f"{f(r['frequency_hz'], '.4f')} | {f(r['speed_vs_theodorsen_pct'], '+.3f')} |"
        )
    lines += [
        "",
        (f"Theodorsen (exact C(k), a = −0.5, ρ = 1.225 kg/m³): {theodorsen:.4f} m/s. The UVLM flutter speed rises "
         "toward it as N grows (last column). Erturk et al. (2010): analytical "
         f"{ERTURK_ANALYTICAL} m/s, experimental {ERTURK_EXPERIMENTAL} m/s."),
    ]
    mesh = [r for r in rows if isinstance(r["panels"], int)]
    if len(mesh) >= 2:
        a, b = mesh[-2], mesh[-1]
        # the error is first order in 1/N: U(N) ≈ U∞ − c/N, so two meshes give U∞
        u_inf = (b["panels"] * b["speed_ours"] - a["panels"] * a["speed_ours"]) / (b["panels"] - a["panels"])
        lines.append(
            f"Richardson extrapolation of N = {a['panels']} and {b['panels']} (error ∝ 1/N): {u_inf:.4f} m/s, "
            f"{_pct(u_inf, theodorsen):+.3f} % from Theodorsen."
        )
    lines.append("")
    return "\n".join(lines)


def fig8(out: str | Path = "out", spacings=FIG8_SPACINGS, panels: int = 30,
         wake_chords: float = DEFAULT_WAKE_CHORDS, progress: bool = True) -> list[dict]:
    """Figure 8: flutter speed of two vertical harvesters against d/b, with the single-harvester line.

    Writes ``fig8.csv`` and ``fig8.png`` in ``out`` (and ``fig8.partial.csv`` after each spacing, so a
    stop part-way keeps the spacings done; removed at the end). Returns one dict per d/b (harvester 0 is the bottom one).
    The flutter speeds of the anti-phase (mirror-symmetric) and in-phase families of modes are solved
    separately; the array's flutter speed is the lower of the two.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    h = Harvester.erturk2010()
    ref = flutter_speed(single(h), panels=panels, wake_chords=wake_chords, speed_range=(6.0, 14.0), grid=9)
    rows: list[dict] = []
    for db in spacings:
        t0 = time.perf_counter()
        layout = vertical(h, 2, float(db) * h.b)
        # the two families of modes of a mirror-symmetric pair; the array flutters at the lower speed
        fam = {ph: flutter_speed(layout, panels=panels, wake_chords=wake_chords, speed_range=(5.0, 14.0),
                                 grid=10, convergence_check=False, mode_phase=ph)
               for ph in ("anti-phase", "in-phase")}
        found = [r for r in fam.values() if r.found]
        r = min(found, key=lambda x: x.speed) if found else fam["anti-phase"]
        rows.append({
            "d_over_b": float(db),
            "speed": r.speed,
            "critical_mode": r.diagnostics.get("mode_phase") if r.found else None,
            "speed_anti_phase": fam["anti-phase"].speed,
            "speed_in_phase": fam["in-phase"].speed,
            "frequency_hz": r.frequency,
            "pitch_plunge_deg_mm": r.pitch_plunge[0],
            "voltage_plunge_V_mm": r.voltage_plunge[0],
            "power_plunge_mW_mm2": r.power_plunge[0],
            "anti_phase_pitch_plunge_deg_mm": fam["anti-phase"].pitch_plunge[0],
            "anti_phase_voltage_plunge_V_mm": fam["anti-phase"].voltage_plunge[0],
            "anti_phase_power_plunge_mW_mm2": fam["anti-phase"].power_plunge[0],
            "speed_paper": FIG8_PAPER.get(float(db)),
            "single_speed": ref.speed,
            "seconds": time.perf_counter() - t0,
        })
        _write_csv(out / "fig8.csv", rows, final=False)  # each spacing as it is done: a stop keeps them
        if progress:
            def ms(u):
                return "none" if u is None else f"{u:.5f} m/s"

            print(f"d/b = {db:g}: {ms(r.speed)}, anti-phase {ms(fam['anti-phase'].speed)}, in-phase "
                  f"{ms(fam['in-phase'].speed)} ({rows[-1]['seconds']:.1f} s)", flush=True)
    _write_csv(out / "fig8.csv", rows)
    _fig8_plot(rows, ref.speed, panels, out / "fig8.png")
    return rows


def _fig8_plot(rows: list[dict], single_speed: float, panels: int, path: Path) -> None:
    from .plotting import (
        _figure,  # the Agg canvas, without pyplot (a caller's backend is left alone)
    )

    def col(name):
        return np.array([np.nan if r[name] is None else r[name] for r in rows])

    d = col("d_over_b")
    fig = _figure(figsize=(7.5, 4.8))
    ax = fig.add_subplot()
    ax.plot(d, col("speed"), "o-", color="C0", lw=2, label=f"two harvesters, linear UVLM (N = {panels})")
    ax.plot(d, col("speed_anti_phase"), "^--", color="C1", ms=4, lw=1, label="anti-phase (mirror-symmetric) modes")
    ax.plot(d, col("speed_in_phase"), "v--", color="C2", ms=4, lw=1, label="in-phase modes")
    ax.axhline(single_speed, color="k", ls="--", lw=1, label=f"single harvester, ours (N = {panels}): {single_speed:.3f} m/s")
    ax.axhline(FIG8_REFERENCE, color="gray", ls=":", lw=1, label=f"single harvester, paper (N = 30): {FIG8_REFERENCE} m/s")
    pd = sorted(FIG8_PAPER)
    ax.plot(pd, [FIG8_PAPER[k] for k in pd], "rs", ms=8, mfc="none", mew=2, label="paper (§5.2, N = 30)")
    ax.set_xlabel("vertical spacing d/b (-)")
    ax.set_ylabel("flutter speed $U_F$ (m/s)")
    ax.set_title("Figure 8: flutter speed of two vertical Erturk harvesters against spacing")
    ax.grid(True, alpha=0.3)
    lo = np.nanmin(col("speed"))
    # both families in view (the in-phase one, up to 10.8 m/s at small d/b, had been cut at 9.75)
    top = np.nanmax([np.nanmax(col("speed_anti_phase")), np.nanmax(col("speed_in_phase")), FIG8_REFERENCE])
    ax.set_ylim(lo - 0.3, top + 0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
