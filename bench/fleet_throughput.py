"""Fleet replay throughput: bags/s and input msg/s for 1, 2 and N workers, pool and Dask.

Replays BAGS copies of the bundled synthetic bag (separate files, so nothing is cached per
path) sequentially, in a local process pool and on a Dask LocalCluster (processes, one
thread each, loopback) with 1, 2 and N = 2 x cores workers, and prints the rates and the
speed-up over the sequential run. It also measures what limits scaling out:

- the scheduler overhead per task: a Dask round trip of a task that does nothing;
- the I/O share: reading a bag's bytes from the page cache against replaying it;
- the start-up cost of a pool or a cluster (spawned interpreters importing numpy and mcap);
- the cores the workers actually got (their CPU seconds per wall second): on a shared
  machine this, not the worker count, bounds the speed-up.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from bha_advisor.jobs.fleet import FleetResult, params_for_bag, run_fleet

REPO = Path(__file__).resolve().parents[1]
SOURCE = REPO / "bags" / "synthetic.mcap"
PARAMS = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
BAGS = 8
NOOP_TASKS = 200


def _noop(x: int) -> int:
    return x


def _cores(result: FleetResult, wall_s: float) -> float:
    """CPU seconds the replays got per wall second: the cores the fleet actually had."""
    return sum(o.cpu_s for o in result.outcomes) / wall_s


def main() -> int:
    from dask.distributed import Client, LocalCluster

    cores = os.cpu_count() or 1
    counts = sorted({1, 2, 2 * cores})
    load = os.getloadavg()  # other processes on the machine: the figures depend on it
    with tempfile.TemporaryDirectory() as tmp:
        bags = []
        for k in range(BAGS):
            p = Path(tmp) / f"well_{k:02d}.mcap"
            shutil.copyfile(SOURCE, p)
            bags.append(p)

        def params(bag: str) -> str:
            return params_for_bag(bag, None, PARAMS)

        t0 = time.perf_counter()
        seq = run_fleet(bags, Path(tmp) / "seq", params=params)
        t_seq = time.perf_counter() - t0
        msgs = seq.inputs
        assert not seq.failed
        per_bag_s = t_seq / BAGS
        t0 = time.perf_counter()
        for b in bags:
            b.read_bytes()
        read_s = (time.perf_counter() - t0) / BAGS
        print(f"{BAGS} bags of {msgs // BAGS} input messages, {cores} cores; "
              f"one bag: replay {per_bag_s:.3f} s, read its bytes {read_s * 1e3:.2f} ms "
              f"(I/O {100 * read_s / per_bag_s:.2f} % of the work); load average before "
              f"{load[0]:.1f}")
        print(f"{'engine':<22}{'workers':>8}{'wall s':>9}{'bags/s':>9}{'msg/s':>10}{'speed-up':>10}"
              f"{'cores got':>10}")
        print(f"{'sequential':<22}{1:>8}{t_seq:>9.2f}{BAGS / t_seq:>9.2f}{msgs / t_seq:>10.0f}{1.0:>10.2f}"
              f"{_cores(seq, t_seq):>10.2f}")
        for n in counts:
            t0 = time.perf_counter()
            r = run_fleet(bags, Path(tmp) / f"pool{n}", params=params, jobs=n)
            t = time.perf_counter() - t0
            assert not r.failed
            print(f"{'process pool':<22}{n:>8}{t:>9.2f}{BAGS / t:>9.2f}{msgs / t:>10.0f}{t_seq / t:>10.2f}"
                  f"{_cores(r, t):>10.2f}")
        for n in counts:
            t0 = time.perf_counter()
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=None) as cluster, Client(cluster) as client:
                t_up = time.perf_counter() - t0
                t1 = time.perf_counter()
                r = run_fleet(bags, Path(tmp) / f"dask{n}", params=params, client=client)
                t = time.perf_counter() - t1
                assert not r.failed
                t2 = time.perf_counter()
                client.gather(client.map(_noop, range(NOOP_TASKS), pure=False))
                per_task = (time.perf_counter() - t2) / NOOP_TASKS
            print(f"{'dask LocalCluster':<22}{n:>8}{t:>9.2f}{BAGS / t:>9.2f}{msgs / t:>10.0f}"
                  f"{t_seq / t:>10.2f}{_cores(r, t):>10.2f}"
                  f"   (+{t_up:.1f} s cluster start; {per_task * 1e3:.2f} ms per no-op task)")
    print("wall s excludes the start of a Dask cluster (paid once per fleet) but includes the pool's "
          "(a pool is made per call); 'cores got' = the replays' CPU seconds per wall second "
          "(below the worker count: the workers waited for a core)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
