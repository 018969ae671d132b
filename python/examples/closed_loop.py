"""The unicycle from (1, 1, 0) in closed loop, driven from Python: the
controller's step on a numpy RK4 plant, plotted with matplotlib.

    python examples/closed_loop.py [out.png]
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import recede
from plant import distance, rk4


def main(out):
    ocp = recede.Ocp("unicycle", intervals=20)
    ctrl = recede.Controller(ocp, solver="sqp", budget=0.0)
    x, t = np.array([1.0, 1.0, 0.0]), 0.0
    ts, xs, us, vs = [], [], [], []
    while t < 8.0 and distance(x) > 0.05:
        step = ctrl.step(t, x)
        ts.append(t)
        xs.append(x.copy())
        us.append(step["control"])
        vs.append(step["record"]["value"])
        for duration, u in step["segments"]:
            for _ in range(4):
                x = rk4(x, u, duration / 4)
        t += ctrl.delta
    xs, us = np.array(xs), np.array(us)
    print(f"{len(ts)} steps, ball at t = {t:.1f} s, final state {np.round(x, 4)}")

    fig, ax = plt.subplots(1, 3, figsize=(12, 3.6))
    ax[0].plot(xs[:, 0], xs[:, 1], "o-", ms=3)
    ax[0].plot([0], [0], "k+", ms=12)
    ax[0].set(title="path in the plane", xlabel="x", ylabel="y", aspect="equal")
    ax[1].step(ts, us[:, 0], where="post", label="u1")
    ax[1].step(ts, us[:, 1], where="post", label="u2")
    ax[1].set(title="controls (first of each step)", xlabel="t [s]")
    ax[1].legend()
    ax[2].semilogy(ts, vs, "o-", ms=3)
    ax[2].set(title="value V(t_i)", xlabel="t [s]")
    fig.suptitle("recede from Python: unicycle (full-state design), SQP, δ = 0.1, N = 20")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "closed_loop.png")
