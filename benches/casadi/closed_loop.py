"""CasADi + Ipopt in the closed loop of the bench's like-for-like rows.

The OCP is recede's `paper::unicycle_quadratic(20)` through multiple
shooting, written again in CasADi: the unicycle
x' = (u1 + u2) cos th, y' = (u1 + u2) sin th, th' = u1 - u2 with
|u_i| <= 1; T = pi/2 on N = 20 intervals, one RK4 step per interval on the
state augmented with the running cost L = x^2 + y^2 + wrap(th)^2; the
terminal cost W = L(x_N) and the terminal set |x sin th - y cos th| <= 1e-6,
x cos th + y sin th <= 0. The controls are the decision variables of each
interval, the states x_1..x_N those of the nodes, x_0 a parameter.

The loop: delta = 0.1 s, 8 s from (1, 1, 0) and (2, -1, pi); each step
solves from the measured state, warm-started from the previous solution
shifted by delta (the control in force at each new interval's midpoint,
the last one repeated, states rolled out) and the previous multipliers;
the plan's controls over [t, t + delta) drive the plant (RK4, 1 ms steps)
whatever the solve's status. Ipopt runs with recede's options (tol and
constr_viol_tol 1e-8, bound_relax_factor 0, monotone mu; on the warm steps
warm_start_init_point with bound pushes 1e-9 and mu_init 1e-6), MUMPS,
the exact Hessian, and a wall-time limit of 0.5 delta (the bench's budget;
the first step, the controller's initialisation, has none). The step
time is the wall time of the solver call from Python, and beside it the
part CasADi reports for evaluating f, g and their derivatives
(`t_wall_nlp_*`): the rest is Ipopt's own work and MUMPS.

Prints Markdown table rows: median and p95 step time, solves not
converged, time to the 0.05 ball (angles wrapped), final |x|, the median
number of Ipopt iterations.

python3 benches/casadi/closed_loop.py   (needs `pip install casadi`)
"""

import math
import sys
import time

import casadi as ca

N = 20
T = math.pi / 2
H = T / N
DELTA = 0.1
DURATION = 8.0
BALL = 0.05
BUDGET = 0.5 * DELTA
PLANT_STEP = 1e-3
# recede's terminal equalities are the band |eq| <= 1e-6.
TERMINAL_TOLERANCE = 1e-6


def rhs(x, u):
    v = u[0] + u[1]
    return ca.vertcat(v * ca.cos(x[2]), v * ca.sin(x[2]), u[0] - u[1])


def wrap_sym(th):
    return ca.atan2(ca.sin(th), ca.cos(th))


def running(x):
    th = wrap_sym(x[2])
    return x[0] ** 2 + x[1] ** 2 + th ** 2


def interval():
    """One RK4 step on (x, q), q' = L: (x_k, u_k) -> (x_{k+1}, cost)."""
    x = ca.SX.sym("x", 3)
    u = ca.SX.sym("u", 2)

    def f(s):
        return ca.vertcat(rhs(s[:3], u), running(s[:3]))

    s = ca.vertcat(x, 0)
    k1 = f(s)
    k2 = f(s + H / 2 * k1)
    k3 = f(s + H / 2 * k2)
    k4 = f(s + H * k3)
    s1 = s + H / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, u], [s1[:3], s1[3]])


def build(wall_limit):
    F = interval()
    x0 = ca.MX.sym("x0", 3)
    us = [ca.MX.sym(f"u{k}", 2) for k in range(N)]
    xs = [ca.MX.sym(f"x{k + 1}", 3) for k in range(N)]
    cost, g, lbg, ubg = 0, [], [], []
    prev = x0
    for k in range(N):
        x1, q = F(prev, us[k])
        cost += q
        g.append(xs[k] - x1)
        lbg += [0.0] * 3
        ubg += [0.0] * 3
        prev = xs[k]
    xn = xs[-1]
    cost += running(xn)
    g.append(xn[0] * ca.sin(xn[2]) - xn[1] * ca.cos(xn[2]))
    lbg.append(-TERMINAL_TOLERANCE)
    ubg.append(TERMINAL_TOLERANCE)
    g.append(xn[0] * ca.cos(xn[2]) + xn[1] * ca.sin(xn[2]))
    lbg.append(-ca.inf)
    ubg.append(0.0)
    # Variables interval by interval: u_k then x_{k+1}.
    z = ca.vertcat(*[ca.vertcat(us[k], xs[k]) for k in range(N)])
    lbz, ubz = [], []
    for _ in range(N):
        lbz += [-1.0, -1.0, -ca.inf, -ca.inf, -ca.inf]
        ubz += [1.0, 1.0, ca.inf, ca.inf, ca.inf]
    nlp = {"x": z, "p": x0, "f": cost, "g": ca.vertcat(*g)}
    # recede's Ipopt options: tolerances, bounds as stated, and on a warm
    # step its warm-start pushes and initial barrier.
    opts = {
        "ipopt.tol": 1e-8,
        "ipopt.constr_viol_tol": 1e-8,
        "ipopt.bound_relax_factor": 0.0,
        "ipopt.mu_strategy": "monotone",
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        # The graph expanded to scalar operations (SX): CasADi's advice for
        # small NLPs, several times faster to evaluate than MX.
        "expand": True,
    }
    if wall_limit is not None:
        opts["ipopt.max_wall_time"] = wall_limit
        opts["ipopt.warm_start_init_point"] = "yes"
        opts["ipopt.warm_start_bound_push"] = 1e-9
        opts["ipopt.warm_start_mult_bound_push"] = 1e-9
        opts["ipopt.mu_init"] = 1e-6
    solver = ca.nlpsol("solver", "ipopt", nlp, opts)
    return solver, F, lbz, ubz, lbg, ubg


def rk4(x, u, h):
    def f(s):
        v = u[0] + u[1]
        return [v * math.cos(s[2]), v * math.sin(s[2]), u[0] - u[1]]

    k1 = f(x)
    k2 = f([x[i] + h / 2 * k1[i] for i in range(3)])
    k3 = f([x[i] + h / 2 * k2[i] for i in range(3)])
    k4 = f([x[i] + h * k3[i] for i in range(3)])
    return [x[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(3)]


def wrap(th):
    return math.atan2(math.sin(th), math.cos(th))


def norm(x):
    return math.sqrt(x[0] ** 2 + x[1] ** 2 + wrap(x[2]) ** 2)


def controls_of(z):
    return [[z[5 * k], z[5 * k + 1]] for k in range(N)]


def shifted(z, x0, F, delta):
    """The plan shifted by delta: controls at the new intervals' midpoints
    (the last repeated), states rolled out from x0 through the RK4 interval."""
    old = controls_of(z)
    new = []
    for j in range(N):
        k = min(int((delta + (j + 0.5) * H) // H), N - 1)
        new.append(old[k])
    out, x = [], x0
    for u in new:
        x1, _ = F(x, u)
        x = [float(v) for v in ca.vertsplit(x1)]
        out += u + x
    return out


def run(x0):
    # The first step is the controller's initialisation (no budget), as in
    # recede's runs; the others are limited to the budget.
    first, F, lbz, ubz, lbg, ubg = build(None)
    solver = build(BUDGET)[0]
    x = list(x0)
    # The first guess: zero controls, the state held.
    z = []
    for _ in range(N):
        z += [0.0, 0.0] + x
    lam_g, lam_x = None, None
    steps = round(DURATION / DELTA)
    step_ms, own_ms, iterations, not_converged, ball_at = [], [], [], 0, None
    for i in range(steps):
        t = i * DELTA
        if ball_at is None and norm(x) <= BALL:
            ball_at = t
        args = {"x0": z, "p": x, "lbx": lbz, "ubx": ubz, "lbg": lbg, "ubg": ubg}
        if lam_g is not None:
            args["lam_g0"] = lam_g
            args["lam_x0"] = lam_x
        nlpsol = first if i == 0 else solver
        start = time.perf_counter()
        sol = nlpsol(**args)
        elapsed = time.perf_counter() - start
        stats = nlpsol.stats()
        step_ms.append(1e3 * elapsed)
        own_ms.append(1e3 * sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_")))
        iterations.append(stats.get("iter_count", 0))
        if not stats.get("success", False):
            not_converged += 1
        zs = [float(v) for v in ca.vertsplit(sol["x"])]
        lam_g = sol["lam_g"]
        lam_x = sol["lam_x"]
        # The plan's controls over [t, t + delta) drive the plant.
        plan = controls_of(zs)
        tau = 0.0
        while tau < DELTA - 1e-12:
            k = min(int(tau // H), N - 1)
            h = min(PLANT_STEP, DELTA - tau)
            x = rk4(x, plan[k], h)
            tau += h
        z = shifted(zs, x, F, DELTA)
    return step_ms, own_ms, iterations, not_converged, steps, ball_at, norm(x)


def percentile(v, p):
    v = sorted(v)
    return v[round((len(v) - 1) * p)]


def main():
    print(
        "| tool | budget | x0 | median ms | p95 ms | of which evaluations ms (median) | not converged | 0.05 ball at | final ‖x‖ | Ipopt iterations (median) |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for x0 in ([1.0, 1.0, 0.0], [2.0, -1.0, math.pi]):
        ms, own, its, bad, steps, ball, final = run(x0)
        ball_text = "never" if ball is None else f"{ball:.1f} s"
        print(
            f"| CasADi {ca.__version__} + Ipopt (tol 1e-8) | 0.5 δ | ({x0[0]:g}, {x0[1]:g}, {x0[2]:.2f}) "
            f"| {percentile(ms, 0.5):.2f} | {percentile(ms, 0.95):.2f} | {percentile(own, 0.5):.2f} | {bad} / {steps} "
            f"| {ball_text} | {final:.1e} | {percentile(its, 0.5)} |"
        )


if __name__ == "__main__":
    sys.exit(main())
