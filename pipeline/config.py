"""The composed configuration: a root schema put together from the registry, composition and validation.

Every config group belongs to a stage or hook of the registry, which declares its
schema (:mod:`swingopt.pipeline.schema`: typed fields with their checks and no default
values). The root schema :func:`root_schema` adds the framework's own keys (``stages``,
``force``, ``torch_threads``, ``inputs.<stage>``) and is registered in Hydra's
ConfigStore as ``swingopt_schema``, the first entry of ``conf/config.yaml``'s defaults
list; ``conf/*.yaml`` supplies every value.

:func:`validate` refuses keys the schema does not know (``+key=...``, experiment files:
with the nearest valid key), checks every value of every group (finite numbers in range,
options, names) and returns the typed config. :func:`compose` composes the packaged
``conf/`` with overrides outside a Hydra app (tests, benchmarks, notebooks).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import field, make_dataclass
from typing import Any, Optional

from hydra import compose as hydra_compose
from hydra import initialize_config_module
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.registry import Registry, load_registry
from swingopt.pipeline.schema import check_config, choice, flag, integer, refuse_unknown_keys, section

CONFIG_MODULE = "swingopt.conf"
"""The package holding ``config.yaml`` and the config groups."""


def _inputs_schema(registry: Registry) -> type:
    def given(self: Any) -> dict[str, str]:
        """Stage -> path of the artefacts that are set."""
        return {k: v for k, v in vars(self).items() if v}

    doc = "Existing artefacts used instead of running their stage (inputs.<stage>=/path/<stage>.mcap)."
    cls = make_dataclass("InputsConf", [(name, Optional[str], field(default=None)) for name in registry.order()],  # noqa: UP045
                         namespace={"given": given, "__doc__": doc})
    cls.__module__ = __name__
    return cls


def _root_schema(registry: Registry) -> type:
    names = registry.order()

    def check(self: Any, prefix: str) -> None:
        if not self.stages:
            raise ConfigError("stages", [], f"a non-empty list of stages: {', '.join(names)}")

    inputs = _inputs_schema(registry)
    fields: list[tuple[str, Any, Any]] = [
        ("stages", list[str], choice(*names, many=True, doc="stages to run; the stages they need are added")),
        ("force", bool, flag("recompute stages even when their artefact is up to date")),
        ("torch_threads", int, integer(ge=1, le=256, doc="torch intra-op and numpy BLAS threads per job")),
        ("inputs", inputs, field(default_factory=inputs)),
    ]
    fields += [(group, schema, section(schema)) for group, schema in registry.groups().items()]
    cls = make_dataclass("SwingoptConf", fields, namespace={"check": check, "__doc__": "The whole configuration (conf/config.yaml).",
                                                           "inputs_schema": inputs})
    cls.__module__ = __name__
    return cls


_SCHEMAS: dict[int, type] = {}


def root_schema(registry: Registry | None = None) -> type:
    """The root config dataclass of ``registry`` (default: the installed one), built once per registry."""
    registry = load_registry() if registry is None else registry
    if id(registry) not in _SCHEMAS:
        _SCHEMAS[id(registry)] = _root_schema(registry)
    return _SCHEMAS[id(registry)]


def __getattr__(name: str) -> Any:  # PEP 562: picklable references to the generated classes (joblib workers)
    if name == "SwingoptConf":
        return root_schema()
    if name == "InputsConf":
        return root_schema().inputs_schema  # type: ignore[attr-defined]
    raise AttributeError(name)


def register_configs(registry: Registry | None = None) -> None:
    """Register the root schema with Hydra's ConfigStore as ``swingopt_schema`` (idempotent)."""
    ConfigStore.instance().store(name="swingopt_schema", node=root_schema(registry))


def validate(cfg: DictConfig | Any, registry: Registry | None = None) -> Any:
    """Refuse unknown keys, check every value of every group, and return the typed config.

    Args:
        cfg: the composed DictConfig, or an already typed config object (then only its values are checked).

    Raises:
        ConfigError: naming the first unknown or invalid key.
    """
    if not isinstance(cfg, DictConfig):
        check_config(cfg)
        return cfg
    schema = root_schema(registry)
    refuse_unknown_keys(cfg, schema)
    try:
        conf = OmegaConf.to_object(cfg)
    except MissingMandatoryValue as e:
        raise ConfigError(str(e.full_key), "???", "a value (the schema has none: set it in conf/*.yaml or with key=value)") from None
    except OmegaConfBaseException as e:
        raise ConfigError(str(getattr(e, "full_key", "") or "config"), getattr(e, "value", None), "a value of the declared type",
                          str(e).splitlines()[0]) from None
    check_config(conf)
    return conf


def compose(overrides: Sequence[str] = (), registry: Registry | None = None) -> tuple[Any, DictConfig]:
    """Compose ``conf/config.yaml`` with ``overrides`` (outside a Hydra app) and validate it.

    Returns:
        The typed config and the composed DictConfig (without Hydra's node).

    Raises:
        ConfigError: an unknown or invalid key.
    """
    register_configs(registry)
    with initialize_config_module(version_base="1.3", config_module=CONFIG_MODULE):
        cfg = hydra_compose("config", overrides=list(overrides))
    return validate(cfg, registry), cfg


def group_of(cfg: DictConfig | dict[str, Any], group: str) -> Any:
    """A group's plain container from a composed config (fingerprints, provenance)."""
    return OmegaConf.to_container(cfg[group], resolve=True) if isinstance(cfg, DictConfig) else cfg[group]


def to_plain(conf: Any) -> dict[str, Any]:
    """A typed config as plain containers (what provenance records), e.g. for comparing with an artefact's."""
    return OmegaConf.to_container(OmegaConf.structured(conf), resolve=True)  # type: ignore[return-value]
