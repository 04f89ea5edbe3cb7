"""Composed Hydra configs for the Snakemake DAG: composed once, cached on disk, in parallel.

Composing one config of ``conf/`` with Hydra's compose API takes 0.2 s of CPU, and the DAG needs
one per study and task (about twenty). So the workflow

- keeps each composed config as a read-only :class:`~omegaconf.DictConfig` (struct mode: a
  misspelt key is an error) made from its unresolved container (``OmegaConf.to_container``; of
  the ``hydra`` node only ``hydra.runtime.choices``, the group options chosen, which name a
  job's YAML inputs);
- caches it, pickled (1 ms to load, against 20 ms to build from the container), under
  ``.snakemake/lfd-compose/<digest>/``, the digest being that of Hydra's and OmegaConf's
  versions, ``conf/`` and ``lfd/`` (any edit there starts a fresh cache), so a second
  ``snakemake`` composes nothing;
- composes the configs missing from the cache in parallel worker processes (forked, one per
  available core), each config exactly as one in-process composition would.

A config is the same whichever way it came (composed here, in a worker, or cached): the
pickled config of one composition. ``LFD_COMPOSE_CACHE=0`` bypasses the cache.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from pathlib import Path

__all__ = ["Composer", "compose_config", "compose_container", "source_digest"]


def source_digest(repo: Path) -> str:
    """Digest of everything a composed config depends on: Hydra's and OmegaConf's versions, the
    YAML tree and the package's sources (its schemas)."""
    import hydra
    import omegaconf

    h = hashlib.sha256(f"{hydra.__version__} {omegaconf.__version__}".encode())
    for f in sorted([*(repo / "conf").rglob("*.yaml"), *(repo / "lfd").rglob("*.py")]):
        for part in (str(f.relative_to(repo)).encode(), f.read_bytes()):
            h.update(len(part).to_bytes(8, "little"))
            h.update(part)
    return h.hexdigest()


def _default_signals() -> None:
    """A compose worker ends as Python's default on a signal (not by Snakemake's, or lfd_stop's,
    handlers it was forked with: the pool's terminate() sends each worker SIGTERM)."""
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL if sig != signal.SIGINT else signal.default_int_handler)


def compose_config(conf_dir: str, overrides: list[str]) -> bytes:
    """:func:`compose_container` as the pickled read-only config the DAG reads."""
    return pickle.dumps(_config(compose_container(conf_dir, overrides)), protocol=pickle.HIGHEST_PROTOCOL)


def _config(c: dict):
    from omegaconf import OmegaConf

    cfg = OmegaConf.create(c)
    OmegaConf.set_struct(cfg, True)  # like the composed config: unknown keys are errors
    OmegaConf.set_readonly(cfg, True)  # composed once per DAG: nobody may change it
    return cfg


def compose_container(conf_dir: str, overrides: list[str]) -> dict:
    """Compose ``conf_dir/config.yaml`` with ``overrides`` (Hydra's compose API, as the stages
    do); the unresolved container, ``hydra`` reduced to ``hydra.runtime.choices``."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from lfd.config import register_configs

    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3", job_name="snakemake"):
        cfg = compose(config_name="config", overrides=list(overrides), return_hydra_config=True)
    c = OmegaConf.to_container(cfg, resolve=False)
    c["hydra"] = {"runtime": {"choices": c["hydra"]["runtime"]["choices"]}}
    return c


def _compose_one(args):
    conf_dir, overrides = args
    try:
        return compose_config(conf_dir, overrides), None
    except Exception as exc:  # noqa: BLE001 - reported by the in-process composition, which raises it again
        return None, repr(exc)


def _workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class Composer:
    """Composed configs of one config tree, by overrides, for one DAG build.

    Parameters
    ----------
    repo : path
        The repository (``conf/``, ``lfd/``, ``.snakemake/``).
    use_cache : bool
        Read and write the on-disk cache.
    """

    def __init__(self, repo: str | Path, use_cache: bool = True):
        self.repo = Path(repo).resolve()
        self.conf = self.repo / "conf"
        self.use_cache = use_cache
        self.cache_dir = self.repo / ".snakemake" / "lfd-compose" / source_digest(self.repo)[:16]
        self._configs: dict[tuple[str, ...], object] = {}

    def _file(self, overrides: tuple[str, ...]) -> Path:
        return self.cache_dir / (hashlib.sha256("\0".join(overrides).encode()).hexdigest()[:24] + ".pkl")

    def _cached(self, overrides: tuple[str, ...]):
        if not self.use_cache:
            return None
        try:
            return self._load(self._file(overrides).read_bytes())
        except FileNotFoundError:
            return None
        except Exception:  # noqa: BLE001 - a damaged entry: compose afresh
            return None

    def _store(self, overrides: tuple[str, ...], data: bytes) -> None:
        if not self.use_cache:
            return
        f = self._file(overrides)
        f.parent.mkdir(parents=True, exist_ok=True)
        tmp = f.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, f)

    @staticmethod
    def _load(data: bytes):
        from omegaconf import DictConfig

        from lfd.paths import register_resolvers

        register_resolvers()  # the path templates' resolvers (scene_label, medium_dir, ...)
        cfg = pickle.loads(data)
        if not isinstance(cfg, DictConfig):
            raise TypeError(f"not a config: {type(cfg)}")
        return cfg

    def prefetch(self, many: list[list[str]]) -> None:
        """Compose, in parallel worker processes, those of ``many`` (override lists) that are
        neither composed nor cached. A composition that fails here is left to :meth:`get`, which
        raises its error."""
        todo = []
        for ov in map(tuple, many):
            if ov in self._configs or ov in todo:
                continue
            cfg = self._cached(ov)
            if cfg is not None:
                self._configs[ov] = cfg
            else:
                todo.append(ov)
        n = min(len(todo), _workers())
        if n < 2:
            return  # one config: composing it in this process is cheaper than starting a worker
        import multiprocessing

        try:
            with multiprocessing.get_context("fork").Pool(n, initializer=_default_signals) as pool:
                results = pool.map(_compose_one, [(str(self.conf), list(ov)) for ov in todo], chunksize=1)
        except Exception:  # noqa: BLE001 - no worker processes here: compose one by one in get()
            return
        for ov, (data, _err) in zip(todo, results):
            if data is not None:
                self._store(ov, data)
                self._configs[ov] = self._load(data)

    def get(self, overrides: list[str]):
        """The composed config of ``overrides`` (read-only; composed at most once)."""
        ov = tuple(overrides)
        if ov not in self._configs:
            cfg = self._cached(ov)
            if cfg is None:
                data = compose_config(str(self.conf), list(ov))
                self._store(ov, data)
                cfg = self._load(data)
            self._configs[ov] = cfg
        return self._configs[ov]

    def composed(self, overrides: list[str]) -> bool:
        """Whether ``overrides`` were composed already in this DAG build."""
        return tuple(overrides) in self._configs
