"""One error tree: every error mrcps defines is an MrcpsError, with its context as attributes."""

from __future__ import annotations

import importlib
import inspect
import pickle
import pkgutil

import pytest

import mrcps
from mrcps import errors
from mrcps.errors import (
    CheckpointError,
    ConfigError,
    FeedError,
    FrameError,
    LimitError,
    MissingExtraError,
    MrcpsError,
    RuleSyntaxError,
    TransportError,
    cut,
)
from mrcps.limits import LIMITS, check_finite, check_limit


def _modules() -> list[str]:
    names = []
    for info in pkgutil.walk_packages(mrcps.__path__, "mrcps."):
        try:
            importlib.import_module(info.name)
        except ImportError:  # a module of an extra that is not installed here
            continue
        names.append(info.name)
    return names


def test_every_error_class_of_the_project_is_in_the_tree() -> None:
    outside = []
    for name in _modules():
        for cls_name, cls in inspect.getmembers(importlib.import_module(name), inspect.isclass):
            if issubclass(cls, BaseException) and cls.__module__ == name and not issubclass(cls, MrcpsError):
                outside.append(f"{name}.{cls_name}")
    assert outside == []


def test_runtime_errors_are_the_trees_own() -> None:
    from mrcps.runtime import checkpoint, protocol

    assert protocol.FrameError is FrameError and checkpoint.CheckpointError is CheckpointError
    assert issubclass(FrameError, TransportError) and issubclass(FrameError, ValueError)
    assert issubclass(CheckpointError, ConfigError)


@pytest.mark.parametrize(
    "exc",
    [
        RuleSyntaxError("bad", path="a.prs", line=3, column=4),
        FeedError("bad", path="f.jsonl", line=2),
        ConfigError("bad", path="s.toml", key="robot[1].count"),
        LimitError("robots", 5000, 4096, path="s.toml", key="robot"),
        MissingExtraError("render", "Pillow", "drawing a GIF"),
        FrameError("short"),
    ],
)
def test_errors_keep_their_attributes_through_pickling(exc: MrcpsError) -> None:
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc) and str(back) == str(exc) and vars(back) == vars(exc)


def test_context_attributes_and_one_line_messages() -> None:
    err = ConfigError("expected an integer >= 1, got 'x'", path="s.toml", line=4, key="robot[1].count")
    assert (err.path, err.line, err.key, err.option) == ("s.toml", 4, "robot[1].count", None)
    assert str(err) == "s.toml:4: robot[1].count: expected an integer >= 1, got 'x'"
    assert str(ConfigError("must be >= 1", option="--capacity")) == "--capacity: must be >= 1"
    missing = MissingExtraError("distributed", "eclipse-zenoh", "the distributed runtime")
    assert isinstance(missing, ImportError) and (missing.extra, missing.module) == ("distributed", "eclipse-zenoh")
    assert str(missing).endswith("pip install 'mrcps[distributed]'")


def test_limits_are_named_and_checked() -> None:
    assert LIMITS["width"] >= 1024 and LIMITS["robots"] >= 4096 and LIMITS["productions"] >= 10**6
    assert LIMITS["grid"] >= 256 and LIMITS["population"] >= 10**6
    with pytest.raises(LimitError) as info:
        check_limit("productions", 10**7, path="big.prs")
    assert (info.value.limit, info.value.maximum, info.value.path) == ("productions", 10**6, "big.prs")
    assert "a number of more than 60 digits" in str(LimitError("width", 10**5000, 1024))
    for bad in (float("nan"), float("inf"), -float("inf"), "1"):
        with pytest.raises(ConfigError, match="robot_speed"):
            check_finite("robot_speed", bad, key="world.robot_speed")  # type: ignore[arg-type]


def test_cut_keeps_messages_short() -> None:
    assert cut("01") == "'01'" and len(cut("0" * 10**6)) < 80 and "1000000 characters" in cut("0" * 10**6)
    assert errors.QUOTE_LIMIT == 40


def test_huge_widths_are_limit_errors_not_overflows() -> None:
    from mrcps.message_list import bits_to_rows
    from mrcps.mrc.commands import Codebook
    from mrcps.production import ProductionSet

    for build in (
        lambda: ProductionSet((), 10**20),
        lambda: Codebook({"1": "HALT"}, 10**20),
        lambda: bits_to_rows(["01"], 10**20),
    ):
        with pytest.raises(LimitError, match="past the limit of 1,024"):
            build()
