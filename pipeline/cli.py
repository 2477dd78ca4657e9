"""The ``swingopt`` command: a Hydra 1.3 application that runs the stages and then the hooks (the report).

Examples::

    swingopt                                   # the default pipeline on JAXON + Table I
    swingopt robot.racket.length=0.70          # an override
    swingopt stages=[keypose]                  # chosen stages (their inputs are added)
    swingopt hydra.run.dir=outputs/mine        # a fixed run dir: rerunning resumes / skips
    swingopt -m robot.racket.mass=0.28,0.32    # multirun (add hydra/launcher=joblib for parallel jobs)
    swingopt --cfg job                         # print the composed config

Exit status (README "Exit status"): 0 success; 2 bad input (a config key, a robot file,
an artefact), an unmet constraint or a failed solve, one line naming the key or file
(also for Hydra's own override and composition errors); 3 an internal error (a bug: the
traceback is in ``<run dir>/error.txt``); 130 interrupted (Ctrl-C). In a multirun a failing
job writes its ``error.txt`` and the other jobs go on; the command then exits 2.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import traceback
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from swingopt.pipeline import interrupt
from swingopt.pipeline.config import register_configs, validate
from swingopt.pipeline.errors import EXIT_CODE, SwingoptError
from swingopt.pipeline.registry import Registry, load_registry
from swingopt.pipeline.rundir import RunDirLock, prepare_run_dir, remove_dead_tmp
from swingopt.pipeline.runner import run_stages
from swingopt.pipeline.threads import set_threads

log = logging.getLogger("swingopt")

EXIT_INTERNAL = 3
"""Exit status of an internal error (a bug; the traceback goes to ``error.txt``)."""

EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT)."""

ERROR_FILE = "error.txt"


def run(cfg: DictConfig, run_dir: Path, registry: Registry | None = None) -> dict[str, Any]:
    """Validate ``cfg``, run the stages in ``run_dir`` and then the hooks; return a summary.

    Raises:
        SwingoptError: bad input or a failed stage (nothing half-written).
    """
    registry = load_registry() if registry is None else registry
    conf = validate(cfg, registry)
    set_threads(conf.torch_threads)  # per job: joblib workers are reused, so set it every time
    run_dir = prepare_run_dir(run_dir)
    with RunDirLock(run_dir):
        for stale in remove_dead_tmp(run_dir):
            log.warning("removed %s, left by an interrupted run", stale.name)
        hooks = [h() for h in registry.hooks.values()]
        for hook in hooks:  # before any stage runs: the hooks' inputs (report.include, stray artefacts)
            hook.preflight(conf, run_dir)
        conf_dict = OmegaConf.to_container(cfg, resolve=True)
        result = run_stages(conf, conf_dict, run_dir, registry)
        summary: dict[str, Any] = {"run_dir": str(run_dir),
                                   "stages": {r.name: {"status": r.status, "artefact": str(r.path)} for r in result.records}}
        for hook in hooks:
            summary.update(hook.after_stages(conf, run_dir, log))
    return summary


def _log_to_file_only(line: str) -> None:
    """The error into the job's log file (cli.log), not onto the console: there it is the one stderr line."""
    record = log.makeRecord(log.name, logging.ERROR, __file__, 0, line, (), None)
    for handler in logging.getLogger().handlers + log.handlers:
        if isinstance(handler, logging.FileHandler):
            handler.handle(record)


def _fail(run_dir: Path, text: str, line: str, multirun: bool, code: int) -> dict[str, Any]:
    with contextlib.suppress(OSError):  # an unwritable run dir is itself the error being reported
        (run_dir / ERROR_FILE).write_text(text)
    _log_to_file_only(line)
    if multirun:  # the other jobs go on; MultirunStatus lists the failures and sets the exit status at the end
        print(f"swingopt: job {run_dir.name}: {line}", file=sys.stderr)
        return {"run_dir": str(run_dir), "error": line, "exit_code": code}
    print(f"swingopt: {line}", file=sys.stderr)
    raise SystemExit(code)


@hydra.main(version_base="1.3", config_path="pkg://swingopt.conf", config_name="config")
def _app(cfg: DictConfig) -> dict[str, Any]:
    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    multirun = hc.mode == RunMode.MULTIRUN
    if (run_dir / ERROR_FILE).is_file():
        (run_dir / ERROR_FILE).unlink()  # a stale error of an earlier run in this dir
    try:
        with interrupt.watch():
            summary = run(cfg, run_dir)
    except SwingoptError as exc:
        return _fail(run_dir, f"{type(exc).__name__}: {exc}\n\n{traceback.format_exc()}", f"error: {exc}", multirun, EXIT_CODE)
    except KeyboardInterrupt:
        print("swingopt: interrupted", file=sys.stderr)
        raise SystemExit(EXIT_INTERRUPTED) from None
    except Exception as exc:  # a bug: one line here, the traceback in error.txt
        return _fail(run_dir, traceback.format_exc(),
                     f"internal error: {type(exc).__name__}: {exc} (traceback in {run_dir / ERROR_FILE})", multirun, EXIT_INTERNAL)
    print(f"swingopt: run dir {summary['run_dir']}")
    for name, s in summary["stages"].items():
        print(f"  {name:10s} {s['status']:8s} {s['artefact']}")
    for key, value in summary.items():
        if key not in ("run_dir", "stages"):
            print(f"  {key:10s} {value}")
    return summary


def _check_given_run_dir(argv: list[str]) -> None:
    """A ``hydra.run.dir=...`` given on the command line is made and checked before Hydra writes ``.hydra/`` into it."""
    if "-m" in argv or "--multirun" in argv:
        return
    for arg in argv:
        if arg.startswith("hydra.run.dir=") and "${" not in arg:
            prepare_run_dir(Path(arg.split("=", 1)[1]))


def main() -> None:
    """Console-script entry point: Hydra's own errors (bad override, unknown group option) exit 2 too."""
    register_configs()
    try:
        _check_given_run_dir(sys.argv[1:])
        _app()
    except SwingoptError as exc:
        print(f"swingopt: error: {exc}", file=sys.stderr)
        raise SystemExit(EXIT_CODE) from None
    except SystemExit as exc:
        if exc.code == 1:  # Hydra reports composition / override errors with status 1
            raise SystemExit(EXIT_CODE) from None
        raise
    except (HydraException, OmegaConfBaseException) as exc:  # raised as such under HYDRA_FULL_ERROR=1
        traceback.print_exc()
        print(f"swingopt: error: {str(exc).strip().splitlines()[0]}", file=sys.stderr)
        raise SystemExit(EXIT_CODE) from None
    except KeyboardInterrupt:
        print("swingopt: interrupted", file=sys.stderr)
        raise SystemExit(EXIT_INTERRUPTED) from None


if __name__ == "__main__":
    main()
