"""The offline stage's time per preset, split into its parts, for this code and an older checkout in the same run.

Each run is one process that does the stage's steps as ``stages/offline/stage.py`` does them (build the problem,
solve: main solve and exchange rounds, the 1 kHz verification, the figures, writing offline.mcap to a scratch file)
and times each part; the solves are split further from their results (objective evaluations, constraint values +
Jacobians, the rest: the solver's own work). The old code runs the same script with its own interpreter (a clean
clone with its own venv, ``--old /tmp/off_old``); old and new alternate (old, new, old, new, ...) so that the load
on the machine hits both alike. The load average is printed beside every run.

    OMP_NUM_THREADS=1 python benchmarks/offline_speed.py --old /tmp/off_old                   # paper, paper_cwc
    OMP_NUM_THREADS=1 python benchmarks/offline_speed.py --old /tmp/off_old --presets extended --repeat 1
    OMP_NUM_THREADS=1 python benchmarks/offline_speed.py --presets paper_cwc offline.starts=8 offline.start_jobs=2   # new only
    python benchmarks/offline_speed.py --worker paper_cwc [overrides]                          # one run, JSON on stdout

Set up the old checkout (its own venv):
``git clone -q /work/main /tmp/off_old && cd /tmp/off_old && git checkout -q 21b886f && python -m venv .venv &&
. .venv/bin/activate && pip install -q torch==2.13.0 && pip install -q -e .``
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.config import compose
from swingopt.robots.loader import build_swing_model
from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline import stage
from swingopt.stages.offline.artefact import swing_figures, write_offline
from swingopt.stages.offline.messages import SupportPolygon
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.verify import verify

MARK = "OFFLINE_SPEED_JSON "


def _support(soles) -> SupportPolygon:
    """A support message for writing (the stage copies keypose's; its content does not change the writing time)."""
    from swingopt.stages.keypose.messages import SoleOnFloor  # only the worker writes an artefact

    feet = [SoleOnFloor(list(map(float, soles[s].position)), 0.0, [[0.0, 0.0]] * 4) for s in ("left", "right")]
    return SupportPolygon(feet[0], feet[1], [[0.0, 0.0]] * 4)


def worker(preset: str, overrides: list[str]) -> dict:
    """One offline stage run, timed by parts (works with the old code too: it falls back to ``stage.solve``)."""
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.WARNING)
    log = logging.getLogger("swingopt")
    conf, _ = compose([f"offline={preset}", *overrides])
    off = conf.offline
    sm = build_swing_model(conf.robot)
    _, soles, solved = solve_key_poses(conf.keypose, sm)
    keys = np.stack([s.q for s in solved])
    c0, t0 = time.process_time(), time.perf_counter()
    problem = build_problem(sm, keys, soles, off)
    stage.check_feasible(problem)
    t_build = time.perf_counter() - t0
    starts = None
    if hasattr(stage, "solve_offline"):  # this code: the starts, each with its own dense check
        result = stage.solve_offline(sm, keys, soles, off, log, stage.start_swing(off))
        problem, solution, margins, starts = result.problem, result.solution, result.margins, result.starts
        t_solve = time.perf_counter() - t0 - t_build
        t_verify = 0.0  # inside the starts; timed below once more for the split
        tv = time.perf_counter()
        verify(problem.families, problem.dense_swing(solution.x, off.verify_rate_hz))
        t_verify = time.perf_counter() - tv
        t_solve -= t_verify * len(starts.runs)
    else:
        solution = stage.solve(problem, off, log)
        t_solve = time.perf_counter() - t0 - t_build
        tv = time.perf_counter()
        margins = stage.verify_swing(problem, solution.x, off, log)
        t_verify = time.perf_counter() - tv
    tw = time.perf_counter()
    figs = swing_figures(problem, solution.x, [s.frame for s in soles.values()], off.sample_rate_hz)
    with tempfile.TemporaryDirectory() as tmp, ArtefactWriter(Path(tmp) / "offline.mcap", "offline") as out:
        args = (out, off, problem, solution, margins, figs, _support(soles), sm.urdf)
        if starts is not None:
            write_offline(*args, starts)
        else:
            write_offline(*args)
    t_write = time.perf_counter() - tw
    rs = solution.results
    main, refine = rs[:1], rs[1:]

    def split(runs):
        wall = sum(r.wall_time_s for r in runs)
        fun, jac = sum(r.fun_time_s for r in runs), sum(r.jac_time_s for r in runs)
        return {"wall": wall, "fun": fun, "jac": jac, "solver": wall - fun - jac, "iterations": [r.iterations for r in runs],
                "evals": [r.n_jac for r in runs]}

    x = solution.x
    return {"preset": preset, "overrides": overrides, "stage_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
            "build_s": t_build,
            "solve_s": t_solve, "verify_s": t_verify, "write_s": t_write,
            "main": split(main), "exchange": split(refine),
            "speed": problem.speed_at_hit(x), "t_h": float(problem.unpack(x)[1]), "objective": problem.objective_value(x),
            "verified": all(m.ok for m in margins if m.hard), "starts": None if starts is None else [
                {"objective": r.objective, "speed": r.speed_at_hit_m_s, "t_h": r.hit_time_s, "verified": r.verified, "wall": r.wall_time_s}
                for r in starts.runs]}


def run_one(python: str, cwd: Path, preset: str, overrides: list[str]) -> dict:
    """One worker process; returns its JSON and the load average at its start."""
    load = os.getloadavg()[0]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([python, str(Path(__file__).resolve()), "--worker", preset, *overrides], cwd=cwd, env=env,
                          capture_output=True, text=True, check=False)
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith(MARK)), None)
    if line is None:
        raise RuntimeError(f"worker {python} {preset} failed:\n{proc.stderr[-3000:]}")
    return {**json.loads(line[len(MARK):]), "load": load}


def describe(tag: str, r: dict) -> str:
    m, e = r["main"], r["exchange"]
    return (f"  {tag:4s} load {r['load']:5.2f}  stage {r['stage_s']:6.1f} s (CPU {r['cpu_s']:6.1f})  main {m['wall']:6.1f} s "
            f"[f {m['fun']:.1f}, c+J {m['jac']:.1f}, solver {m['solver']:.1f}; its {m['iterations']}]  exchange {e['wall']:6.1f} s "
            f"[c+J {e['jac']:.1f}, solver {e['solver']:.1f}; {len(e['evals'])} rounds]  "
            f"verify {r['verify_s']:.1f} s  write {r['write_s']:.1f} s  "
            f"speed {r['speed']:.3f} m/s  t_h {r['t_h']:.4f} s  {'verified' if r['verified'] else 'NOT VERIFIED'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--worker", default=None, help="run one preset in this process and print its JSON")
    ap.add_argument("--presets", nargs="+", default=["paper", "paper_cwc"], choices=["paper", "paper_cwc", "extended"])
    ap.add_argument("--old", default=None, help="an older checkout with its own .venv (e.g. /tmp/off_old at 21b886f)")
    ap.add_argument("--repeat", type=int, default=1)
    args, overrides = ap.parse_known_args()
    if args.worker:
        print(MARK + json.dumps(worker(args.worker, overrides)), flush=True)
        return
    here = Path(__file__).resolve().parents[1]
    sides = [("new", sys.executable, here, overrides)]
    if args.old:
        sides.insert(0, ("old", str(Path(args.old) / ".venv" / "bin" / "python"), Path(args.old), []))
    print(f"{os.cpu_count()} CPUs; OMP_NUM_THREADS=1, torch 1 thread per run; new overrides: {overrides or 'none'}", flush=True)
    for preset in args.presets:
        got: dict[str, list[dict]] = {s[0]: [] for s in sides}
        print(f"\n{preset}", flush=True)
        for _ in range(args.repeat):
            for tag, python, cwd, over in sides:
                r = run_one(python, cwd, preset, over)
                got[tag].append(r)
                print(describe(tag, r), flush=True)
                if r["starts"] and len(r["starts"]) > 1:
                    ok = sorted(s["objective"] for s in r["starts"] if s["verified"])
                    sp = sorted((s["speed"] for s in r["starts"] if s["verified"]), reverse=True)
                    if ok:
                        print(f"       {len(r['starts'])} starts, {len(ok)} verified: objective best {ok[0]:+.4f} "
                              f"median {statistics.median(ok):+.4f} "
                              f"worst {ok[-1]:+.4f}; speed best {sp[0]:.3f} median {statistics.median(sp):.3f} worst {sp[-1]:.3f} m/s")
        med = {k: statistics.median(r["stage_s"] for r in v) for k, v in got.items()}
        if "old" in med:
            print(f"  median stage time: old {med['old']:.1f} s, new {med['new']:.1f} s, new / old {med['new'] / med['old']:.2f} "
                  f"(speed at t_h old {got['old'][0]['speed']:.3f}, new {got['new'][0]['speed']:.3f} m/s)", flush=True)


if __name__ == "__main__":
    main()
