#!/usr/bin/env python3
"""Run a sweep's rows over a Dask cluster, then collect them.

Every row is one task: `launch sweep SWEEP --index I --out OUT` on a
worker, so a row runs there exactly as a Slurm array task or a Kubernetes
Indexed Job's pod runs it (a row already complete is skipped; a failed row
is reported and the others go on). OUT must be a directory every worker
sees (a shared file system), as must SWEEP and the `launch` build.

    python contrib/dask_sweep.py networks/sweep-ecms.toml --local 2
    python contrib/dask_sweep.py SWEEP --scheduler tcp://HOST:8786 --out /shared/out

The same code runs on any Dask cluster: a LocalCluster (--local N), or
give the address of a running scheduler (--scheduler), e.g. one of
dask-jobqueue's SLURMCluster or a Kubernetes cluster (dask-kubernetes):

    from dask_jobqueue import SLURMCluster
    cluster = SLURMCluster(cores=2, memory="4GB", walltime="01:00:00")
    cluster.scale(jobs=8)
    print(cluster.scheduler_address)   # give it as --scheduler

Exit status: 0 when every row is complete, 1 when some failed, 2 on bad
arguments or a sweep file `launch` refuses.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile


def run_row(launch, sweep, out, index):
    """One row on a worker: (index, exit status, the last line of its stderr)."""
    p = subprocess.run(
        [launch, "sweep", sweep, "--index", str(index), "--out", out, "--quiet"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = [l for l in p.stderr.splitlines() if l.strip()]
    return index, p.returncode, (lines[-1] if lines else "")


def plan(launch, sweep):
    """The sweep's rows, as `launch sweep --list --json` gives them (checked by launch)."""
    p = subprocess.run([launch, "sweep", sweep, "--list", "--json"], capture_output=True, text=True)
    if p.returncode != 0:
        sys.stderr.write(p.stderr)
        sys.exit(2)
    return json.loads(p.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", help="the sweep file")
    ap.add_argument("--out", help="output directory, shared by every worker [default: launch's, out/<sweep>]")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--local", type=int, metavar="N", help="a LocalCluster of N workers here [default: 2]")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786")
    ap.add_argument("--launch", default=os.environ.get("LAUNCH", "target/release/launch"),
                    help="the launch binary, the same path on every worker [default: $LAUNCH or target/release/launch]")
    a = ap.parse_args()

    launch = os.path.abspath(a.launch)
    if not os.access(launch, os.X_OK):
        sys.exit(f"dask_sweep: {launch} is not an executable launch; build it (cargo build --release) or give --launch")
    sweep = os.path.abspath(a.sweep)
    rows = plan(launch, sweep)["rows"]
    out = os.path.abspath(a.out) if a.out else None
    if out is None:
        stem = os.path.splitext(os.path.basename(sweep))[0]
        out = os.path.abspath(os.path.join("out", stem if stem.startswith("sweep") else "sweep-" + stem))

    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    # the local workers' scratch (dask's dask-scratch-space), removed when done, not left in /tmp
    scratch = None
    if a.scheduler:
        client = Client(a.scheduler)
    else:
        scratch = tempfile.TemporaryDirectory(prefix="dask-sweep-")
        dask.config.set({"temporary-directory": scratch.name})
        cluster = LocalCluster(n_workers=a.local or 2, threads_per_worker=1, processes=True,
                               dashboard_address=None, local_directory=scratch.name)
        client = Client(cluster)
    failed = []
    try:
        futures = [client.submit(run_row, launch, sweep, out, r["index"], pure=False, key=f"row-{r['index']}")
                   for r in rows]
        done = 0
        for f in as_completed(futures):
            index, status, last = f.result()
            done += 1
            if status != 0:
                failed.append((index, status, last))
                print(f"dask_sweep: run {index} failed (exit {status}): {last}", file=sys.stderr)
            else:
                print(f"dask_sweep: {done}/{len(rows)} runs done", file=sys.stderr)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        if scratch is not None:
            scratch.cleanup()
    collected = subprocess.run([launch, "sweep", "collect", out])
    if collected.returncode != 0:
        sys.exit(collected.returncode)
    if failed:
        print(f"dask_sweep: {len(failed)} of {len(rows)} runs failed: "
              + ", ".join(str(i) for i, _, _ in sorted(failed)), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
