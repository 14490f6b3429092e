"""Throughput of bindelta.geometry's batched SO(3) maps against scipy in the same run.

    .venv/bin/python benchmarks/geometry_bench.py [--n 200000]

Baselines: scipy.spatial.transform.Rotation (from_rotvec/as_matrix, from_matrix/as_rotvec)
and, for the metric, the per-matrix scipy.linalg.logm that an evaluation script
would otherwise loop over. Prints rotations per second and the ratio ours / baseline.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import write_results  # noqa: E402

from bindelta import geometry as g


def rate(fn, n, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n / best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200_000)
    args = ap.parse_args()
    t_start = time.perf_counter()
    n = args.n
    rng = np.random.default_rng(0)
    R1 = Rotation.random(n, random_state=1).as_matrix()
    R2 = Rotation.random(n, random_state=2).as_matrix()
    y = Rotation.from_matrix(R1).as_rotvec()
    rows = [
        ("so3_exp (numpy f64)", rate(lambda: g.so3_exp(y), n), "scipy from_rotvec().as_matrix()",
         rate(lambda: Rotation.from_rotvec(y).as_matrix(), n)),
        ("so3_log (numpy f64)", rate(lambda: g.so3_log(R1), n), "scipy from_matrix().as_rotvec()",
         rate(lambda: Rotation.from_matrix(R1).as_rotvec(), n)),
    ]
    m = min(n, 2000)
    logm_rate = rate(lambda: [np.linalg.norm(scipy.linalg.logm(a.T @ b), "fro") for a, b in zip(R1[:m], R2[:m])], m, 1)
    rows.append(("geodesic_distance (numpy)", rate(lambda: g.geodesic_distance(R1, R2), n),
                 "scipy.linalg.logm per pair", logm_rate))
    try:
        import torch

        T1, T2 = torch.from_numpy(R1).float(), torch.from_numpy(R2).float()
        rows.append(("geodesic_distance (torch f32)", rate(lambda: g.geodesic_distance(T1, T2), n),
                     "scipy.linalg.logm per pair", logm_rate))
    except ImportError:
        pass
    del rng
    print(f"{'ours':<32}{'rot/s':>14}   {'baseline':<34}{'rot/s':>14}{'ratio':>12}")
    for name, ours, base_name, base in rows:
        print(f"{name:<32}{ours:>14,.0f}   {base_name:<34}{base:>14,.0f} {ours / base:>11.2f}x")
    write_results("geometry_bench",
                  {name: {"rotations_per_second": round(ours), "baseline": base_name,
                          "baseline_rotations_per_second": round(base), "ratio": round(ours / base, 2)}
                   for name, ours, base_name, base in rows} | {"n": n},
                  [(name, round(ours), base_name, round(base), round(ours / base, 2)) for name, ours, base_name, base in rows],
                  ("ours", "rotations/s", "baseline", "rotations/s", "ratio"), time.perf_counter() - t_start)


if __name__ == "__main__":
    main()
