"""Checks of the figures the project writes: real PNGs of a plausible size."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

needs_matplotlib = pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None,
                                      reason="matplotlib not installed (the test extra has it)")

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
MIN_PNG_BYTES = 10_000   # a blank 1000 x 500 figure is a few kB; a drawn one is tens of kB


def png_size(path: Path) -> tuple[int, int]:
    """Width and height (px) from a PNG's IHDR chunk, after checking the signature."""
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, f"{path.name} is not a PNG"
    assert data[12:16] == b"IHDR"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def check_pngs(paths: list[Path], expected: list[Path]) -> None:
    """paths are exactly the expected files, each a PNG of at least 400 x 300 px with something drawn."""
    assert paths == expected
    for p in paths:
        assert p.is_file(), p
        w, h = png_size(p)
        assert w >= 400 and h >= 300, (p.name, w, h)
        assert p.stat().st_size > MIN_PNG_BYTES, (p.name, p.stat().st_size)
