"""Terms for many states at once: Pinocchio's ModelPool and rneaInParallel against a loop.

``python -m benchmarks.batch [--states N] [--threads T]`` evaluates the same two terms,
Hbar and Cbar nu + Gbar, at N random states of the paper robot, two ways:

- loop: ``crba`` and ``nonLinearEffects`` state by state, projected by S (the strongest loop a
  user could write for these terms);
- batched: ``rneaInParallel`` over a ``ModelPool``: ``h = S^T rnea(q, S nu, 0)``,
  ``G = rnea(q, 0, 0)`` and the columns ``Hbar e_j = S^T (rnea(q, 0, S e_j) - G)``.

It reports states per second of each and checks that both give the same numbers. (Pinocchio
has no parallel frame Jacobian, so J stays out of both.)
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

import wmm
from wmm import paper


def random_states(robot: wmm.MobileManipulator, count: int, seed: int = 11):
    rng = np.random.default_rng(seed)
    qp = np.column_stack((rng.uniform(-2, 2, (count, 2)), rng.uniform(-np.pi, np.pi, (count, 3)),
                          rng.uniform(0.5, 2.3, count)))
    Q = np.array([paper.q_from_paper(robot, row) for row in qp])
    NU = rng.uniform(-2, 2, (count, robot.nu_size))
    return Q, NU


def loop_terms(robot: wmm.MobileManipulator, Q: np.ndarray, NU: np.ndarray):
    """Hbar and h state by state: crba and nonLinearEffects, projected by S."""
    n = robot.nu_size
    H, h = np.empty((len(Q), n, n)), np.empty((len(Q), n))
    model, data = robot.model, robot.model.createData()
    S, ST = robot.S_matrix, robot.ST_matrix
    crba, nle = pin.crba, pin.nonLinearEffects
    for k in range(len(Q)):
        q = Q[k]
        H[k] = ST.dot(crba(model, data, q).dot(S))
        h[k] = ST.dot(nle(model, data, q, S.dot(NU[k])))
    return H, h


def batched_terms(robot: wmm.MobileManipulator, Q: np.ndarray, NU: np.ndarray, threads: int,
                  pool: pin.ModelPool):
    """Hbar and h from rneaInParallel; columns of Q are states (Pinocchio's batch layout)."""
    S = robot.S()
    q = np.asfortranarray(Q.T)
    count, nv, n = Q.shape[0], robot.nv, robot.nu_size
    zeros = np.zeros((nv, count), order="F")
    h = S.T @ pin.rneaInParallel(threads, pool, q, np.asfortranarray(S @ NU.T), zeros)
    gravity = pin.rneaInParallel(threads, pool, q, zeros, zeros)
    H = np.empty((n, n, count))
    for j in range(n):
        a = np.asfortranarray(np.repeat(S[:, j:j + 1], count, axis=1))
        H[:, j, :] = S.T @ (pin.rneaInParallel(threads, pool, q, zeros, a) - gravity)
    return np.moveaxis(H, 2, 0), h.T


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.batch", description=__doc__)
    parser.add_argument("--states", type=int, default=100_000)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)
    robot = wmm.paper_robot()
    Q, NU = random_states(robot, args.states)
    pool = pin.ModelPool(robot.model, args.threads)

    start = time.perf_counter()
    H_loop, h_loop = loop_terms(robot, Q, NU)
    loop_s = time.perf_counter() - start
    start = time.perf_counter()
    H_batch, h_batch = batched_terms(robot, Q, NU, args.threads, pool)
    batch_s = time.perf_counter() - start
    difference = max(np.abs(H_batch - H_loop).max(), np.abs(h_batch - h_loop).max())
    print(f"{args.states} states, {args.threads} threads")
    print(f"loop, crba + nonLinearEffects (Hbar, h): {args.states / loop_s:12.0f} states/s")
    print(f"rneaInParallel (Hbar, h):                {args.states / batch_s:12.0f} states/s  "
          f"({loop_s / batch_s:.2f} x the loop)")
    print(f"largest difference: {difference:.2e}")
    return 0 if difference < 1e-9 else 1


if __name__ == "__main__":
    raise SystemExit(main())
