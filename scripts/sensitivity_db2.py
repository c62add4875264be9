"""d/b = 2, 10.5 m/s: sensitivity of the mean power to δ and N (explains the gap to the paper's 320.277 mW)."""
import json, sys, time
from pathlib import Path
from aeroharvest import postflutter as pf

if __name__ == "__main__":
    out = Path(sys.argv[1]); (out / "runs").mkdir(parents=True, exist_ok=True)
    specs = [pf.RunSpec("bif", 2, 2.0, 10.5, 13700, 30, d, wake_chords=pf.FULL_WAKE_CHORDS) for d in (0.5, 1.0, 2.0)]
    specs += [pf.RunSpec("bif", 2, 2.0, 10.5, round(13700 * n / 30), n, 1.0, wake_chords=pf.FULL_WAKE_CHORDS) for n in (20, 40)]
    t = time.time()
    recs = pf._run_specs(specs, out, None)
    rows = [{"delta_over_dx": s.delta_over_dx, "panels": s.panels, "steps": s.steps, "status": r["classification"],
             "mean_power_mW": pf._nanmean(r["mean_power_W"]) * 1e3, "pitch_amplitude_deg": pf._nanmean(r["pitch_amplitude_deg"])}
            for s, r in zip(specs, recs)]
    (out / "db2_sensitivity.json").write_text(json.dumps({"rows": rows, "wall_s": time.time() - t}, indent=1))
    print(json.dumps(rows, indent=1))
