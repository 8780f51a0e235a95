"""The link pairs an SRDF (MoveIt's semantic robot description) says never need a collision check:
its ``<disable_collisions link1= link2=/>`` elements ("Adjacent", "Never", "Default", ...)."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from ....exceptions import FileAccessError, FileFormatError

__all__ = ["MAX_SRDF_BYTES", "disabled_pairs"]

#: The largest SRDF read [bytes] (the Panda's is 9 kB).
MAX_SRDF_BYTES = 10_000_000


def disabled_pairs(srdf: str | os.PathLike) -> frozenset[frozenset[str]]:
    """The link pairs an SRDF's ``<disable_collisions link1= link2=/>`` elements disable.

    Args:
        srdf: The SRDF file.

    Returns:
        Each pair as a frozenset of its two link names.

    Raises:
        FileAccessError: The file does not exist, is not a regular file, is larger than
            :data:`MAX_SRDF_BYTES` or cannot be read.
        FileFormatError: It is not XML.
    """
    path = Path(srdf)
    if not path.is_file():
        raise FileAccessError(f"no SRDF file {path}")
    size = path.stat().st_size
    if size > MAX_SRDF_BYTES:
        raise FileAccessError(f"the SRDF {path} has {size} bytes, more than {MAX_SRDF_BYTES}")
    try:
        root = ET.fromstring(path.read_bytes())
    except OSError as e:
        raise FileAccessError(f"cannot read the SRDF {path}: {e}") from e
    except ET.ParseError as e:
        raise FileFormatError(f"{path}: not an SRDF (XML) file: {e}") from e
    return frozenset(
        frozenset((d.get("link1", ""), d.get("link2", "")))
        for d in root.iter("disable_collisions")
        if d.get("link1") and d.get("link2")
    )
