"""Checkpoint cost: write (atomic, fsync) and read + SHA-256 verify of a full run state.

    python bench/checkpoint.py [--n 1e6] [--dir /tmp]

Data: round(N^(1/3))^3 gas particles on a jittered cubic lattice in the periodic unit box after
the set-up passes of a pressure-entropy run (cubic kernel, N_ngb 48), so that every array of the
particle store, the scheme state and the tree is filled.  Reported: checkpoint bytes per
particle, write and read-verify wall time with their MB/s and particles/s, the share of the
write spent in the checksum, and peak memory in bytes per particle.
"""
import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np


def state(n):
    from galsph.hydro import Hydro, HydroParams
    from galsph.integrator import Integrator
    from galsph.particles import Particles
    m = max(2, int(round(n ** (1.0 / 3.0))))
    g = (np.arange(m) + 0.5) / m
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    rng = np.random.default_rng(1)
    pos = (pos + rng.uniform(-0.5, 0.5, pos.shape) * 1e-2 / m) % 1.0
    n = len(pos)
    p = Particles.gas(pos, np.zeros_like(pos), np.full(n, 1.0 / n), h=np.full(n, 2.25 / m))
    it = Integrator(p, Hydro(HydroParams(dim=3, n_ngb=48.0), np.ones(3)), np.ones(3),
                    courant=0.1, dt_max=0.0, dt_min=0.0, t_begin=0.0)
    it.start(A=np.full(n, 0.6))
    return it, n


def main():
    from galsph.io import checkpoint as ckpt
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=float, default=1e6)
    ap.add_argument("--dir", default=None, help="where to write (default: the system temp dir)")
    args = ap.parse_args()
    it, n = state(int(args.n))
    arrays, scalars = it.state()
    meta = {"integrator": scalars}
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        path = Path(tmp) / "checkpoint_000.hdf5"
        t0 = time.perf_counter()
        ckpt.checksum(arrays, "{}")
        t_sum = time.perf_counter() - t0
        t0 = time.perf_counter()
        ckpt.write_checkpoint(path, arrays, meta)
        t_write = time.perf_counter() - t0
        size = path.stat().st_size
        t0 = time.perf_counter()
        ckpt.read_checkpoint(path)
        t_read = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    mb = size / 1e6
    print(f"N = {n}: checkpoint {mb:.1f} MB = {size / n:.0f} bytes/particle "
          f"({len(arrays)} arrays)")
    print(f"  write (atomic + fsync) {t_write:.2f} s = {mb / t_write:.0f} MB/s = "
          f"{n / t_write:.3g} particles/s; checksum {100 * t_sum / t_write:.0f} % of it")
    print(f"  read + verify          {t_read:.2f} s = {mb / t_read:.0f} MB/s = "
          f"{n / t_read:.3g} particles/s")
    print(f"  peak memory {peak / 1e6:.0f} MB = {peak / n:.0f} bytes/particle")


if __name__ == "__main__":
    main()
