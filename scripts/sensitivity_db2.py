"""d/b = 2, 10.5 m/s: sensitivity of the mean power to δ, N and the averaging window (the gap to the paper's 320.277 mW).

    python scripts/sensitivity_db2.py OUT   # writes OUT/db2_sensitivity.json (6 runs, cached in OUT/runs)
"""
import json, sys, time
from pathlib import Path
from aeroharvest import postflutter as pf

if __name__ == "__main__":
    out = Path(sys.argv[1]); (out / "runs").mkdir(parents=True, exist_ok=True)
    specs = [pf.RunSpec("bif", 2, 2.0, 10.5, 13700, 30, d, wake_chords=pf.FULL_WAKE_CHORDS) for d in (0.5, 1.0, 2.0)]
    specs += [pf.RunSpec("bif", 2, 2.0, 10.5, round(13700 * n / 30), n, 1.0, wake_chords=pf.FULL_WAKE_CHORDS) for n in (20, 40)]
    specs += [pf.RunSpec("bif", 2, 2.0, 10.5, 13700, 30, 1.0, wake_chords=None)]  # the whole wake (no 40-chord cutoff)
    t = time.time()
    recs = pf._run_specs(specs, out, None)
    from aeroharvest import analysis as an

    def last(rec, seconds):
        # the same run over a fixed late window, whole voltage cycles of its last `seconds`: how much the
        # detected window's start moves the power (power goes as V^2; the window test bounds amplitudes)
        ds = pf._load(rec)
        t1 = float(ds["time"].values[-1])
        return float(an.mean_power(ds, window=(t1 - seconds, t1)).per_harvester.mean()) * 1e3

    rows = [{"delta_over_dx": s.delta_over_dx, "panels": s.panels, "steps": s.steps, "status": r["classification"],
             "window_s": r["window"], "mean_power_mW": pf._nanmean(r["mean_power_W"]) * 1e3,
             "mean_power_last_4s_mW": last(r, 4.0), "mean_power_last_2s_mW": last(r, 2.0),
             "wake_chords": s.wake_chords, "pitch_amplitude_deg": pf._nanmean(r["pitch_amplitude_deg"])}
            for s, r in zip(specs, recs)]
    (out / "db2_sensitivity.json").write_text(json.dumps({"rows": rows, "wall_s": time.time() - t}, indent=1))
    print(json.dumps(rows, indent=1))
