"""A population written out and read back: CSV or JSON, chosen by the file's extension.

One row (CSV) or object (JSON ``"classifiers"``) per macroclassifier: ``condition`` over
``0``/``1``/``#`` (the first input first), ``action``, ``prediction``, ``error``, ``fitness``,
``numerosity``, ``experience``, ``action_set_size``, ``time_stamp``. The JSON file also holds
``inputs``, ``actions`` and ``time`` (the explore problems learned so far); from CSV the time is
the largest time stamp. Read back, a population continues learning or is evaluated.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

from mrcps.errors import ConfigError
from mrcps.files import read_text
from mrcps.limits import MAX_RULE_BYTES
from mrcps.xcs.params import XCSParams
from mrcps.xcs.system import XCS

__all__ = ["COLUMNS", "read_population", "rows", "write_population"]

COLUMNS = (
    "condition",
    "action",
    "prediction",
    "error",
    "fitness",
    "numerosity",
    "experience",
    "action_set_size",
    "time_stamp",
)


def _kind(path: Path) -> str:
    ext = path.suffix.lower()
    if ext not in (".csv", ".json"):
        raise ConfigError(f"{path}: a population file ends in .csv or .json, not {ext or 'nothing'!r}")
    return ext[1:]


def _condition(mask: int, value: int, n: int) -> str:
    return "".join(
        "#" if not (mask >> (n - 1 - j)) & 1 else ("1" if (value >> (n - 1 - j)) & 1 else "0") for j in range(n)
    )


def rows(xcs: XCS) -> list[dict[str, Any]]:
    """The live macroclassifiers as dictionaries with :data:`COLUMNS`."""
    xcs.compact(force=True)
    out = []
    for i in range(xcs.size):
        if xcs.num[i] <= 0:
            continue
        out.append(
            {
                "condition": _condition(int(xcs.mask[i]), int(xcs.value[i]), xcs.n),
                "action": int(xcs.action[i]),
                "prediction": float(xcs.pred[i]),
                "error": float(xcs.err[i]),
                "fitness": float(xcs.fit[i]),
                "numerosity": int(xcs.num[i]),
                "experience": int(xcs.exp[i]),
                "action_set_size": float(xcs.asz[i]),
                "time_stamp": int(xcs.ts[i]),
            }
        )
    return out


def write_population(xcs: XCS, path: str | Path) -> None:
    """Write the population to ``path`` (``.csv`` or ``.json``)."""
    path = Path(path)
    kind = _kind(path)
    data = rows(xcs)
    try:
        if kind == "json":
            doc = {"inputs": xcs.n, "actions": xcs.k, "time": xcs.t, "classifiers": data}
            path.write_text(json.dumps(doc, indent=1) + "\n")
        else:
            with path.open("w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=COLUMNS)
                w.writeheader()
                w.writerows(data)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write the population: {exc.strerror or exc}") from None


def _number(where: str, name: str, raw: Any, integer: bool, low: float) -> float:
    try:
        v = float(raw)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: {name} must be a number, got {raw!r}") from None
    if not math.isfinite(v) or v < low or (integer and v != int(v)):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{where}: {name} must be {kind} >= {low:g}, got {raw!r}")
    return v


def read_population(
    path: str | Path, inputs: int, actions: int, params: XCSParams | None = None, seed: int | None = None
) -> XCS:
    """An XCS for ``inputs`` bits and ``actions`` actions holding the population in ``path``.

    Raises:
        ConfigError: the file cannot be read, or a row is malformed (naming the file, the row and
            the field), or the population does not fit the environment.
    """
    path = Path(path)
    kind = _kind(path)
    text = read_text(path, "population", MAX_RULE_BYTES)
    time = None
    if kind == "json":
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}:{exc.lineno}: not JSON: {exc.msg}") from None
        if not isinstance(doc, dict) or not isinstance(doc.get("classifiers"), list):
            raise ConfigError(f'{path}: expected an object with a "classifiers" list')
        items = [(f"{path}: classifier {j + 1}", c) for j, c in enumerate(doc["classifiers"])]
        if doc.get("time") is not None:
            time = int(_number(f"{path}", "time", doc["time"], True, 0))
    else:
        reader = csv.DictReader(text.splitlines())
        missing = [c for c in COLUMNS[:7] if c not in (reader.fieldnames or [])]
        if missing:
            raise ConfigError(f"{path}:1: missing column(s) {', '.join(missing)}")
        items = [(f"{path}:{j + 2}", r) for j, r in enumerate(reader)]
    p = params or XCSParams()
    xcs = XCS(inputs, actions, p, seed=seed)
    for where, c in items:
        if not isinstance(c, dict):
            raise ConfigError(f"{where}: expected an object")
        cond = c.get("condition")
        if not isinstance(cond, str) or len(cond) != inputs or set(cond) - set("01#"):
            raise ConfigError(f"{where}: condition must be {inputs} characters of 0, 1, #; got {cond!r}")
        mask = int(cond.replace("0", "1").replace("#", "0"), 2)
        value = int(cond.replace("#", "0"), 2)
        a = int(_number(where, "action", c.get("action"), True, 0))
        if a >= actions:
            raise ConfigError(f"{where}: action {a} out of range: the environment has {actions} actions")
        i = xcs.add(
            mask,
            value,
            a,
            _number(where, "prediction", c.get("prediction"), False, -math.inf),
            _number(where, "error", c.get("error"), False, 0),
            _number(where, "fitness", c.get("fitness"), False, 0),
        )
        xcs.num[i] = int(_number(where, "numerosity", c.get("numerosity"), True, 1))
        xcs.exp[i] = int(_number(where, "experience", c.get("experience"), True, 0))
        asz = c.get("action_set_size")
        xcs.asz[i] = _number(where, "action_set_size", asz, False, 0) if asz not in (None, "") else float(xcs.num[i])
        ts = c.get("time_stamp")
        xcs.ts[i] = int(_number(where, "time_stamp", ts, True, 0)) if ts not in (None, "") else 0
    xcs.t = time if time is not None else (int(xcs.ts[: xcs.size].max()) if xcs.size else 0)
    xcs.reindex()
    return xcs
