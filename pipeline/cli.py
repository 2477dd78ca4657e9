"""The ``swingopt`` command: a Hydra 1.3 application that runs the stages and builds the report.

Examples::

    swingopt                                   # every implemented stage on JAXON + Table I
    swingopt robot.racket.length=0.70          # an override
    swingopt stages=[keypose]                  # chosen stages (their inputs are added)
    swingopt hydra.run.dir=outputs/mine        # a fixed run dir: rerunning resumes / skips
    swingopt -m robot.racket.mass=0.28,0.32    # multirun (add hydra/launcher=joblib for parallel jobs)
    swingopt --cfg job                         # print the composed config
"""

from __future__ import annotations

import logging
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from swingopt.pipeline.config import register_configs, validate
from swingopt.pipeline.errors import EXIT_CODE, SwingoptError

log = logging.getLogger("swingopt")
register_configs()


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Validate ``cfg``, run the stages in ``run_dir`` and build the report; return a summary."""
    from swingopt.pipeline.runner import run_stages

    conf = validate(cfg)
    import torch

    torch.set_num_threads(conf.torch_threads)  # per job: joblib workers are reused, so set it every time
    result = run_stages(conf, OmegaConf.to_container(cfg, resolve=True), run_dir)
    summary = {"run_dir": str(run_dir), "stages": {r.name: {"status": r.status, "artefact": str(r.path)} for r in result.records}}
    if conf.report.enabled:
        from swingopt.reports.builder import build_report

        report = build_report(run_dir, run_dir / conf.report.filename,
                              include=[Path(p) for p in conf.report.include])
        summary["report"] = str(report)
        log.info("report: %s", report)
    return summary


@hydra.main(version_base="1.3", config_path="pkg://swingopt.conf", config_name="config")
def _app(cfg: DictConfig) -> None:
    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    (run_dir / "error.txt").unlink(missing_ok=True)  # a stale error of an earlier run in this dir
    try:
        summary = run(cfg, run_dir)
    except SwingoptError as exc:
        (run_dir / "error.txt").write_text(f"{type(exc).__name__}: {exc}\n\n{traceback.format_exc()}")
        log.error("%s: %s", type(exc).__name__, exc)
        if hc.mode == RunMode.MULTIRUN:
            raise
        print(f"swingopt: error: {exc}", file=sys.stderr)
        raise SystemExit(EXIT_CODE) from None
    except Exception:
        (run_dir / "error.txt").write_text(traceback.format_exc())
        raise
    print(f"swingopt: run dir {summary['run_dir']}")
    for name, s in summary["stages"].items():
        print(f"  {name:10s} {s['status']:8s} {s['artefact']}")
    if "report" in summary:
        print(f"  report     {summary['report']}")


def main() -> None:
    """Console-script entry point."""
    _app()


if __name__ == "__main__":
    main()
