"""Claims of papers 000 and 001 judged on a study's per-seed results, each on the outcome it is about.

A claim names its kind, the plan it is about and what it compares:

``ordering``
    ``relation`` orders methods by a metric (``E_n`` or ``E_p``, mean over
    seeds): ``"gwdl2 < lwpr ~ lwr < lr"``. Groups separated by ``<`` are
    ordered (every member of a group below every member of the next); members
    joined by ``~`` must be *similar* (below); members joined by ``,`` are free.
    A method that diverged on any seed has no finite error: it ranks after
    every finite one (``inf``).
``similar``
    ``methods`` are pairwise similar in ``metric``: two means are similar when
    their difference is within ``rtol`` of the larger one, or within ``z``
    standard errors of the difference given the seeds' spread
    (``z * sqrt(sd_a^2 / n_a + sd_b^2 / n_b)``): the tolerance says what the
    word means, the spread says when the seeds cannot tell two methods apart.
``fails`` / ``succeeds``
    Judged on the *task outcome* of each execution, defined once
    (:func:`task_success`): an execution fails when it diverged, or when its
    realised depth or parallel position leaves the plan by more than a stated
    fraction of the plan's range (``dev_n``, ``dev_p`` of
    :func:`lfd.experiments.sculpt_generalize.plan_deviation`) (``outcome.depth_tol``, ``outcome.parallel_tol``
    in the claims file). ``direction`` (``both``, ``normal`` or ``parallel``)
    says which deviation the claim is about. A method fails (succeeds) when it
    does so on a majority of the seeds; the claim holds when every listed
    method does. So a claim that a method fails reads "held" when it fails.

The deformable studies' (paper 001) ordering claims (``conf/claims/<study>.yaml``, read by
:func:`load_deformable_claims`) are judged by :func:`judge_seed_ordering` on the per-seed values
of each method, with the tolerance of the claims file's ``similar:`` block:

* ``a < b`` *holds* where ``mean_b - mean_a > z * SE``, with ``SE = sqrt(sd_a^2 / n_a +
  sd_b^2 / n_b)`` the standard error of the difference from the seeds' spread (the ``z`` half
  of ``similar`` above: two methods the seeds cannot tell apart are not ordered by them);
  where ``|mean_b - mean_a| <= z * SE`` it is a *tie* (not held), and where ``mean_a - mean_b >
  z * SE`` it is reversed (not held). The margin ``(mean_b - mean_a) / SE`` is reported.
* ``~`` is :func:`similar`, with the file's ``rtol`` and ``z``.
* A seed whose metric is undefined (``inf``: a knot that came undone has no loop) gives the
  method an infinite mean, which ranks after every finite one, as a diverged seed does above.
  A method that was not run, failed on a seed, or has fewer than two seeds is *not judged*.

:func:`evaluate_claim` (means only, a factor for ``~``) is kept for callers of its old form.

The judging functions take plain tables (one row per method token and seed),
so tests can hand-make them. numpy/pandas only.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

__all__ = [
    "KINDS",
    "OutcomeTolerance",
    "SimilarTolerance",
    "ClaimSet",
    "load_claims",
    "task_success",
    "metric_stats",
    "similar",
    "judge_claim",
    "held_label",
    "DeformableClaims",
    "load_deformable_claims",
    "OrderingJudgement",
    "judge_seed_ordering",
]

KINDS = ("ordering", "similar", "fails", "succeeds")
METRICS = ("E_n", "E_p")
DIRECTIONS = ("both", "normal", "parallel")


def _check_numbers(obj, section: str, keys, allow_zero: bool) -> None:
    """Each of ``keys`` of ``obj`` must be a finite number > 0 (>= 0 with ``allow_zero``)."""
    for k in keys:
        v = getattr(obj, k)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not (ok and (v >= 0 if allow_zero else v > 0)):
            raise ValueError(f"claims file: {section}.{k} must be a number {'>=' if allow_zero else '>'} 0, got {v!r}")


@dataclass(frozen=True)
class OutcomeTolerance:
    """Largest deviation from the plan, as a fraction of the plan's range, of a successful execution."""

    depth_tol: float = 0.10
    parallel_tol: float = 0.10

    def __post_init__(self):
        _check_numbers(self, "outcome", ("depth_tol", "parallel_tol"), allow_zero=False)


@dataclass(frozen=True)
class SimilarTolerance:
    """``~``: relative tolerance of two means, and the number of standard errors of their difference."""

    rtol: float = 0.35
    z: float = 2.0

    def __post_init__(self):
        _check_numbers(self, "similar", ("rtol", "z"), allow_zero=True)


@dataclass(frozen=True)
class ClaimSet:
    """The claims of a claims file with its tolerances."""

    claims: tuple[dict, ...]
    outcome: OutcomeTolerance
    similar: SimilarTolerance

    def for_plan(self, scale_n: float, scale_p: float) -> list[dict]:
        """The claims about the plan ``(scale_n, scale_p)``."""
        return [c for c in self.claims if np.allclose(c["plan"], (scale_n, scale_p))]


def _check_claim(c: Mapping[str, Any], i: int) -> dict:
    c = dict(c)
    where = f"claims file: claim {i} ({c.get('text', '?')!r})"
    for key in ("text", "kind", "plan"):
        if key not in c:
            raise ValueError(f"{where} has no {key!r}")
    if c["kind"] not in KINDS:
        raise ValueError(f"{where}: kind must be one of {KINDS}, got {c['kind']!r}")
    plan = c["plan"]
    if not (
        isinstance(plan, (list, tuple)) and len(plan) == 2 and all(isinstance(v, (int, float)) and v > 0 for v in plan)
    ):
        raise ValueError(f"{where}: plan must be [scale_n, scale_p] (numbers > 0), got {plan!r}")
    c["plan"] = (float(plan[0]), float(plan[1]))
    if c["kind"] in ("ordering", "similar"):
        if c.get("metric") not in METRICS:
            raise ValueError(f"{where}: metric must be one of {METRICS}, got {c.get('metric')!r}")
    if c["kind"] == "ordering":
        if not isinstance(c.get("relation"), str) or "<" not in c["relation"]:
            raise ValueError(f"{where}: an ordering needs a relation such as 'a < b ~ c', got {c.get('relation')!r}")
    else:
        m = c.get("methods")
        if not (isinstance(m, (list, tuple)) and m and all(isinstance(x, str) for x in m)):
            raise ValueError(f"{where}: kind {c['kind']} needs methods: [token, ...]")
        if c["kind"] == "similar" and len(m) < 2:
            raise ValueError(f"{where}: 'similar' needs at least two methods")
        c["methods"] = list(m)
    if c["kind"] in ("fails", "succeeds"):
        c.setdefault("direction", "both")
        if c["direction"] not in DIRECTIONS:
            raise ValueError(f"{where}: direction must be one of {DIRECTIONS}, got {c['direction']!r}")
    return c


def load_claims(path: str | Path) -> ClaimSet:
    """Read a claims file (``conf/claims/sculpt.yaml``): ``outcome``, ``similar`` and ``claims``."""
    from omegaconf import OmegaConf

    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"claims file {p} is missing")
    d = OmegaConf.to_container(OmegaConf.load(p), resolve=True) or {}
    unknown = set(d) - {"outcome", "similar", "claims"}
    if unknown:
        raise ValueError(f"claims file {p}: unknown keys {sorted(unknown)} (known: outcome, similar, claims)")
    try:
        outcome = OutcomeTolerance(**(d.get("outcome") or {}))
        sim = SimilarTolerance(**(d.get("similar") or {}))
    except TypeError as exc:
        raise ValueError(f"claims file {p}: {exc}") from None
    claims = tuple(_check_claim(c, i) for i, c in enumerate(d.get("claims") or []))
    return ClaimSet(claims=claims, outcome=outcome, similar=sim)


# --------------------------------------------------------------- the outcome
def task_success(status: str, dev_n: float, dev_p: float, tol: OutcomeTolerance, direction: str = "both") -> bool:
    """The task outcome of one execution (defined once): it fails when it diverged, or when
    its depth (``direction`` normal/both) or parallel (parallel/both) deviation from the plan
    is beyond the tolerance."""
    if status != "ok" or not (np.isfinite(dev_n) and np.isfinite(dev_p)):
        return False
    ok_n = dev_n <= tol.depth_tol
    ok_p = dev_p <= tol.parallel_tol
    return bool({"both": ok_n and ok_p, "normal": ok_n, "parallel": ok_p}[direction])


# ------------------------------------------------------------------ metrics
@dataclass(frozen=True)
class Stats:
    mean: float  # inf when any seed diverged
    sd: float
    n: int
    n_diverged: int


def metric_stats(cells: pd.DataFrame, metric: str) -> dict[str, Stats]:
    """Mean, sd and count over seeds of ``metric`` per method ``token``; a method with a
    diverged seed gets ``mean = inf`` (it ranks after every finite error)."""
    out = {}
    for tok, g in cells.groupby("token", sort=False):
        v = g[metric].to_numpy(float)
        bad = (g["status"].to_numpy() != "ok") | ~np.isfinite(v)
        nd = int(bad.sum())
        good = v[~bad]
        mean = float(np.inf) if nd or not len(good) else float(good.mean())
        sd = float(good.std(ddof=1)) if len(good) > 1 else 0.0
        out[str(tok)] = Stats(mean=mean, sd=sd, n=len(v), n_diverged=nd)
    return out


def similar(a: Stats, b: Stats, tol: SimilarTolerance) -> bool:
    """Two methods' means are similar: within ``rtol`` of the larger, or within ``z`` standard
    errors of their difference (the seeds' spread). A diverged method is similar to none."""
    if not (np.isfinite(a.mean) and np.isfinite(b.mean)):
        return False
    diff = abs(a.mean - b.mean)
    if diff <= tol.rtol * max(abs(a.mean), abs(b.mean)):
        return True
    se = math.sqrt(a.sd**2 / max(a.n, 1) + b.sd**2 / max(b.n, 1))
    return diff <= tol.z * se


def _fmt(tok: str, st: Stats | None) -> str:
    if st is None:
        return f"{tok} (not run)"
    if st.n_diverged:
        return f"{tok} (diverged {st.n_diverged}/{st.n})"
    return f"{tok} ({st.mean:.3g})"


def _parse_relation(relation: str) -> list[list[list[str]]]:
    """``"a < b ~ c, d"`` -> groups (by ``<``) of ``~``-chains of ``,``-lists."""
    return [
        [[x.strip() for x in chain.split(",") if x.strip()] for chain in re.split(r"~", g)] for g in relation.split("<")
    ]


def _judge_ordering(claim, stats, tol) -> tuple[bool | None, str]:
    groups = _parse_relation(claim["relation"])
    names = [x for g in groups for ch in g for x in ch]
    missing = [n for n in names if n not in stats]
    ours = " < ".join(
        _fmt(n, stats.get(n)) for n in sorted(set(names), key=lambda n: stats[n].mean if n in stats else np.inf)
    )
    if missing:
        return None, ours
    held = True
    for g in groups:  # inside a group, the members of different ~-chains must be similar
        for ca, cb in itertools.combinations(g, 2):
            if not all(similar(stats[a], stats[b], tol) for a in ca for b in cb):
                held = False
    flat = [[x for ch in g for x in ch] for g in groups]
    for a, b in zip(flat, flat[1:]):
        if not max(stats[x].mean for x in a) < min(stats[x].mean for x in b):
            held = False
    return held, ours


def _judge_similar(claim, stats, tol) -> tuple[bool | None, str]:
    m = claim["methods"]
    if any(x not in stats for x in m):
        return None, ", ".join(_fmt(x, stats.get(x)) for x in m)
    held = all(similar(stats[a], stats[b], tol) for a, b in itertools.combinations(m, 2))
    parts = []
    for a, b in itertools.combinations(m, 2):
        sa, sb = stats[a], stats[b]
        if np.isfinite(sa.mean) and np.isfinite(sb.mean):
            rel = (
                abs(sa.mean - sb.mean) / max(abs(sa.mean), abs(sb.mean)) if max(abs(sa.mean), abs(sb.mean)) > 0 else 0.0
            )
            se = math.sqrt(sa.sd**2 / max(sa.n, 1) + sb.sd**2 / max(sb.n, 1))
            parts.append(
                f"{_fmt(a, sa)} vs {_fmt(b, sb)}: differ by {100 * rel:.0f} % (tolerance {100 * tol.rtol:.0f} %), "
                f"{abs(sa.mean - sb.mean) / se:.1f} SE"
                if se > 0
                else f"{_fmt(a, sa)} vs {_fmt(b, sb)}: differ by {100 * rel:.0f} % (tolerance {100 * tol.rtol:.0f} %)"
            )
        else:
            parts.append(f"{_fmt(a, sa)} vs {_fmt(b, sb)}")
    return held, "; ".join(parts)


def _judge_outcome(claim, cells, tol) -> tuple[bool | None, str]:
    want_fail = claim["kind"] == "fails"
    direction = claim["direction"]
    held, parts = True, []
    for tok in claim["methods"]:
        g = cells[cells.token == tok]
        if not len(g):
            return None, f"{tok} (not run)"
        ok = [task_success(r.status, r.dev_n, r.dev_p, tol, direction) for r in g.itertuples()]
        n, n_fail = len(ok), len(ok) - sum(ok)
        div = int((g.status != "ok").sum())
        off_n = int(((g.status == "ok") & ~(g.dev_n <= tol.depth_tol)).sum())
        off_p = int(((g.status == "ok") & ~(g.dev_p <= tol.parallel_tol)).sum())
        failed = n_fail > n / 2
        if failed != want_fail:
            held = False
        dn = g.dev_n[g.status == "ok"]
        dp = g.dev_p[g.status == "ok"]
        dev = (
            f"; depth off by {100 * dn.median():.0f} %, parallel by {100 * dp.median():.0f} % (median)"
            if len(dn)
            else ""
        )
        parts.append(
            f"{tok} failed {n_fail}/{n} ({direction}: diverged {div}, depth beyond {100 * tol.depth_tol:.0f} % "
            f"{off_n}, "
            f"parallel beyond {100 * tol.parallel_tol:.0f} % {off_p}{dev})"
        )
    return held, "; ".join(parts)


def judge_claim(claim: Mapping[str, Any], cells: pd.DataFrame, claims: ClaimSet) -> tuple[bool | None, str]:
    """Judge one claim on the per-seed results of its plan.

    Parameters
    ----------
    claim : dict
        A checked claim (see :func:`load_claims`).
    cells : pandas.DataFrame
        One row per method and seed on the claim's plan: ``token`` (e.g. ``gwdl2``),
        ``status`` (``ok`` / ``diverged``), ``E_n``, ``E_p`` (m^2), ``dev_n``, ``dev_p``
        (see :func:`lfd.experiments.sculpt_generalize.plan_deviation`).
    claims : ClaimSet
        For the tolerances.

    Returns
    -------
    held : bool or None
        ``None`` when a method the claim names was not run.
    ours : str
        What we measured, in words and numbers.
    """
    kind = claim["kind"]
    if kind == "ordering":
        return _judge_ordering(claim, metric_stats(cells, claim["metric"]), claims.similar)
    if kind == "similar":
        return _judge_similar(claim, metric_stats(cells, claim["metric"]), claims.similar)
    return _judge_outcome(claim, cells, claims.outcome)


def held_label(held: bool | None) -> str:
    return "not run" if held is None else ("held" if held else "not held")


# ------------------------------------------------ ordering claims on means
def evaluate_claim(relation: str, means: dict[str, float], approx: float = 1.5) -> tuple[bool, str]:
    """Check an ordering claim such as ``"lwpr ~ gwdl3 < lr, lwr"`` on ``means``.

    Groups separated by ``<`` must be ordered (every member of a group below
    every member of the next); inside a group, members joined by ``~`` must be
    within a factor ``approx`` of each other, members joined by ``,`` are free.

    Returns
    -------
    held : bool
    ours : str
        Our ordering of the named methods, e.g. ``"gwdl3 (0.0012) < lwpr (0.0031) < ..."``.
    """
    groups = [g.strip() for g in relation.split("<")]
    names_in = []
    held = True
    parsed = []
    for g in groups:
        approx_members = [m.strip() for m in re.split(r"~", g)]
        members = []
        for am in approx_members:
            members.append([x.strip() for x in am.split(",") if x.strip()])
        flat = [x for m in members for x in m]
        names_in += flat
        parsed.append((members, flat))
        for x in flat:
            if x not in means or not np.isfinite(means[x]):
                held = False
    if held:
        for members, _ in parsed:
            if len(members) > 1:
                vals = [means[m[0]] for m in members]
                if max(vals) > approx * min(vals):
                    held = False
        for (_, a), (_, b) in zip(parsed, parsed[1:]):
            if max(means[x] for x in a) >= min(means[x] for x in b):
                held = False
    ours = " < ".join(
        f"{n} ({means[n]:.3g})" if n in means and np.isfinite(means[n]) else f"{n} (failed)"
        for n in sorted(
            set(names_in), key=lambda n: means.get(n, np.inf) if np.isfinite(means.get(n, np.inf)) else np.inf
        )
    )
    return held, ours


# ------------------------------------- deformable ordering claims on per-seed values
#: Keys of one deformable claim (``conf/claims/<study>.yaml``).
DEFORMABLE_CLAIM_KEYS = ("text", "scene", "stage", "metric", "relation")


@dataclass(frozen=True)
class DeformableClaims:
    """The ordering claims of a deformable study's claims file and the tolerance they are judged with."""

    claims: tuple[dict, ...]
    similar: SimilarTolerance


def load_deformable_claims(path: str | Path) -> DeformableClaims:
    """Read a deformable study's claims file (``conf/claims/rope_tighten.yaml``): ``similar`` and ``claims``.

    Each claim has ``text``, ``scene`` (a scene label such as ``length_m=1.3``, or ``default``),
    ``stage``, ``metric`` and ``relation`` (``"ours < force_default_gains < kinematic"``). A file
    with claims must state its ``similar:`` block (``rtol``, ``z``): the tolerance is part of
    what a claim says.
    """
    from omegaconf import OmegaConf

    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"claims file {p} is missing")
    d = OmegaConf.to_container(OmegaConf.load(p), resolve=True) or {}
    unknown = set(d) - {"similar", "claims"}
    if unknown:
        raise ValueError(f"claims file {p}: unknown keys {sorted(unknown)} (known: similar, claims)")
    raw = list(d.get("claims") or [])
    if raw and "similar" not in d:
        raise ValueError(
            f"claims file {p}: add a 'similar: {{rtol: ..., z: ...}}' block (the tolerance its "
            "orderings are judged with; conf/claims/sculpt.yaml has rtol: 0.35, z: 2.0)"
        )
    try:
        sim = SimilarTolerance(**(d.get("similar") or {}))
    except TypeError as exc:
        raise ValueError(f"claims file {p}: similar: {exc}") from None
    claims = []
    for i, c in enumerate(raw):
        c = dict(c)
        where = f"claims file {p}: claim {i} ({c.get('text', '?')!r})"
        if "approx" in c:
            raise ValueError(f"{where}: 'approx' is replaced by the file's similar: block (rtol, z); remove it")
        for key in ("text", "stage", "metric", "relation"):
            if not isinstance(c.get(key), str) or not c[key]:
                raise ValueError(f"{where} needs {key!r} (a string)")
        extra = set(c) - set(DEFORMABLE_CLAIM_KEYS)
        if extra:
            raise ValueError(f"{where}: unknown keys {sorted(extra)} (known: {list(DEFORMABLE_CLAIM_KEYS)})")
        if "<" not in c["relation"]:
            raise ValueError(f"{where}: an ordering needs a relation such as 'ours < kinematic', got {c['relation']!r}")
        c.setdefault("scene", "default")
        claims.append(c)
    return DeformableClaims(claims=tuple(claims), similar=sim)


@dataclass(frozen=True)
class OrderingJudgement:
    """The verdict on one ordering claim judged on per-seed values (:func:`judge_seed_ordering`).

    Attributes
    ----------
    verdict : {"held", "tie", "not held", "not judged"}
        ``tie``: some ``<`` is within ``z`` standard errors (and none is reversed beyond them).
    held : bool or None
        ``verdict == "held"``; ``None`` when not judged.
    ours : str
        The measured ordering with the margin of each ``<`` in standard errors, e.g.
        ``"ours (0.0101) < kinematic (0.0104): 0.3 SE, tie"``.
    margins : tuple of float
        ``(mean_b - mean_a) / SE`` of each ``<`` of the relation, the smallest over its pairs
        (``±inf`` where a mean is infinite or the seeds have no spread); empty when not judged.
    """

    verdict: str
    held: bool | None
    ours: str
    margins: tuple[float, ...] = ()


def _seed_stats(values) -> Stats:
    """Stats of one method's per-seed values; any infinite value makes the mean that infinity."""
    v = np.asarray(values, dtype=float).ravel()
    if np.isnan(v).any():
        raise ValueError(
            "per-seed values must not be NaN (an undefined outcome is inf, a failed cell is counted in n_failed)"
        )
    bad = ~np.isfinite(v)
    if np.isposinf(v).any() and np.isneginf(v).any():
        raise ValueError("per-seed values hold both +inf and -inf: an undefined outcome must be the metric's worst")
    mean = float(v[bad][0]) if bad.any() else float(v.mean())
    sd = float(v[~bad].std(ddof=1)) if (~bad).sum() > 1 else 0.0
    return Stats(mean=mean, sd=sd, n=int(v.size), n_diverged=int(bad.sum()))


def _margin(a: Stats, b: Stats) -> float:
    """``(mean_b - mean_a) / SE`` of the difference; ``±inf`` for an infinite mean or no spread."""
    if not (np.isfinite(a.mean) and np.isfinite(b.mean)):
        return 0.0 if a.mean == b.mean else (np.inf if b.mean > a.mean else -np.inf)
    diff = b.mean - a.mean
    se = math.sqrt(a.sd**2 / a.n + b.sd**2 / b.n)
    if se == 0.0:
        return 0.0 if diff == 0.0 else math.copysign(np.inf, diff)
    return diff / se


def judge_seed_ordering(
    relation: str,
    values: Mapping[str, Any],
    tol: SimilarTolerance,
    n_failed: Mapping[str, int] | None = None,
    undefined: str = "undefined",
) -> OrderingJudgement:
    """Judge an ordering claim (``"ours < force_default_gains < kinematic"``) on per-seed values.

    Each ``<`` holds where the difference of the means exceeds ``tol.z`` standard errors of the
    difference (the seeds' spread of both methods), is a tie within them and is reversed beyond
    them the other way; members joined by ``~`` must be :func:`similar`, members joined by ``,``
    are free. The claim holds when every ``<`` holds and every ``~`` is similar; it is a tie when
    some ``<`` ties and nothing is reversed or dissimilar.

    Parameters
    ----------
    relation : str
    values : mapping ``method -> array_like, shape (n_seeds,)``
        The metric on each seed whose cell finished (``inf`` or ``-inf``: an undefined outcome,
        the metric's worst, e.g. a lost knot's loop diameter). A method absent here was not run.
    tol : SimilarTolerance
        ``z`` for ``<``; ``rtol`` and ``z`` for ``~``.
    n_failed : mapping ``method -> int``, optional
        Cells of a method that did not finish; a method with one is not judged.
    undefined : str
        How an undefined outcome reads (``"knot lost"``).

    Returns
    -------
    OrderingJudgement
    """
    groups = _parse_relation(relation)
    names = list(dict.fromkeys(x for g in groups for ch in g for x in ch))
    failed = {k: int(v) for k, v in (n_failed or {}).items() if int(v) > 0}
    stats = {n: _seed_stats(values[n]) for n in names if n in values and n not in failed and len(np.ravel(values[n]))}

    def fmt(n: str) -> str:
        if n in failed:
            return f"{n} (failed {failed[n]}/{failed[n] + len(np.ravel(values.get(n, [])))})"
        if n not in stats:
            return f"{n} (not run)"
        st = stats[n]
        if st.n_diverged:
            return f"{n} ({undefined} {st.n_diverged}/{st.n})"
        return f"{n} ({st.mean:.3g})"

    order = sorted(names, key=lambda n: (0, stats[n].mean, n) if n in stats else (1, 0.0, n))
    measured = " < ".join(fmt(n) for n in order)
    reason = (
        [f"{n} not run" for n in names if n not in values or (n not in failed and not len(np.ravel(values[n])))]
        + [f"{n} failed on {k} seed(s)" for n, k in failed.items() if n in names]
        + [f"{n} has {stats[n].n} seed (the spread needs 2)" for n in names if n in stats and stats[n].n < 2]
    )
    if reason:
        return OrderingJudgement("not judged", None, f"{measured}; not judged: {', '.join(reason)}")
    dissimilar = False
    for g in groups:  # inside a group, the members of different ~-chains must be similar
        for ca, cb in itertools.combinations(g, 2):
            if not all(similar(stats[a], stats[b], tol) for a in ca for b in cb):
                dissimilar = True
    flat = [[x for ch in g for x in ch] for g in groups]
    margins = tuple(min(_margin(stats[a], stats[b]) for a in ga for b in gb) for ga, gb in zip(flat, flat[1:]))
    if dissimilar or any(m < -tol.z for m in margins):
        verdict = "not held"
    elif any(m <= tol.z for m in margins):
        verdict = "tie"
    else:
        verdict = "held"
    if len(margins) == 1:
        told = f"{margins[0]:.1f} SE"
    else:
        told = "; ".join(f"{', '.join(ga)} < {', '.join(gb)} {m:.1f} SE" for ga, gb, m in zip(flat, flat[1:], margins))
    notes = [
        w
        for w, on in (
            ("'~' not similar", dissimilar),
            ("reversed", any(m < -tol.z for m in margins)),
            ("tie", verdict == "tie"),
        )
        if on
    ]
    ours = f"{measured}: {told}" + (", " + ", ".join(notes) if notes else "")
    return OrderingJudgement(verdict, verdict == "held", ours, margins)
