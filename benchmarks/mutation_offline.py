"""Mutation check of the offline stage's tests: each mutant on a scratch copy, the test files that should catch it.

Each mutant is one small plausible bug (issue 12 lists the first three). The script copies the
working tree to a scratch folder, checks that the tests pass there unmutated, then applies one
mutant at a time and runs the tests against the copy (``PYTHONPATH`` puts the copy's packages
before the editable install). A mutant is *caught* when some test fails.

    python benchmarks/mutation_offline.py            # every mutant
    python benchmarks/mutation_offline.py --list     # the mutants
    python benchmarks/mutation_offline.py sole_drift_horizontal zmp_margin_sign
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("pipeline", "robots", "stages", "reports", "conf")
"""The folders that are the ``swingopt.*`` packages (setup.py)."""
TESTS = ("tests/test_offline_verify.py", "tests/test_offline_problem.py")


@dataclass(frozen=True)
class Mutant:
    """Replace ``old`` (exactly once) by ``new`` in ``path``."""

    name: str
    path: str
    old: str
    new: str
    what: str


MUTANTS = (
    Mutant("sole_drift_horizontal", "stages/offline/families/sole.py", "r[:, 6 * i : 6 * i + 3].norm(dim=1)",
           "r[:, 6 * i : 6 * i + 2].norm(dim=1)", "sole drift measured horizontally only"),
    Mutant("sole_rotation_from_position", "stages/offline/families/sole.py", "r[:, 6 * i + 3 : 6 * i + 6].norm(dim=1)",
           "r[:, 6 * i : 6 * i + 3].norm(dim=1)", "rotation margin computed from the position drift (copy-paste)"),
    Mutant("zmp_margin_sign", "stages/offline/families/zmp.py", "edge_distances(points, self.normals, self.offsets) - self.zmp_margin_m",
           "edge_distances(points, self.normals, self.offsets) + self.zmp_margin_m", "ZMP margin's - epsilon_b flipped to + epsilon_b"),
    Mutant("zmp_outward_normals", "stages/offline/families/zmp.py", "torch.stack([-edge[:, 1], edge[:, 0]], 1)",
           "torch.stack([edge[:, 1], -edge[:, 0]], 1)", "edge normals pointing outwards"),
    Mutant("collision_margin_sign", "stages/offline/families/collision.py",
           "return distances - torch.as_tensor(self.margins_m, dtype=distances.dtype)",
           "return distances + torch.as_tensor(self.margins_m, dtype=distances.dtype)", "collision clearance + epsilon_c"),
    Mutant("hit_pose_margin_time", "stages/offline/families/hit_pose.py", "np.array([swing.hit_time_s])", "np.array([0.0])",
           "hit-pose margin reported at t = 0"),
    Mutant("sole_band_rows_sign", "stages/offline/families/sole.py", "torch.cat([-jac, jac], 1)", "torch.cat([jac, -jac], 1)",
           "sole band rows with the Jacobians of the other side"),
    Mutant("torque_missing_rows_keep_active", "stages/offline/families/contact.py", "if i not in active]", "]",
           "rows already in the NLP reported as missing"),
)


def scratch_copy(dest: Path) -> Path:
    """Copy the working tree to ``dest``/repo; ``dest``/path/swingopt holds its packages. Returns the repo copy."""
    repo = dest / "repo"
    shutil.copytree(REPO, repo, ignore=shutil.ignore_patterns(".venv", ".git", "__pycache__", "outputs", "multirun", "*.egg-info"))
    pkg = dest / "path" / "swingopt"
    pkg.mkdir(parents=True)
    for name in PACKAGES:
        (pkg / name).symlink_to(repo / name)
    return repo


def run_tests(repo: Path, tests: tuple[str, ...]) -> tuple[bool, float, str]:
    """(passed, wall time [s], last lines) of pytest on the copy."""
    env = {**os.environ, "PYTHONPATH": str(repo.parent / "path")}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests], cwd=repo, env=env,
                          capture_output=True, text=True)
    tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-3:])
    return proc.returncode == 0, time.perf_counter() - t0, tail


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="mutants to run (default: all)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--tests", nargs="+", default=list(TESTS), help="test files to run")
    args = ap.parse_args(argv)
    if args.list:
        for m in MUTANTS:
            print(f"{m.name:34s} {m.path}: {m.what}")
        return 0
    chosen = [m for m in MUTANTS if not args.names or m.name in args.names]
    with tempfile.TemporaryDirectory(prefix="mutation_offline_") as tmp:
        repo = scratch_copy(Path(tmp))
        ok, wall, tail = run_tests(repo, tuple(args.tests))
        print(f"unmutated copy: {'tests pass' if ok else 'TESTS FAIL'} ({wall:.0f} s)", flush=True)
        if not ok:
            print(tail)
            return 1
        survived = 0
        for m in chosen:
            path = repo / m.path
            source = path.read_text()
            if source.count(m.old) != 1:
                print(f"{m.name}: the text to mutate occurs {source.count(m.old)} times in {m.path} (the code changed?)")
                return 1
            path.write_text(source.replace(m.old, m.new))
            try:
                passed, wall, tail = run_tests(repo, tuple(args.tests))
            finally:
                path.write_text(source)
            survived += passed
            print(f"{m.name:34s} {'SURVIVED' if passed else 'caught'} ({wall:.0f} s)  {m.what}"
                  + ("" if passed else f"\n    {tail.splitlines()[-1] if tail else ''}"), flush=True)
        print(f"{len(chosen) - survived} of {len(chosen)} mutants caught")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
