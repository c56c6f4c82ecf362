"""``datasets.json``: the sha256 of every generated dataset, its version history, and checking
local copies against it.

The manifest sits under the datasets root (``$MINARI_DATASETS_PATH/datasets.json``); the
repository commits a copy for the standard preset (``zoo/datasets.json``) so that anyone who
regenerates the datasets can check they got the same bytes (``mbbench verify``).

Versions. A dataset id ends in ``-vN``, and N goes up whenever the bytes change: the mix stage
asks :func:`version_for` which N a freshly built dataset gets (the N already recorded for the
same sha256, else one past the highest recorded for that name), and :func:`update_manifest`
marks every older version of a name ``superseded_by`` the newest one. Superseded entries stay
in the manifest, so the leaderboard can tell rows measured on an old version (stale) from
current ones.

Equivalent builds. The same zoo and recipe give other bytes on a CPU whose torch kernels
differ (the rollouts amplify last-bit differences of the policies' forward pass). A build whose
fingerprint (:mod:`.fingerprint`) agrees with the published version's within the task's
measured tolerance is that version in every way the benchmark measures: it is stored under
the published id (the user's commands work unchanged), and ``--record-rebuild`` lists its
sha256 under the version's ``equivalent_builds``, so the board counts rows on it as current
while every row still names the bytes it ran on.

Rebuilds. A build that is not equivalent, or that cannot be judged (no fingerprint), can be
published as a *rebuild*: a version of its own (other bytes, another N) whose entry names the
version it rebuilds (``rebuild_of``) and the machine (``built_on``). A rebuild supersedes
nothing and is not what the board measures, so rows on it (a sweep on a machine that cannot
rebuild the board's version) keep a stable, verifiable id without making the board's rows
stale; it is superseded together with the version it rebuilds.

Adopting a rebuild (:func:`adopt_rebuilds`, ``mbbench adopt-rebuild``) makes it the version the
board measures: its ``rebuild_of`` becomes ``rebuilt_from``, so, being the newest version that
is no rebuild, it supersedes the version it rebuilt. That is for a version no machine at hand
can build (and, with no fingerprint, none can prove equivalent): every change of a method would
otherwise leave rows on it that cannot be remade. Rows on the version it was rebuilt from stay
what they were, another build of the same recipe (the board keeps them apart, as rows on a
rebuild), not rows on an older recipe.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from mbbench import storage
from mbbench.atomic import read_json, write_json_atomic
from mbbench.errors import MbbenchError
from mbbench.generate import fingerprint as fingerprints

FORMAT = "mbbench-datasets-v1"
FILENAME = "datasets.json"


def default_path() -> Path:
    return storage.datasets_root() / FILENAME


def read_manifest(path: str | Path | None = None) -> dict[str, Any]:
    """The manifest's entries by dataset id (empty when the file does not exist yet)."""
    path = Path(path) if path is not None else default_path()
    if not path.is_file():
        return {}
    return dict(read_json(path, expect_format=FORMAT, kind="datasets manifest")["datasets"])


def split_version(dataset_id: str) -> tuple[str, int]:
    """``mbbench/hopper/standard-mixed-v2`` -> (``mbbench/hopper/standard-mixed``, 2)."""
    match = re.fullmatch(r"(.+)-v(\d+)", dataset_id)
    if match is None:
        raise MbbenchError(f"dataset id {dataset_id!r} has no -vN version suffix")
    return match.group(1), int(match.group(2))


def version_for(name: str, sha256: str, manifests: Iterable[dict[str, Any]]) -> int:
    """The version of dataset ``name`` (an id without ``-vN``) whose bytes hash to ``sha256``:
    the one already recorded with that hash, else one past the highest recorded (0 if none)."""
    highest = -1
    for entries in manifests:
        for dataset_id, entry in entries.items():
            base, version = split_version(dataset_id)
            if base != name:
                continue
            if entry["sha256"] == sha256:
                return version
            highest = max(highest, version)
    return highest + 1


def update_manifest(entries: dict[str, dict[str, Any]], path: str | Path | None = None) -> Path:
    """Add or replace entries, keeping the others, and mark each name's older versions (and the
    rebuilds of those) as superseded by its newest version that is not a rebuild; the file is
    rewritten atomically."""
    path = Path(path) if path is not None else default_path()
    merged = {**read_manifest(path), **entries}
    _check_rebuilds(merged)
    newest: dict[str, tuple[int, str]] = {}
    for dataset_id, entry in merged.items():
        if "rebuild_of" not in entry:
            base, version = split_version(dataset_id)
            newest[base] = max(newest.get(base, (-1, "")), (version, dataset_id))
    for dataset_id, entry in merged.items():
        latest = newest[split_version(dataset_id)[0]][1]
        merged[dataset_id] = {k: v for k, v in entry.items() if k != "superseded_by"}
        if latest not in (dataset_id, entry.get("rebuild_of")):
            merged[dataset_id]["superseded_by"] = latest
    write_json_atomic(path, {"format": FORMAT, "datasets": dict(sorted(merged.items()))})
    return path


def _check_rebuilds(entries: dict[str, dict[str, Any]]) -> None:
    """Every rebuild, and every adopted one, names a version of its own name that is in the
    manifest and no rebuild."""
    for dataset_id, entry in entries.items():
        for field in ("rebuild_of", "rebuilt_from"):
            original = entry.get(field)
            if original is None:
                continue
            if (original not in entries or "rebuild_of" in entries[original]
                    or split_version(original)[0] != split_version(dataset_id)[0]):
                raise MbbenchError(f"{dataset_id}: {field} {original!r} is not a version of "
                                   "the same dataset in the manifest (or is itself a rebuild)")


def adopt_rebuilds(ids: Iterable[str], path: str | Path) -> dict[str, str]:
    """Make each published rebuild of ``ids`` the version the board measures (see the module
    docstring); return {adopted id: the id it supersedes}. Only a rebuild of a current version
    can be adopted: a rebuild of a superseded one would bring an older recipe back."""
    entries = read_manifest(path)
    current = current_entries(entries)
    adopted: dict[str, dict[str, Any]] = {}
    for dataset_id in ids:
        entry = entries.get(dataset_id)
        if entry is None or "rebuild_of" not in entry:
            raise MbbenchError(f"{dataset_id}: not a published rebuild in {path}")
        if entry["rebuild_of"] not in current:
            raise MbbenchError(f"{dataset_id}: the version it rebuilds, {entry['rebuild_of']}, "
                               "is no longer the current one")
        adopted[dataset_id] = {**{k: v for k, v in entry.items() if k != "rebuild_of"},
                               "rebuilt_from": entry["rebuild_of"]}
    if adopted:
        update_manifest(adopted, path)
    return {i: e["rebuilt_from"] for i, e in adopted.items()}


def other_build_shas(entries: dict[str, dict[str, Any]]) -> set[str]:
    """The sha256 of every other build of a current version's recipe: its published rebuilds,
    and the version an adopted rebuild was rebuilt from. Rows on them are current, but the
    board keeps them apart from the rows on the version itself."""
    current = current_entries(entries)
    shas = {e["sha256"] for e in entries.values() if e.get("rebuild_of") in current}
    return shas | {entries[e["rebuilt_from"]]["sha256"] for e in current.values()
                   if e.get("rebuilt_from") in entries}


def current_entries(entries: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The versions the board measures: no newer version supersedes them and none is a
    rebuild."""
    return {i: e for i, e in entries.items()
            if "superseded_by" not in e and "rebuild_of" not in e}


def current_version(entries: dict[str, dict[str, Any]], name: str) -> str | None:
    """The id of ``name``'s current version (an id without ``-vN``), or None."""
    return next((i for i in current_entries(entries) if split_version(i)[0] == name), None)



def manifest_entry(dataset_id: str, summary: dict[str, Any], extra: dict[str, Any]) -> dict:
    return {"sha256": summary["sha256"], "episodes": summary["episodes"],
            "transitions": summary["steps"], **extra}


def _not_checked_unless_named(entry: dict[str, Any]) -> tuple[str, str] | None:
    """(status, the id it points to) for an entry a plain ``verify`` skips: a superseded
    version or a rebuild, which a machine builds instead of (not besides) the current one."""
    if "superseded_by" in entry:
        return "superseded", entry["superseded_by"]
    if "rebuild_of" in entry:
        return "rebuild", entry["rebuild_of"]
    return None


def record_fingerprint(dataset_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """Compute the fingerprint of the local ``dataset_id`` and write it into its manifest
    entry: only from the very bytes the entry names (a fingerprint of other bytes would
    describe another build)."""
    entries = read_manifest(path)
    if dataset_id not in entries:
        raise MbbenchError(f"{dataset_id}: not in the manifest {path or default_path()}")
    data = storage.load_dataset(dataset_id)
    if data.sha256() != entries[dataset_id]["sha256"]:
        raise MbbenchError(f"{dataset_id}: the local bytes ({data.sha256()[:12]}) are not the "
                           f"published ones ({entries[dataset_id]['sha256'][:12]}); a "
                           "fingerprint must come from the published bytes")
    fp = fingerprints.fingerprint(data)
    update_manifest({dataset_id: {**entries[dataset_id], "fingerprint": fp}}, path)
    return fp


def equivalence(data: Any, entry: dict[str, Any], dataset_id: str) -> tuple[str, str]:
    """(status, detail) of a local build whose bytes differ from ``entry``'s: ``equivalent``
    or ``not-equivalent`` by the fingerprints, naming each statistic outside the task's
    measured tolerance; ``mismatch`` where the entry has no fingerprint to compare with."""
    if "fingerprint" not in entry:
        return "mismatch", (f"no fingerprint recorded for {dataset_id} (a manifest from before "
                            "fingerprints): `mbbench fingerprint ID --record` where its bytes "
                            "verify")
    tolerance = fingerprints.tolerance_for(str(entry.get("task")))
    findings = fingerprints.compare(entry["fingerprint"], fingerprints.fingerprint(data),
                                    tolerance)
    if not findings:
        return "equivalent", f"every statistic within {tolerance:g} standard errors"
    shown = "; ".join(str(f) for f in findings[:5])
    more = f" (+{len(findings) - 5} more)" if len(findings) > 5 else ""
    return "not-equivalent", f"{len(findings)} outside {tolerance:g} SE: {shown}{more}"


def equivalent_version(data: Any, name: str, known: Iterable[dict[str, Any]]) -> str | None:
    """The published current version of ``name`` that ``data`` (a build with bytes of its own)
    is equivalent to by their fingerprints, or None: where no known manifest has a current
    version with a fingerprint, or the task has no measured tolerance, nothing is judged."""
    for entries in known:
        current = current_version(entries, name)
        if current is None or "fingerprint" not in entries[current]:
            continue
        task = str(entries[current].get("task"))
        if task not in fingerprints.read_tolerances():
            return None
        status, _ = equivalence(data, entries[current], current)
        return current if status == "equivalent" else None
    return None


def equivalent_shas(entry: dict[str, Any]) -> set[str]:
    """The sha256 of a version's own bytes and of every equivalent build published with it."""
    return {entry["sha256"], *(b["sha256"] for b in entry.get("equivalent_builds", []))}


def verify(path: str | Path | None = None, ids: list[str] | None = None) -> list[dict[str, str]]:
    """Recompute each listed local dataset's sha256 and compare it with the manifest.

    Returns one row per dataset with ``status`` ``ok``, ``missing`` (not generated here),
    ``equivalent`` / ``not-equivalent`` (other bytes, judged by the fingerprints, see
    :func:`equivalence`), ``mismatch`` (other bytes and no fingerprint to judge them by),
    ``unreadable``, ``superseded`` (an old version) or ``rebuild`` (another machine's build),
    the last two not checked unless named, plus the two hashes and a ``detail``.
    """
    entries = read_manifest(path)
    if not entries:
        raise MbbenchError(f"{path or default_path()}: no manifest or no datasets in it; run "
                           "`mbbench generate` first or pass --manifest")
    unknown = sorted(set(ids or []) - set(entries))
    if unknown:
        raise MbbenchError(f"not in the manifest: {', '.join(unknown)}")
    rows = []
    for dataset_id in ids or sorted(entries):
        expected = entries[dataset_id]["sha256"]
        skipped = _not_checked_unless_named(entries[dataset_id])
        if skipped is not None and not ids:
            rows.append({"id": dataset_id, "status": skipped[0], "expected": expected,
                         "actual": skipped[1]})
            continue
        if not storage.exists(dataset_id):
            rows.append({"id": dataset_id, "status": "missing", "expected": expected,
                         "actual": ""})
            continue
        try:
            data = storage.load_dataset(dataset_id)
        except MbbenchError as exc:  # a corrupt file is a finding, not a crash
            rows.append({"id": dataset_id, "status": "unreadable", "expected": expected,
                         "actual": str(exc)})
            continue
        actual = data.sha256()
        status, detail = (("ok", "") if actual == expected
                          else equivalence(data, entries[dataset_id], dataset_id))
        rows.append({"id": dataset_id, "status": status, "expected": expected,
                     "actual": actual, "detail": detail})
    return rows
