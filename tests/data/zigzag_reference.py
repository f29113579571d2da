"""Zig-zag reference numbers for the KVLCC2 (case A) tests: 10/10 and 20/20, starboard and port
first, computed with the project's reference implementation (reference/scripts/mmg_ref.py:
kvlcc2_full, self_propulsion_n, zigzag, zigzag_metrics) at 15.5 kn, 1.76 deg/s, RK4 dt = 0.05 s.

Usage: python3 zigzag_reference.py REFERENCE_SCRIPTS_DIR > zigzag_kvlcc2_reference.json
(needs numpy, for zigzag_metrics)."""
import json, math, sys

sys.path.insert(0, sys.argv[1])
import mmg_ref as M

s = M.kvlcc2_full()
u0 = 15.5 * 1852 / 3600
n = M.self_propulsion_n(s, u0)
dt, rate = 0.05, 1.76
out = {"ship": "kvlcc2_full (case A)", "u0_ms": u0, "n_rps": n, "dt_s": dt,
       "rudder_rate_degps": rate, "cases": {}}
for a in (10.0, 20.0):
    for first in (+1, -1):
        hist, switches = M.zigzag(s, u0, n, delta_deg=a, psi_deg=a, rate_deg=rate, dt=dt, first=first)
        m = M.zigzag_metrics(hist, switches, a, first=first)
        m = {k: float(v) for k, v in m.items()}
        m["switches_s"] = [float(t) for t in switches]
        out["cases"][f"{first * a:+.0f}/{a:.0f}"] = m
json.dump(out, sys.stdout, indent=1)
print()
