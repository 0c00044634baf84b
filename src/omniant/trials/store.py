"""The campaign's results: an SQLite database, ``DIR/campaign.sqlite`` (stdlib ``sqlite3``).

One row per trial in ``trials``, keyed by the trial's content hash (``trials.campaign.trial_key``):
what was run (``cell``, ``course``, ``course_source``, ``moving``, ``sensors``, ``plant``,
``planner``, ``params``: the grid point as JSON, ``seed``, ``omniant_version``), one column per
metric (``METRICS``: every key a trial's ``result.json`` has besides what was run and its
configuration), and the whole resolved configuration as JSON (``config``) with its digest
(``config_sha256``: the trials of one cell share it). ``meta`` holds the schema version.

Only the coordinating process opens it. The database is in WAL mode, and each row is committed on
its own as it arrives (``synchronous = NORMAL``: a committed row survives the process being killed,
``kill -9`` included; a power cut may lose the last rows, which a rerun runs again). A row is
inserted, never replaced: a key already present is a bug (:class:`DuplicateTrialError`), not a rerun.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from omniant.core.errors import ConfigError

__all__ = ["DB_NAME", "IDENTITY", "METRICS", "SCHEMA_VERSION", "CampaignStore", "DuplicateTrialError"]

DB_NAME = "campaign.sqlite"
SCHEMA_VERSION = 2
"""2: the ``fault`` column and the protective-stop and fault metrics; a schema 1 database gains
them when opened (its rows read None there: they ran without faults, and no stop could come)."""

Kind = Literal["bool", "int", "float", "text"]
_SQL: dict[Kind, str] = {"bool": "INTEGER", "int": "INTEGER", "float": "REAL", "text": "TEXT"}

IDENTITY: dict[str, Kind] = {
    "cell": "text",
    "course": "text",
    "course_source": "text",
    "moving": "bool",
    "sensors": "text",
    "plant": "text",
    "planner": "text",
    "seed": "int",
    "omniant_version": "text",
    "fault": "text",
}
"""What was run: one column each (``params``, the grid point, is a JSON column beside them)."""

METRICS: dict[str, Kind] = {
    "success": "bool",
    "end_reason": "text",
    "collided": "bool",
    "min_distance_m": "float",
    "min_clearance_m": "float",
    "safe_distance_violations": "int",
    "time_s": "float",
    "path_length_m": "float",
    "final_odometry_error_m": "float",
    "max_odometry_error_m": "float",
    "goal_error_m": "float",
    "reverse_manoeuvres": "int",
    "smoothness": "float",
    "infeasible_cycles": "int",
    "control_cycles": "int",
    "cycle_time_ms_median": "float",
    "nominal_success": "bool",
    "nominal_gap_m": "float",
    "protective_stops": "int",
    "stop_cycles": "int",
    "fault_start_s": "float",
    "time_to_stop_s": "float",
    "recovered": "bool",
}
"""Every metric of a trial (``trials.metrics.compute_metrics`` and the nominal run's two), one column
each; a row with a metric not listed here is refused (tests/trials/test_campaign.py runs a trial and
checks the two agree)."""


class DuplicateTrialError(RuntimeError):
    """A trial whose key is already stored was stored again."""


def _encode(value: Any, kind: Kind) -> Any:
    if value is None:
        return None
    if kind == "bool":
        return int(bool(value))
    if kind == "int":
        return int(value)
    if kind == "float":
        return float(value)  # inf is stored as SQLite's infinity; nan as NULL
    return str(value)


def _decode(value: Any, kind: Kind) -> Any:
    if value is None:
        return math.nan if kind == "float" else None
    if kind == "bool":
        return bool(value)
    return value


class CampaignStore:
    """``DIR/campaign.sqlite``, opened (and created) by the coordinating process."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._config_text: dict[str, str] = {}  # config_sha256 -> its stored JSON (one per cell)
        try:
            self._db = sqlite3.connect(path, isolation_level=None)  # autocommit: one transaction per row
            self._db.execute("PRAGMA journal_mode = WAL")
            self._db.execute("PRAGMA synchronous = NORMAL")
            self._create()
        except sqlite3.DatabaseError as e:
            raise ConfigError(str(path), f"not a campaign database: {e}") from None

    def _create(self) -> None:
        columns = [
            "key TEXT PRIMARY KEY",
            *(f"{name} {_SQL[kind]}" for name, kind in IDENTITY.items()),
            "params TEXT NOT NULL",
            *(f"{name} {_SQL[kind]}" for name, kind in METRICS.items()),
            "config_sha256 TEXT NOT NULL",
            "config TEXT NOT NULL",
        ]
        with self._db:
            self._db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            self._db.execute(f"CREATE TABLE IF NOT EXISTS trials ({', '.join(columns)})")
            self._db.execute(
                "INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),)
            )
        (version,) = self._db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        if version == "1":  # the columns schema 2 added
            have = {row[1] for row in self._db.execute("PRAGMA table_info(trials)")}
            with self._db:
                for name, kind in (*IDENTITY.items(), *METRICS.items()):
                    if name not in have:
                        self._db.execute(f"ALTER TABLE trials ADD COLUMN {name} {_SQL[kind]}")
                self._db.execute(
                    "UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION),)
                )
            version = str(SCHEMA_VERSION)
        if version != str(SCHEMA_VERSION):
            raise ConfigError(
                str(self.path),
                f"campaign database schema {version}; this version reads schema {SCHEMA_VERSION}",
            )

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> CampaignStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def keys(self) -> set[str]:
        """The keys of every stored trial."""
        return {k for (k,) in self._db.execute("SELECT key FROM trials")}

    def count(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM trials").fetchone()[0])

    def insert(self, key: str, row: Mapping[str, Any]) -> None:
        """Store one trial (``row``: what was run, its metrics, ``params``, ``config_sha256`` and
        ``config``), committed at
        once. Raises ``DuplicateTrialError`` for a key already stored and ``KeyError`` for a metric of
        ``row`` this schema does not know."""
        unknown = set(row) - set(IDENTITY) - set(METRICS) - {"params", "config_sha256", "config"}
        if unknown:
            raise KeyError(f"metrics without a column in {DB_NAME}: {', '.join(sorted(unknown))}")
        names = ["key", *IDENTITY, "params", *METRICS, "config_sha256", "config"]
        values = [
            key,
            *(_encode(row.get(n), k) for n, k in IDENTITY.items()),
            _json(row.get("params", {})),
            *(_encode(row.get(n), k) for n, k in METRICS.items()),
            str(row["config_sha256"]),
            self._config_json(str(row["config_sha256"]), row["config"]),
        ]
        try:
            self._db.execute(
                f"INSERT INTO trials ({', '.join(names)}) VALUES ({', '.join('?' * len(names))})", values
            )
        except sqlite3.IntegrityError:
            raise DuplicateTrialError(f"trial {key} is already in {self.path}") from None

    def _config_json(self, digest: str, config: Any) -> str:
        """The stored text of ``config``, serialised once per digest (equal digests: equal
        configurations, ``trials.campaign.config_digest``, so the same text)."""
        text = self._config_text.get(digest)
        if text is None:
            text = self._config_text[digest] = _json(config)
        return text

    def rows(self, keys: Sequence[str] | None = None, *, with_config: bool = False) -> list[dict[str, Any]]:
        """The stored rows (``key``, what was run, ``params``, metrics, ``config_sha256``, and with
        ``with_config`` the ``config`` mapping), in the order of ``keys`` (those not stored left out),
        or of insertion when ``keys`` is None."""
        names = ["key", *IDENTITY, "params", *METRICS, "config_sha256", *(["config"] if with_config else [])]
        cursor = self._db.execute(f"SELECT {', '.join(names)} FROM trials ORDER BY rowid")
        found: dict[str, dict[str, Any]] = {}
        for values in cursor:
            row = dict(zip(names, values, strict=True))
            for n, k in (*IDENTITY.items(), *METRICS.items()):
                row[n] = _decode(row[n], k)
            row["params"] = json.loads(row["params"])
            if with_config:
                row["config"] = json.loads(row["config"])
            found[row["key"]] = row
        order: Iterable[str] = found if keys is None else keys
        return [found[k] for k in order if k in found]

    def configs(self, digests: Iterable[str]) -> dict[str, Any]:
        """``{config_sha256: config}`` of the given digests (one stored row's configuration each)."""
        out: dict[str, Any] = {}
        for digest in dict.fromkeys(digests):
            found = self._db.execute("SELECT config FROM trials WHERE config_sha256 = ? LIMIT 1", (digest,))
            (text,) = found.fetchone()
            out[digest] = json.loads(text)
        return out


def _json(value: Any) -> str:
    from omniant.core.files import strict_json

    return strict_json(value, indent=None).rstrip("\n")
