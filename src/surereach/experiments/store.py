"""The results store: SQLite (standard library), one row per finished run.

A row is keyed by (experiment, config_hash, seed) and written, in its own transaction,
the moment the run finishes; a second write of the same key is ignored, so rerunning
or resuming an experiment never duplicates a row. Experiment descriptions are kept
beside the rows, so `surereach report` rebuilds every table and figure from the file
alone.
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path

from ..errors import SurereachError

__all__ = ["ResultStore"]

SCHEMA = """
CREATE TABLE IF NOT EXISTS experiments (
    experiment TEXT NOT NULL, config_hash TEXT NOT NULL, description TEXT NOT NULL, config TEXT NOT NULL,
    created REAL NOT NULL, PRIMARY KEY (experiment, config_hash));
CREATE TABLE IF NOT EXISTS runs (
    experiment TEXT NOT NULL, config_hash TEXT NOT NULL, seed INTEGER NOT NULL, result TEXT NOT NULL,
    finished REAL NOT NULL, PRIMARY KEY (experiment, config_hash, seed));
"""


class ResultStore:
    """An SQLite results database at `path` (created if missing; readonly: opened for
    reading alone, never written, so a read-only file or one shared with others reads)."""

    def __init__(self, path, timeout: float = 30.0, readonly: bool = False) -> None:
        self.path = Path(path)
        parent = self.path.parent if str(self.path.parent) else Path(".")
        if not parent.is_dir():
            raise SurereachError(f"cannot open results database {self.path}: directory {parent} does not exist")
        if readonly and not self.path.is_file():
            raise SurereachError(f"results database {self.path} does not exist")
        try:
            if readonly:
                self._db = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro", timeout=timeout, uri=True)
                self._db.execute("SELECT COUNT(*) FROM runs JOIN experiments USING (experiment, config_hash)")
            else:
                self._db = sqlite3.connect(self.path, timeout=timeout)
                self._db.executescript(SCHEMA)
                self._db.commit()
        except sqlite3.DatabaseError as exc:
            raise self._error(exc) from exc

    def _error(self, exc: Exception) -> SurereachError:
        msg = str(exc)
        if "locked" in msg or "busy" in msg:
            return SurereachError(f"results database {self.path} is locked by another process ({msg}); "
                                  "wait for it to finish or use another --db")
        return SurereachError(f"{self.path} is not a usable surereach results database ({msg}); "
                              "move it away or use another --db")

    def _execute(self, sql: str, args=()) -> list:
        try:
            with self._db:
                return self._db.execute(sql, args).fetchall()
        except sqlite3.DatabaseError as exc:
            raise self._error(exc) from exc

    def register(self, experiment: str, config_hash: str, description: dict, config: dict) -> None:
        self._execute("INSERT OR IGNORE INTO experiments VALUES (?, ?, ?, ?, ?)",
                      (experiment, config_hash, json.dumps(description), json.dumps(config, sort_keys=True),
                       time.time()))

    def done(self, experiment: str, config_hash: str) -> set[int]:
        rows = self._execute("SELECT seed FROM runs WHERE experiment = ? AND config_hash = ?",
                             (experiment, config_hash))
        return {r[0] for r in rows}

    def rows(self, experiment: str, config_hash: str) -> dict[int, dict]:
        """The stored results of one configuration, by seed."""
        rows = self._execute("SELECT seed, result FROM runs WHERE experiment = ? AND config_hash = ?",
                             (experiment, config_hash))
        return {s: json.loads(r) for s, r in rows}

    def insert(self, experiment: str, config_hash: str, seed: int, result: dict) -> bool:
        """Store one finished run; False when that run was stored already."""
        try:
            with self._db:
                cur = self._db.execute("INSERT OR IGNORE INTO runs VALUES (?, ?, ?, ?, ?)",
                                       (experiment, config_hash, int(seed), json.dumps(result), time.time()))
        except sqlite3.DatabaseError as exc:
            raise self._error(exc) from exc
        return cur.rowcount == 1

    def results(self, experiment: str | None = None) -> list[dict]:
        """Every stored run (with its configuration), oldest experiment first."""
        sql = ("SELECT r.experiment, r.config_hash, r.seed, r.result, e.config, e.description FROM runs r "
               "JOIN experiments e USING (experiment, config_hash)")
        args: tuple = ()
        if experiment is not None:
            sql += " WHERE r.experiment = ?"
            args = (experiment,)
        sql += " ORDER BY e.created, r.config_hash, r.seed"
        return [{"experiment": e, "config_hash": h, "seed": s, "result": json.loads(r), "config": json.loads(c),
                 "description": json.loads(d)} for e, h, s, r, c, d in self._execute(sql, args)]

    def rekey(self, hash_of) -> int:
        """Re-key every stored configuration whose hash under `hash_of(config)` differs from
        the stored one (an older hashing rule), rows included; returns how many moved."""
        moved = 0
        for experiment, old, cfg in self._execute("SELECT experiment, config_hash, config FROM experiments"):
            config = json.loads(cfg)
            new = hash_of(config)
            if new == old:
                continue
            try:
                with self._db:
                    self._db.execute("INSERT OR IGNORE INTO experiments SELECT experiment, ?, description, ?, created "
                                     "FROM experiments WHERE experiment = ? AND config_hash = ?",
                                     (new, cfg, experiment, old))
                    self._db.execute("UPDATE OR IGNORE runs SET config_hash = ? WHERE experiment = ? AND "
                                     "config_hash = ?", (new, experiment, old))
                    self._db.execute("DELETE FROM runs WHERE experiment = ? AND config_hash = ?", (experiment, old))
                    self._db.execute("DELETE FROM experiments WHERE experiment = ? AND config_hash = ?",
                                     (experiment, old))
            except sqlite3.DatabaseError as exc:
                raise self._error(exc) from exc
            moved += 1
        return moved

    def count(self) -> int:
        return self._execute("SELECT COUNT(*) FROM runs")[0][0]

    def close(self) -> None:
        self._db.close()
