"""Parsing a URDF with Pinocchio, the C++ parser's console output kept off the terminal."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pinocchio as pin

from bipedctl.errors import URDFError


def model_from_xml(xml: str, source: Path, *root: Any) -> pin.Model:
    """``pin.buildModelFromXML(xml, *root)``, the URDF parser's console output kept.

    The parser (urdfdom, C++) prints its complaints about a malformed file to the
    process's stderr, with its own source locations, before Pinocchio raises: they
    are caught here and the complaint goes into the error instead.

    Raises:
        URDFError: The XML is not a URDF model (naming ``source`` and the complaint).
    """
    with native_stderr() as said:
        try:
            return pin.buildModelFromXML(xml, *root)
        except (RuntimeError, ValueError) as exc:
            failure = exc
    complaint = "; ".join(
        " ".join(line.replace("Error:", "").split())
        for line in said[0].splitlines()
        if line.strip() and not line.strip().startswith("at line ")
    )
    raise URDFError(
        f"Pinocchio cannot parse '{source}': {failure}"
        + (f" (the URDF parser says: {complaint})" if complaint else ""),
        "check that the file is well-formed URDF XML with one root link",
    ) from failure


@contextmanager
def native_stderr() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 in the block; yields [text].

    Python's ``sys.stderr`` is flushed first and left alone; the text is available
    in the yielded list once the block ends.
    """
    said = [""]
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as capture:
        os.dup2(capture.fileno(), 2)
        try:
            yield said
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            capture.seek(0)
            said[0] = capture.read().decode(errors="replace")
