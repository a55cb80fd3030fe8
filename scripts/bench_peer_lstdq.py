#!/usr/bin/python3
# Debian's python3 (not a pyenv one), so that numpy and scipy are the packages setup installs.
"""The peers for the LSTDQ benchmark: the same solve with scipy.sparse (CSR) and with dense numpy
(OpenBLAS), best of 3, timed after loading: wall clock, and the process's CPU time (which a
loaded machine inflates less; OpenBLAS's threads add theirs to the dense figure).
--sparse-only skips the dense peer (for many interleaved rounds) and runs OpenBLAS on one thread. Usage: bench_peer_lstdq.py [DATA_DIR]
(default tests/data/lstdq-synthetic, relative to the repository root)."""
import gzip, os, pathlib, sys, time

args = [a for a in sys.argv[1:] if a != "--sparse-only"]
sparse_only = len(args) < len(sys.argv) - 1
# The sparse peer is the one-core comparison: OpenBLAS (np.linalg.solve) on one thread, since
# its idle threads spin and, with a core free, added up to a third to the process's CPU time
# (0.81 s against 0.58 s wall, 24 December). Set before numpy loads OpenBLAS.
if sparse_only:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np
import scipy.sparse as sp
d = args[0] if args else str(
    pathlib.Path(__file__).resolve().parent.parent / "tests" / "data" / "lstdq-synthetic")
F = np.zeros((10000, 36))
for st, f, v in np.loadtxt(gzip.open(d + "/features.csv.gz"), delimiter=",", skiprows=1):
    F[int(st), int(f)] = v
S = np.loadtxt(gzip.open(d + "/samples.csv.gz"), delimiter=",", skiprows=1)
s, a, r, sn = S[:, 0].astype(int), S[:, 1].astype(int), S[:, 2], S[:, 3].astype(int)
w_pol = np.loadtxt(d + "/policy_weights.csv", skiprows=1)
w_ref = np.loadtxt(d + "/reference_weights.csv", skiprows=1)
n, k = len(r), 324

def greedy(states):
    q = (F[states] @ w_pol.reshape(9, 36).T)
    return np.argmax(q, axis=1)

def phi_sparse(states, actions):
    rows = np.repeat(np.arange(len(states)), 36)
    cols = (actions[:, None] * 36 + np.arange(36)[None, :]).ravel()
    vals = F[states].ravel()
    m = sp.csr_matrix((vals, (rows, cols)), shape=(len(states), k))
    m.eliminate_zeros()
    return m

def run_sparse():
    P = phi_sparse(s, a)
    Pn = phi_sparse(sn, greedy(sn))
    A = (P.T @ (P - 0.9 * Pn)).toarray()
    b = P.T @ r
    return np.linalg.solve(A, b)

def run_dense():
    P = np.zeros((n, k)); Pn = np.zeros((n, k))
    idx = a[:, None] * 36 + np.arange(36)[None, :]
    np.put_along_axis(P, idx, F[s], axis=1)
    idxn = greedy(sn)[:, None] * 36 + np.arange(36)[None, :]
    np.put_along_axis(Pn, idxn, F[sn], axis=1)
    A = P.T @ (P - 0.9 * Pn)
    b = P.T @ r
    return np.linalg.solve(A, b)

peers = (("scipy.sparse", run_sparse),) + (() if sparse_only else (("numpy dense", run_dense),))
for name, f in peers:
    best, best_cpu, w = 1e30, 1e30, None
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        w = f()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    print(f"peer {name}: {best:.4f} s, CPU {best_cpu:.4f} s (relative error {np.linalg.norm(w - w_ref) / np.linalg.norm(w_ref):.1e})")
