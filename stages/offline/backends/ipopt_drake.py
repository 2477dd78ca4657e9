"""IPOPT (interior point, L-BFGS Hessian) through Drake: backend ``ipopt``."""

from __future__ import annotations

from pydrake.solvers import IpoptSolver

from swingopt.stages.offline.backends.common import SolveOptions
from swingopt.stages.offline.backends.drake import DrakeBackend
from swingopt.stages.offline.problem import SwingProblem


class IpoptDrakeBackend(DrakeBackend, name="ipopt", solver_class=IpoptSolver, output_option="output_file",
                        iterations=r"Number of Iterations\.+:\s+(\d+)", optimality_option="tol"):
    """``tolerance`` sets ``tol`` and ``constr_viol_tol``."""

    def options(self, problem: SwingProblem, options: SolveOptions) -> dict:
        tol = options.tolerance
        return {"tol": tol, "constr_viol_tol": tol, "acceptable_tol": 10 * tol, "max_iter": int(options.max_iterations),
                "hessian_approximation": "limited-memory", "print_level": 0, "file_print_level": 3}

    def status(self, result) -> str:
        return f"IPOPT status {result.get_solver_details().status} ({result.get_solution_result()})"


BACKEND = IpoptDrakeBackend()
