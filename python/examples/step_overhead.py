"""What the binding costs per controller step: the wall time of
`Controller.step` called from Python against the step's own time measured
inside Rust (`record["step_ms"]`), over closed loops of the quadratic
unicycle (SQP, N = 20, δ = 0.1) from (1, 1, 0) and (2, −1, π).

    python examples/step_overhead.py [--repeat K]
"""

import argparse
import math
import statistics
import time

import numpy as np

import recede
from plant import rk4


def loop(x0, solver):
    ocp = recede.Ocp("unicycle", design="quadratic", intervals=20)
    ctrl = recede.Controller(ocp, solver=solver, budget=0.0)
    x, t = np.array(x0), 0.0
    wall, inside = [], []
    for _ in range(80):
        t0 = time.perf_counter()
        step = ctrl.step(t, x)
        wall.append((time.perf_counter() - t0) * 1e3)
        inside.append(step["record"]["step_ms"])
        for duration, u in step["segments"]:
            x = rk4(x, u, duration)
        t += ctrl.delta
    # The first step is the cold solve; the loop's steps are the rest.
    return wall[1:], inside[1:]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--solver", default="sqp")
    a = p.parse_args()
    wall, inside = [], []
    for _ in range(a.repeat):
        for x0 in ([1.0, 1.0, 0.0], [2.0, -1.0, math.pi]):
            w, i = loop(x0, a.solver)
            wall += w
            inside += i
    over = [w - i for w, i in zip(wall, inside)]
    med = statistics.median
    print(f"{a.solver}: {len(wall)} warm steps")
    print(f"  step from Python (wall)   median {med(wall):.3f} ms")
    print(f"  step inside Rust          median {med(inside):.3f} ms")
    print(f"  binding overhead          median {med(over) * 1e3:.0f} µs, "
          f"p90 {sorted(over)[int(0.9 * len(over))] * 1e3:.0f} µs")


if __name__ == "__main__":
    main()
