"""Demonstration data types, schema validation and atomic file I/O.

A demonstration is a set of time-indexed *channels* (numpy arrays whose first
axis is time) plus JSON-serialisable metadata. Every kind of demonstration has
a :class:`Schema` that lists its channels, their trailing shapes and their SI
units; units are also part of the channel names (``x_m``, ``f_N``) so that a
file opened with plain ``numpy.load`` is self-describing.

Files are ``.npz`` archives written atomically (temporary file + rename), so a
killed job never leaves a file that looks finished.

Schemas
-------
``sculpt`` (2-DOF sculpting device, paper 000, Sec. IV-A). Directions are
ordered ``[normal, parallel]``; the normal coordinate is the depth below the
plasticine surface (positive into the material), the parallel coordinate the
engraving direction.

=============  ===========  =====  ==================================================
channel        shape        unit   meaning
=============  ===========  =====  ==================================================
``t_s``        (N,)         s      sample times, strictly increasing (1 kHz)
``x_m``        (N, 2)       m      encoder positions (quantised)
``xd_m_s``     (N, 2)       m/s    velocities estimated from the encoder positions
``xdd_m_s2``   (N, 2)       m/s^2  accelerations estimated from the encoder positions
``f_N``        (N, 2)       N      force-sensor force applied by the user (noisy)
=============  ===========  =====  ==================================================

Optional ground-truth channels written by the simulator (never used for
learning): ``x_true_m``, ``f_true_N`` (noise-free user force) and
``f_env_N`` (medium reaction force), all (N, 2); ``phase`` (N,) int
(0 = insertion, 1 = engraving).

Other schemas (rope, towel, ...) are registered by the modules that produce
them with :func:`register_schema`.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

__all__ = [
    "ChannelSpec",
    "Schema",
    "Demo",
    "DemoValidationError",
    "DemoFileError",
    "register_schema",
    "get_schema",
    "save_demo",
    "load_demo",
    "load_demos",
    "atomic_path",
    "atomic_write_text",
    "file_mode",
    "save_arrays",
    "load_arrays",
    "SCHEMAS",
]

SCHEMA_VERSION = 1


class DemoValidationError(ValueError):
    """A demonstration violates its schema (NaN, wrong shape, missing channel...)."""


class DemoFileError(DemoValidationError):
    """A demonstration file cannot be read or is invalid; the message names the file."""


@dataclass(frozen=True)
class ChannelSpec:
    """Specification of one channel.

    Parameters
    ----------
    name : str
        Channel name, with its unit as suffix (``x_m``).
    shape : tuple of int or None
        Trailing shape after the time axis; ``None`` entries are free.
    unit : str
        SI unit, for documentation and plots.
    description : str
        One-line meaning.
    dtype : str
        ``"float"`` (finite float64 required) or ``"int"``.
    """

    name: str
    shape: tuple[int | None, ...]
    unit: str
    description: str = ""
    dtype: str = "float"


@dataclass(frozen=True)
class Schema:
    """The channels a kind of demonstration must (and may) have.

    ``static`` channels have no time axis (e.g. a point cloud of the initial
    scene, shape ``(P, 3)``); their ``shape`` is the full shape.
    """

    kind: str
    required: tuple[ChannelSpec, ...]
    optional: tuple[ChannelSpec, ...] = ()
    static: tuple[ChannelSpec, ...] = ()
    time_channel: str = "t_s"

    def spec(self, name: str) -> ChannelSpec | None:
        for s in (*self.required, *self.optional, *self.static):
            if s.name == name:
                return s
        return None

    @property
    def static_names(self) -> set[str]:
        return {s.name for s in self.static}


SCHEMAS: dict[str, Schema] = {}


def register_schema(schema: Schema) -> Schema:
    """Register (or replace) the schema of a demonstration kind."""
    SCHEMAS[schema.kind] = schema
    return schema


def get_schema(kind: str) -> Schema:
    """Return the schema registered for ``kind``.

    Raises
    ------
    DemoValidationError
        If no schema of that kind exists; the message lists the known kinds.
    """
    try:
        return SCHEMAS[kind]
    except KeyError:
        raise DemoValidationError(f"unknown demonstration kind {kind!r}; known kinds: {sorted(SCHEMAS)}") from None


register_schema(
    Schema(
        kind="sculpt",
        required=(
            ChannelSpec("t_s", (), "s", "sample times"),
            ChannelSpec("x_m", (2,), "m", "encoder position [normal depth, parallel]"),
            ChannelSpec("xd_m_s", (2,), "m/s", "estimated velocity"),
            ChannelSpec("xdd_m_s2", (2,), "m/s^2", "estimated acceleration"),
            ChannelSpec("f_N", (2,), "N", "force-sensor force (user)"),
        ),
        optional=(
            ChannelSpec("x_true_m", (2,), "m", "true position (simulator)"),
            ChannelSpec("f_true_N", (2,), "N", "noise-free applied force (simulator)"),
            ChannelSpec("f_env_N", (2,), "N", "medium reaction force (simulator)"),
            ChannelSpec("phase", (), "-", "0 insertion, 1 engraving", dtype="int"),
        ),
    )
)


@dataclass
class Demo:
    """One demonstration: named time-indexed channels plus metadata.

    Parameters
    ----------
    kind : str
        Schema name (``"sculpt"``, ``"rope"``, ...).
    channels : dict of str to ndarray
        Arrays whose first axis is time (length ``n_samples``), except the
        schema's static channels.
    meta : dict
        JSON-serialisable metadata (seed, generating parameters, ...).
    """

    kind: str
    channels: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(
                f"demo of kind {self.kind!r} has no channel {name!r}; it has {sorted(self.channels)}"
            ) from None

    def __contains__(self, name: str) -> bool:
        return name in self.channels

    @property
    def schema(self) -> Schema:
        return get_schema(self.kind)

    @property
    def n_samples(self) -> int:
        return int(self.channels[self.schema.time_channel].shape[0])

    @property
    def t(self) -> np.ndarray:
        """Sample times in s, shape (n_samples,)."""
        return self.channels[self.schema.time_channel]

    def validate(self, source: str | os.PathLike | None = None) -> "Demo":
        """Check the demo against its schema.

        Parameters
        ----------
        source : str or path, optional
            File the demo came from; named in error messages.

        Returns
        -------
        self

        Raises
        ------
        DemoValidationError
            Missing channel, wrong shape, channels of different length,
            non-finite values or non-increasing time.
        """
        where = f" in {os.fspath(source)}" if source is not None else ""
        err = DemoFileError if source is not None else DemoValidationError
        schema = self.schema
        missing = [s.name for s in schema.required if s.name not in self.channels]
        missing += [s.name for s in schema.static if s.name not in self.channels]
        if missing:
            raise err(
                f"demo{where} is missing channel(s) {missing} required by the "
                f"{self.kind!r} schema; it has {sorted(self.channels)}"
            )
        t = np.asarray(self.channels[schema.time_channel])
        if t.ndim != 1 or t.size < 2:
            raise err(
                f"demo{where}: time channel {schema.time_channel!r} must be 1-D with >= 2 samples, got shape {t.shape}"
            )
        n = t.shape[0]
        for name, arr in self.channels.items():
            spec = schema.spec(name)
            a = np.asarray(arr)
            if spec is None:
                continue  # extra channels are allowed and kept
            if name in schema.static_names:
                expected = spec.shape
                if a.ndim != len(expected) or any(e is not None and e != s for e, s in zip(expected, a.shape)):
                    raise err(f"demo{where}: static channel {name!r} has shape {a.shape}, expected {expected}")
            else:
                if a.shape[:1] != (n,):
                    raise err(
                        f"demo{where}: channel {name!r} has {a.shape[0] if a.ndim else 0} samples "
                        f"but {schema.time_channel!r} has {n}; all channels must have the same length"
                    )
                trailing = a.shape[1:]
                if len(trailing) != len(spec.shape) or any(
                    e is not None and e != s for e, s in zip(spec.shape, trailing)
                ):
                    raise err(
                        f"demo{where}: channel {name!r} has shape {a.shape}, expected (N, "
                        f"{', '.join('*' if e is None else str(e) for e in spec.shape)})".replace("(N, )", "(N,)")
                    )
            if spec.dtype == "float":
                if not np.issubdtype(a.dtype, np.number):
                    raise err(f"demo{where}: channel {name!r} is not numeric (dtype {a.dtype})")
                bad = ~np.isfinite(a)
                if bad.any():
                    idx = np.argwhere(bad)[0]
                    raise err(
                        f"demo{where}: channel {name!r} contains {int(bad.sum())} non-finite value(s) "
                        f"(NaN/inf), first at index {tuple(int(i) for i in idx)}; "
                        "re-record or repair the demonstration"
                    )
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0))
            raise err(f"demo{where}: time channel {schema.time_channel!r} is not strictly increasing (at sample {k})")
        return self


def file_mode() -> int:
    """Mode of a new regular file as ``open()`` would create it: ``0o666 & ~umask``
    (0o644 under the usual umask 022, 0o640 under 027).

    The umask is read from ``/proc/self/status`` on Linux; elsewhere by setting and restoring it
    (:func:`os.umask`), which another thread could see.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            mask = next(int(ln.split()[1], 8) for ln in fh if ln.startswith("Umask:"))
    except (OSError, ValueError, IndexError, StopIteration):
        mask = os.umask(0o022)
        os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    If the body raises (or the process is killed), ``path`` is untouched and
    the temporary file is removed (or left with a ``.tmp`` name that no rule
    treats as an output). The file gets the mode a plain ``open()`` would give it
    (:func:`file_mode`, from the user's umask), not ``mkstemp``'s private 0600, so
    results on a shared file system are readable as the user's umask allows.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix if suffix is None else suffix
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=path.parent)
    try:
        os.fchmod(fd, file_mode())
    finally:
        os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def save_demo(path: str | os.PathLike, demo: Demo) -> Path:
    """Validate ``demo`` and write it to ``path`` (``.npz``) atomically."""
    demo.validate()
    path = Path(path)
    payload = {k: np.asarray(v) for k, v in demo.channels.items()}
    payload["__kind__"] = np.array(demo.kind)
    payload["__meta__"] = np.array(json.dumps(demo.meta, sort_keys=True, default=_json_default))
    payload["__schema_version__"] = np.array(SCHEMA_VERSION)
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **payload)
    return path


def load_demo(path: str | os.PathLike, kind: str | None = None) -> Demo:
    """Read and validate a demonstration file.

    Parameters
    ----------
    path : str or path
        ``.npz`` file written by :func:`save_demo`.
    kind : str, optional
        Expected kind; a file of another kind is refused.

    Raises
    ------
    DemoFileError
        The file is missing, truncated or corrupted, of the wrong kind, or
        violates its schema. The message names the file.
    """
    path = Path(path)
    if not path.exists():
        raise DemoFileError(f"demo file {path} does not exist; run the `synth` stage first")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as exc:
        raise DemoFileError(
            f"demo file {path} is corrupted or truncated ({type(exc).__name__}: {exc}); "
            "delete it and re-run the stage that writes it"
        ) from exc
    if "__kind__" not in data:
        raise DemoFileError(f"demo file {path} has no '__kind__' entry; it was not written by lfd.data.save_demo")
    file_kind = str(data.pop("__kind__"))
    meta = json.loads(str(data.pop("__meta__", "{}")))
    data.pop("__schema_version__", None)
    if kind is not None and file_kind != kind:
        raise DemoFileError(f"demo file {path} holds a {file_kind!r} demo, expected {kind!r}")
    if file_kind not in SCHEMAS:
        raise DemoFileError(f"demo file {path} has unknown kind {file_kind!r}; known kinds: {sorted(SCHEMAS)}")
    demo = Demo(kind=file_kind, channels=data, meta=meta)
    demo.validate(source=path)
    return demo


def load_demos(paths: Mapping[int, str] | list, kind: str | None = None) -> list[Demo]:
    """Load several demo files (see :func:`load_demo`)."""
    return [load_demo(p, kind=kind) for p in paths]


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"metadata value {o!r} of type {type(o).__name__} is not JSON-serialisable")


def save_arrays(
    path: str | os.PathLike, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any] | None = None
) -> Path:
    """Write named arrays (+ JSON metadata) to an ``.npz`` atomically.

    Used for derived data sets (aligned demonstrations, executions) that are
    not single demonstrations. Non-finite values are refused.
    """
    path = Path(path)
    payload = {}
    for k, v in arrays.items():
        a = np.asarray(v)
        if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a)):
            raise DemoValidationError(f"refusing to write {path}: array {k!r} contains NaN/inf")
        payload[k] = a
    payload["__meta__"] = np.array(json.dumps(dict(meta or {}), sort_keys=True, default=_json_default))
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **payload)
    return path


def load_arrays(
    path: str | os.PathLike, required: tuple[str, ...] = ()
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read an ``.npz`` written by :func:`save_arrays`; returns ``(arrays, meta)``.

    Raises
    ------
    DemoFileError
        Missing, corrupted or truncated file, or a required array is absent.
    """
    path = Path(path)
    if not path.exists():
        raise DemoFileError(f"{path} does not exist; run the stage that writes it first")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as exc:
        raise DemoFileError(
            f"{path} is corrupted or truncated ({type(exc).__name__}: {exc}); delete it and re-run the stage that "
            "writes it"
        ) from exc
    meta = json.loads(str(data.pop("__meta__", "{}")))
    missing = [k for k in required if k not in data]
    if missing:
        raise DemoFileError(f"{path} lacks array(s) {missing}; it has {sorted(data)}")
    return data, meta
