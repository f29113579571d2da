"""A short tune, then the tuned and the baseline trajectories in one figure (matplotlib, an
optional dependency: `pip install matplotlib`).

    python examples/plot_trajectory.py --generations 10 --out tuned.png
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import detune  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-circle")
    p.add_argument("--pop", type=int, default=30)
    p.add_argument("--generations", type=int, default=10)
    p.add_argument("--backend", default="auto")
    p.add_argument("--out", default="tuned.png")
    a = p.parse_args()
    sc = detune.Scenario(a.scenario)
    r = detune.tune(sc, pop=a.pop, generations=a.generations, backend=a.backend)
    runs = {
        f"tuned (J {r.J:.1f})": detune.simulate(sc, r.best_gains)["trajectory"],
        f"baseline (J {r.baseline['J']:.1f})": detune.simulate(sc)["trajectory"],
    }
    fig, (track, error, rudder) = plt.subplots(1, 3, figsize=(15, 4.5))
    for label, t in runs.items():
        track.plot(t["y_m"], t["x_m"], label=label)
        error.plot(t["t_s"], t["ye_m"], label=label)
        rudder.plot(t["t_s"], t["delta_deg"], label=label, linewidth=0.8)
    track.set(xlabel="east y [m]", ylabel="north x [m]", title=f"{sc.name}: track")
    track.set_aspect("equal")
    error.set(xlabel="t [s]", ylabel="cross-track error y_e [m]", title="cross-track error")
    rudder.set(xlabel="t [s]", ylabel="rudder δ [deg]", title="rudder")
    for ax in (track, error, rudder):
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"tuned gains {r.best_gains.tolist()}, J {r.J:.4f}; figure {a.out}")


if __name__ == "__main__":
    main()
