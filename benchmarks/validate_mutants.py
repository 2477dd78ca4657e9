"""Mutation check of the validate stage's tests: each mutant is a small plausible bug; some test must fail on it.

Run: ``python benchmarks/validate_mutants.py [--slow] [--only NAME]``. The working tree is copied to a scratch
folder once (this checkout is never touched); each mutant is applied there alone and the named tests run against
the copy (``PYTHONPATH`` puts the copy's ``swingopt`` first). Prints one line per mutant, ``caught`` or
``SURVIVED``, and exits 1 if any survived. ``--slow`` adds the mutants whose test runs the offline stage
(minutes).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPIED = ("pipeline", "robots", "stages", "reports", "conf", "tests", "docs", "__init__.py")


VERDICT = ("tests/test_verdict.py",)
LIVE = ("tests/test_validate_live.py",)
STAGE_REPORT = ("tests/test_validate_stage.py::test_stage_writes_the_documented_artefact_and_report",)
PREDICTOR = ("tests/test_validate_sim.py::test_the_delay_predictor_is_the_nominal_plants_own_future",)
STAGE_DELAY = ("tests/test_validate_stage.py::test_the_model_delay_predictor_stands_and_swings_under_10_ms",
               "tests/test_validate_stage.py::test_the_delay_predictor_holds_the_nominal_model_whatever_the_run_perturbs",
               "tests/test_validate_stage.py::test_a_heavier_robot_meets_a_controller_sized_on_the_nominal_masses")
SLOW = (STAGE_REPORT, STAGE_DELAY)
"""The test sets that run the offline stage (minutes): only with ``--slow``."""
MUTANTS: dict[tuple[str, ...], list[tuple[str, str, str, str]]] = {
    # the tests that must catch them: [(name, file, old text, new text)]
    VERDICT: [
        ("zmp tolerance sign", "stages/validate/measure.py", "if d < -lim.zmp_tolerance_m:", "if d < lim.zmp_tolerance_m:"),
        ("tie by time only", "stages/validate/measure.py", "key=lambda f: (f.time_s, CAUSES.index(f.cause))", "key=lambda f: f.time_s"),
        ("slip turn without abs", "stages/validate/measure.py", "if abs(slip_yaw_deg[side]) > lim.max_slip_yaw_deg:",
         "if slip_yaw_deg[side] > lim.max_slip_yaw_deg:"),
        ("fall height sign", "stages/validate/measure.py", "        if root_z < root_z_ref - lim.fall_height_drop_m:\n",
         "        if root_z < root_z_ref + lim.fall_height_drop_m:\n"),
        ("no impact window", "stages/validate/measure.py", "t <= self.contact_s + lim.impact_window_s + 1e-9",
         "t <= self.contact_s + 1e-9"),
        ("impact takes a joint already too fast", "stages/validate/measure.py", "over & (self.overspeed_for == 0)", "over"),
        ("impact duration not summed", "stages/validate/measure.py", 'rec["duration_s"] += self.dt', 'rec["duration_s"] = self.dt'),
        ("no speed floor", "stages/validate/measure.py", "max(abs(speed_ref), SPEED_FLOOR_M_S)", "abs(speed_ref)"),
        ("saturation never resets", "stages/validate/measure.py", "np.where(sat, self.saturated_for + self.dt, 0.0)",
         "np.where(sat, self.saturated_for + self.dt, self.saturated_for)"),
    ],
    LIVE: [
        ("splice skips the feed-forward", "stages/validate/live.py", "        for name in SAMPLED:\n",
         "        for name in SAMPLED[:4] + SAMPLED[5:]:\n"),
        ("splice rewrites executed samples", "stages/validate/live.py", "if first < self.open_from:", "if False:"),
        ("loop reads a copy of the reference", "stages/validate/control.py", "km, ref, dt = sm.kinematics, live.reference, spec",
         "km, ref, dt = sm.kinematics, live.reference.copy(), spec"),
        ("stabiliser reads a copy of the reference", "stages/validate/control.py", "self.stab = Stabiliser(spec.stabiliser, ref,",
         "self.stab = Stabiliser(spec.stabiliser, ref.copy(),"),
        ("the ball's contact never reaches the monitor", "stages/validate/control.py", "            self.monitor.ball_contact(t)\n",
         "            pass\n"),
        ("hook after the controller", "stages/validate/control.py",
         "            self.hook(m, self.live)\n        offsets, tau_des = self.control(m)\n",
         "            pass\n        offsets, tau_des = self.control(m)\n        if self.hook is not None:\n"
         "            self.hook(m, self.live)\n"),
        ("window without the COM velocity's neighbours", "stages/validate/reference.py",
         "a, b = max(rng.first - 1, 0) - rng.lo, min(rng.stop + 1, rng.n) - rng.lo", "a, b = rng.first - rng.lo, rng.stop - rng.lo"),
        ("window's QP samples do not bracket it", "stages/validate/reference.py",
         'lo = grid[int(np.searchsorted(grid, first, side="right")) - 1]',
         'lo = grid[min(int(np.searchsorted(grid, first, side="left")), len(grid) - 1)]'),
    ],
    PREDICTOR: [
        ("the predictor skips a pending command", "stages/validate/controller_model.py", "        for tau in pending:\n",
         "        for tau in list(pending)[1:]:\n"),
    ],
    STAGE_DELAY: [  # slow: the tests run the offline stage
        ("the model's prediction unused", "stages/validate/control.py",
         "                q, qd = self.model.predict(self.world.sim, self.pending)\n",
         "                self.model.predict(self.world.sim, self.pending)\n"),
        ("the PD's mass matrix from the plant", "stages/validate/control.py",
         "            model = self.model.sim if self.model is not None else self.world.sim\n", "            model = self.world.sim\n"),
        ("the predictor's world takes the run's physics", "stages/validate/controller_model.py",
         "replace(spec, sim=spec.model, ball=None, push=None)", "replace(spec, ball=None, push=None)"),
    ],
    STAGE_REPORT: [  # slow: the test runs the offline stage
        ("an attribute error in the report's ball section", "stages/validate/report.py", "b.spec.mass_kg * 1000", "b.spec.mass * 1000"),
    ],
}


def scratch_copy() -> Path:
    """The working tree's package folders under ``<tmp>/swingopt``."""
    base = Path(tempfile.mkdtemp(prefix="validate_mutants_"))
    for name in COPIED:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, base / "swingopt" / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        elif src.exists():
            shutil.copy2(src, base / "swingopt" / name)
    return base


def failing(tests: tuple[str, ...], base: Path) -> tuple[str, float]:
    """The first test that fails on the scratch copy ("" when none does), and how long they took [s]."""
    env = {**os.environ, "PYTHONPATH": str(base)}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-rfE", *tests],
                          cwd=base / "swingopt", env=env, capture_output=True, text=True)
    failed = [line.split(" ", 1)[1].split(" - ")[0] for line in proc.stdout.splitlines() if line.startswith(("FAILED ", "ERROR "))]
    return (failed[0] if failed else "exit status " + str(proc.returncode)) if proc.returncode else "", time.perf_counter() - t0


def mutated(base: Path, name: str, file: str, old: str, new: str, tests: tuple[str, ...]) -> tuple[str, float]:
    """:func:`failing` with ``old`` replaced by ``new`` (its first occurrence) in ``file`` of the copy."""
    path = base / "swingopt" / file
    text = path.read_text()
    if old not in text:
        raise SystemExit(f"mutant {name!r}: {old!r} not found in {file} (update the mutant)")
    path.write_text(text.replace(old, new, 1))
    try:
        return failing(tests, base)
    finally:
        path.write_text(text)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slow", action="store_true", help="also the mutants whose tests run the offline stage")
    parser.add_argument("--only", help="run the mutants whose name contains this")
    args = parser.parse_args(argv)
    todo = [(tests, m) for tests, mutants in MUTANTS.items() if args.slow or tests not in SLOW
            for m in mutants if args.only is None or args.only in m[0]]
    base = scratch_copy()
    survived = []
    try:
        unmutated = failing(tuple(dict.fromkeys(t for tests, _ in todo for t in tests)), base)[0]
        if unmutated:
            raise SystemExit(f"the tests fail without a mutant: {unmutated}")
        for tests, (name, file, old, new) in todo:
            caught, wall = mutated(base, name, file, old, new, tests)
            print(f"{'caught  ' if caught else 'SURVIVED'} {name:45s} {file:30s} {wall:6.1f} s  {caught or ' '.join(tests)}", flush=True)
            if not caught:
                survived.append(name)
    finally:
        shutil.rmtree(base, ignore_errors=True)
    print(f"{len(todo) - len(survived)} of {len(todo)} mutants caught")
    sys.exit(1 if survived else 0)


if __name__ == "__main__":
    main()
