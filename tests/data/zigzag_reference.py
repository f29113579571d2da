"""Zig-zag reference numbers for the KVLCC2 (case A) tests: 10/10 and 20/20, starboard and port
first, computed with the project's reference implementation (tests/data/scripts/mmg_ref.py:
kvlcc2_full, self_propulsion_n, zigzag, zigzag_metrics) at 15.5 kn, 1.76 deg/s, RK4 dt = 0.05 s.

Usage, from the repository root (needs numpy, for zigzag_metrics):

    python3 tests/data/zigzag_reference.py > tests/data/zigzag_kvlcc2_reference.json

mmg_ref.py is imported from the scripts/ folder next to this file; an optional first argument
names another folder that holds an mmg_ref.py."""
import json, math, os, sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "scripts"))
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
