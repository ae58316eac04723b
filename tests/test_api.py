"""The public API: complete, sorted ``__all__``."""

from __future__ import annotations

import types

import mrcps


def test_all_is_sorted_and_complete() -> None:
    names = mrcps.__all__
    # isort-style order, as ruff's RUF022 keeps it: CONSTANTS, then Classes, then functions
    assert names == sorted(names, key=lambda n: (0 if n.isupper() else 1 if n[0].isupper() else 2, n))
    assert len(names) == len(set(names))
    public = {n for n, v in vars(mrcps).items() if not n.startswith("_") and not isinstance(v, types.ModuleType)}
    assert public <= set(names), public - set(names)
    for n in names:
        assert hasattr(mrcps, n), n
