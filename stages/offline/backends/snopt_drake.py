"""SNOPT (sparse SQP, quasi-Newton Hessian) through Drake: backend ``snopt``."""

from __future__ import annotations

from pydrake.solvers import SnoptSolver

from swingopt.stages.offline.backends.common import SolveOptions
from swingopt.stages.offline.backends.drake import DrakeBackend
from swingopt.stages.offline.problem import SwingProblem


class SnoptBackend(DrakeBackend, name="snopt", solver_class=SnoptSolver, output_option="Print file",
                   iterations=r"No\. of major iterations\s+(\d+)", optimality_option="Major optimality tolerance"):
    """``tolerance`` sets the major feasibility and optimality tolerances. It restarts from x0 only (no dual
    warm start through Drake)."""

    def options(self, problem: SwingProblem, options: SolveOptions) -> dict:
        return {"Major feasibility tolerance": options.tolerance, "Major optimality tolerance": options.tolerance,
                "Major iterations limit": int(options.max_iterations), "Iterations limit": 100000, "Superbasics limit": problem.n_x + 1}

    def status(self, result) -> str:
        # SNOPT info 1: optimality conditions satisfied; 3: requested accuracy could not be achieved
        return f"SNOPT info {result.get_solver_details().info} ({result.get_solution_result()})"


BACKEND = SnoptBackend()
