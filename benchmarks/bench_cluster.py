"""A two-node Ray cluster simulated on this machine, a fleet life across it, and failures.

    python benchmarks/bench_cluster.py [--trucks 2] [--years 0.1] [--json]

Starts a head (``ray start --head --num-cpus 1``) and a second node (``ray start --address
... --num-cpus 1``), each its own raylet with its own ports, both ``--block`` children of this
script (stopped by their process ids at the end). Then runs ``hislo life --exact --engine ray
--address`` on the cluster three times and compares each ``life.csv`` with the serial engine's,
byte for byte:

1. undisturbed (which raylets ran chunks is read from the workers' parent processes);
2. one worker of the second node killed (SIGKILL) while it runs a chunk;
3. the whole second node killed (its raylet, SIGKILL) mid-run.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RAY = str(Path(sys.executable).with_name("ray"))
HISLO = str(Path(sys.executable).with_name("hislo"))
HEAD_PORT = 6391


def _node(head: bool, base_port: int, temp: str) -> subprocess.Popen[bytes]:
    """One node as a ``ray start --block`` child (its own node manager and object ports)."""
    cmd = [RAY, "start", "--block", "--num-cpus", "1", "--disable-usage-stats"]
    cmd += ["--node-manager-port", str(base_port), "--object-manager-port", str(base_port + 1)]
    cmd += ["--min-worker-port", str(base_port + 100), "--max-worker-port", str(base_port + 199)]
    if head:
        cmd += ["--head", "--port", str(HEAD_PORT), "--include-dashboard", "false"]
        cmd += ["--temp-dir", temp, "--ray-client-server-port", str(base_port + 2)]
    else:
        cmd += ["--address", f"127.0.0.1:{HEAD_PORT}"]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _procs() -> list[tuple[int, int, bytes]]:
    """(pid, parent pid, command line) of every process."""
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            cmd = (p / "cmdline").read_bytes()
            ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        out.append((int(p.name), ppid, cmd))
    return out


def _raylet(node_manager_port: int) -> int | None:
    """The raylet of the node with that node-manager port."""
    for pid, _, cmd in _procs():
        if (
            b"raylet" in cmd.split(b"\0")[0]
            and f"--node_manager_port={node_manager_port}".encode() in cmd
        ):
            return pid
    return None


def _busy_workers() -> dict[int, int]:
    """Workers running a chunk now, by pid: their raylet's pid."""
    return {pid: ppid for pid, ppid, cmd in _procs() if cmd.startswith(b"ray::_ray_chunk")}


def _life(
    args: argparse.Namespace, out: Path, *engine: str
) -> tuple[subprocess.Popen[bytes], float]:
    cmd = [HISLO, "life", "--exact", "--trucks", str(args.trucks), "--years", str(args.years)]
    cmd += ["--strut-model", "hydropneumatic", *engine, "--out", str(out)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE), time.time()


def _watch(run: subprocess.Popen[bytes], kill: str | None, raylets: dict[str, int]) -> dict:
    """Poll the workers until ``run`` ends; kill a node-2 worker or node 2 once it works."""
    seen: dict[str, set[int]] = {"head": set(), "node2": set()}
    by_pid = {v: k for k, v in raylets.items()}
    killed = None
    while run.poll() is None:
        for pid, parent in _busy_workers().items():
            node = by_pid.get(parent)
            if node is None:
                continue
            seen[node].add(pid)
            if kill == "worker" and killed is None and node == "node2":
                os.kill(pid, signal.SIGKILL)
                killed = {"worker_pid": pid, "at_s": time.time()}
            if kill == "node" and killed is None and node == "node2":
                os.kill(raylets["node2"], signal.SIGKILL)
                killed = {"raylet_pid": raylets["node2"], "at_s": time.time()}
        time.sleep(0.02)
    return {"workers_seen": {k: sorted(v) for k, v in seen.items()}, "killed": killed}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trucks", type=int, default=2)
    p.add_argument("--years", type=float, default=0.1)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    work = Path(tempfile.mkdtemp(prefix="hislo-cluster-"))
    report: dict = {"trucks": args.trucks, "years": args.years, "load": []}

    run, t0 = _life(args, work / "serial")
    run.wait()
    report["serial_s"] = time.time() - t0
    serial = (work / "serial" / "life.csv").read_bytes()
    report["events"] = serial.count(b"\n") - 1

    nodes = [_node(True, 7100, str(work / "ray"))]
    time.sleep(8)
    nodes.append(_node(False, 7300, str(work / "ray")))
    time.sleep(8)
    try:
        for case in ("undisturbed", "worker", "node"):
            raylets = {"head": _raylet(7100), "node2": _raylet(7300)}
            if raylets["node2"] is None:  # after the node kill: start it again
                nodes.append(_node(False, 7300, str(work / "ray")))
                time.sleep(8)
                raylets["node2"] = _raylet(7300)
            report["load"].append(os.getloadavg()[0])
            out = work / f"cluster-{case}"
            run, t0 = _life(args, out, "--engine", "ray", "--address", f"127.0.0.1:{HEAD_PORT}")
            watched = _watch(run, None if case == "undisturbed" else case, raylets)  # type: ignore[arg-type]
            wall = time.time() - t0
            err = run.stderr.read().decode() if run.stderr else ""
            same = run.returncode == 0 and (out / "life.csv").read_bytes() == serial
            report[case] = {
                "wall_s": wall,
                "exit": run.returncode,
                "identical_to_serial": same,
                **watched,
                "stderr_tail": err.strip().splitlines()[-3:],
            }
            if watched["killed"]:
                watched["killed"]["at_s"] -= t0
    finally:
        for node in reversed(nodes):
            node.send_signal(signal.SIGTERM)  # ray start --block stops its node's processes
        for node in nodes:
            try:
                node.wait(timeout=30)
            except subprocess.TimeoutExpired:
                node.kill()
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
