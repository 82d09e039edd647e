#!/usr/bin/env python3
"""The scaling model of docs/scaling.md: a step's wall time on P ranks from the
measured split of a large case (`mpscast partition ... --steps 0 --json`: the halo
and the balance of the work at each P), the exchanges a step of a case with the
same settings makes (the same command with steps: its "exchanges"), and the
one-rank cost of a liquid row and of any other row a step (`mpscast bench`).
Prints strong scaling of the large case and weak scaling at a fixed size per rank,
for each network.

    python3 scripts/scaling_model.py LARGE.json RATES.json --liquid-cost S --other-cost S
"""
import argparse
import json
import math

# (name, latency s, bandwidth B/s): one message's cost is latency + bytes/bandwidth
NETWORKS = [
    ("InfiniBand HDR 100 Gb/s", 1.5e-6, 12.0e9),
    ("10 Gb Ethernet", 25e-6, 1.1e9),
]


def interpolate(table, p):
    """The measured PCG iterations at p ranks, linear in log2 P between the measured
    rank counts (and held beyond them)."""
    pts = sorted(table.items())
    if p <= pts[0][0]:
        return pts[0][1]
    for (p0, i0), (p1, i1) in zip(pts, pts[1:]):
        if p <= p1:
            t = (math.log2(p) - math.log2(p0)) / (math.log2(p1) - math.log2(p0))
            return i0 + t * (i1 - i0)
    return pts[-1][1]


def step_time(n, liquid, p, split, rates, cost, a, net, scheme):
    """(compute, communication) seconds of a step on p ranks; cost = (liquid row,
    other row) s a step. scheme: "local" (the multigrid on each rank's rows: the
    measured iterations) or "global" (one multigrid over all ranks: one rank's
    iterations, each with the hierarchy's own exchanges)."""
    _, alpha, beta = net
    own = n / p
    work = (liquid * cost[0] + (n - liquid) * cost[1]) / p
    halo_rows = split["halo_fraction_max"] * own
    its = a.iterations[1] if scheme == "global" else interpolate(a.iterations, p)
    grow = its / a.iterations[1]
    # a halo row is binned and searched, not updated: a share of a row's mean cost;
    # the solve's share of the step grows with its iterations
    compute = work * (1 + split["work_imbalance"]) * (1 + a.solve_share * (grow - 1))
    compute += a.halo_cost * halo_rows * work / own
    if p == 1:
        return compute, 0.0
    levels = math.ceil(math.log2(p))
    comm = 0.0
    for r in rates:
        times = r["per_step"]
        if r["what"] == "PCG search direction":
            times *= grow
            if scheme == "global":
                # each iteration's V-cycle: a halo refresh before and after the
                # smoothing on every level, and a gather of the coarsest level
                comm += times * (2 * a.levels * alpha * split["neighbours_max"]
                                 + 2 * levels * alpha)
        msg = alpha * split["neighbours_max"] + r["bytes_per_particle"] * halo_rows / beta
        comm += times * (msg + r["reductions"] * 2 * levels * alpha)
    return compute, comm


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("large", help="partition JSON of the large case (--steps 0)")
    ap.add_argument("rates", help="partition JSON of a case with steps (its exchanges)")
    ap.add_argument("--liquid-cost", type=float, required=True, help="s a liquid row costs a step")
    ap.add_argument("--other-cost", type=float, required=True, help="s any other row costs a step")
    ap.add_argument("--halo-cost", type=float, default=0.25,
                    help="a halo row's cost against an owned row's")
    ap.add_argument("--iterations", default="1:9.4,2:30.8,4:33.5,8:40.0,16:48.1,64:58.9,512:79.7",
                    help="PCG iterations a solve with the multigrid local to P blocks, P:its,...")
    ap.add_argument("--solve-share", type=float, default=0.28, help="the solve's share of a step")
    ap.add_argument("--levels", type=int, default=7, help="levels of a global multigrid")
    ap.add_argument("--dt", type=float, default=0.005, help="the step, s")
    ap.add_argument("--per-rank", type=float, default=1e5, help="weak scaling: particles a rank")
    a = ap.parse_args()
    a.iterations = {int(k): float(v) for k, v in (x.split(":") for x in a.iterations.split(","))}
    large = json.load(open(a.large))
    rates = json.load(open(a.rates))["exchanges"]
    n, liquid = large["particles"], large["liquid"]
    cost = (a.liquid_cost, a.other_cost)
    splits = {s["ranks"]: s for s in large["splits"] if s["method"] == "bisection"}
    one = {"work_imbalance": 0.0, "halo_fraction_max": 0.0, "neighbours_max": 0}
    splits.setdefault(1, one)
    # the largest halo a rank has, against its rows: k (N/P)^(-1/3), fitted from P ≥ 8
    pts = [(n / p, s["halo_fraction_max"]) for p, s in splits.items() if p >= 8]
    k = math.exp(sum(math.log(h) + math.log(m) / 3 for m, h in pts) / len(pts))
    print(f"{n} particles ({liquid} liquid), split by {large['split_by']}; "
          f"halo fit: largest halo/own = {k:.2f} (N/P)^(-1/3)")
    t1 = step_time(n, liquid, 1, one, rates, cost, a, NETWORKS[0], "global")[0]
    for net, scheme in [(n_, s_) for s_ in ("global", "local") for n_ in NETWORKS]:
        print(f"\n{net[0]} (latency {net[1] * 1e6:g} µs, {net[2] / 1e9:g} GB/s), {scheme} multigrid")
        print("strong scaling of the large case:")
        print(f"{'P':>5} {'compute s':>10} {'comm s':>8} {'step s':>8} {'speed-up':>9} {'eff.':>6} {'wall/sim s':>11}")
        for p in sorted(splits):
            c, m = step_time(n, liquid, p, splits[p], rates, cost, a, net, scheme)
            t = c + m
            print(f"{p:>5} {c:>10.4f} {m:>8.4f} {t:>8.4f} {t1 / t:>9.1f} {t1 / t / p:>6.2f} {t / a.dt:>11.1f}")
        print(f"weak scaling at {a.per_rank:g} particles a rank (halo from the fit, balance of the large case at the same P):")
        print(f"{'P':>5} {'N':>10} {'step s':>8} {'eff.':>6}")
        x = liquid / n
        base = a.per_rank * (x * cost[0] + (1 - x) * cost[1])
        for p in [1, 8, 64, 512]:
            s = dict(splits.get(p, one))
            s["halo_fraction_max"] = 0.0 if p == 1 else k * a.per_rank ** (-1 / 3)
            big = a.per_rank * p
            c, m = step_time(big, x * big, p, s, rates, cost, a, net, scheme)
            print(f"{p:>5} {a.per_rank * p:>10.3g} {c + m:>8.4f} {base / (c + m):>6.2f}")


if __name__ == "__main__":
    main()
