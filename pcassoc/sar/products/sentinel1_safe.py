"""Finding one annotation XML of a Sentinel-1 product: in a SAFE folder (or beside its
``manifest.safe``), in a SAFE ``.zip``, or beside a lone annotation file, by swath and
polarisation as its file name states them
(``annotation/s1?-<swath>-<type>-<pol>-….xml``).
"""

from __future__ import annotations

import logging
import re
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

from ...errors import ProductError
from .sentinel1_xml import read_bytes

__all__ = ["annotation_bytes", "annotation_key", "find_annotation"]

# The Sentinel-1 reader's logger: its messages are filtered and shown under that one name.
log = logging.getLogger("pcassoc.sar.products.sentinel1")

#: s1a-iw1-slc-vv-20220104t170558-20220104t170623-041314-04e951-004.xml
_ANNOTATION_NAME = re.compile(r"^s1[a-d]-([a-z0-9]+)-[a-z0-9]+-([a-z]{2})-.*\.xml$", re.IGNORECASE)


def annotation_key(name: str) -> tuple[str, str] | None:
    """(swath, polarisation) in lower case from an annotation file name, else None."""
    match = _ANNOTATION_NAME.match(name)
    return (match.group(1).lower(), match.group(2).lower()) if match else None


def _choose(candidates: Sequence[str], container: str, swath: str | None,
            polarisation: str | None) -> str:
    """Pick one annotation (by file name) among ``candidates``; log the choice."""
    named = sorted((name for name in candidates if annotation_key(Path(name).name)),
                   key=lambda name: Path(name).name)
    if not named:
        raise ProductError(
            f"{container}: no annotation XML (annotation/s1?-<swath>-<type>-<pol>-….xml) found"
        )
    keys = {name: annotation_key(Path(name).name) for name in named}
    matching = [
        name for name in named
        if (swath is None or keys[name][0] == swath.lower())
        and (polarisation is None or keys[name][1] == polarisation.lower())
    ]
    available = ", ".join(f"{s.upper()}/{p.upper()}" for s, p in dict.fromkeys(keys.values()))
    if not matching:
        raise ProductError(
            f"{container}: no annotation for swath={swath!r} polarisation={polarisation!r}; "
            f"available swath/polarisation: {available}"
        )
    if len(matching) > 1:
        log.info(
            "%s: %d annotations (%s); using %s — pass swath= and polarisation= to choose",
            container, len(matching), available, Path(matching[0]).name,
        )
    return matching[0]


def find_annotation(path: Path, pick: Callable[[list[str], str], str | None],
                    beside: bool = False) -> tuple[bytes, str] | None:
    """Bytes and source name of the annotation ``pick(names, container)`` chooses among
    those of a SAFE folder (or its manifest) or zip; with ``beside``, a lone annotation
    file's folder counts as such a container.  None for a lone file otherwise, or when
    ``pick`` returns None."""
    if path.is_file() and path.name == "manifest.safe":
        path = path.parent
    if path.is_dir() or (beside and path.is_file() and path.suffix.lower() != ".zip"):
        folder = path / "annotation" if path.is_dir() else path.parent
        if not folder.is_dir():
            raise ProductError(f"{path}: no annotation/ folder (expected a Sentinel-1 SAFE folder)")
        name = pick([p.name for p in folder.iterdir() if p.is_file()], str(path))
        return None if name is None else (read_bytes(folder / name), str(folder / name))
    if path.suffix.lower() == ".zip":
        if not path.exists():
            raise ProductError(f"{path}: no such file")
        try:
            with zipfile.ZipFile(path) as archive:
                members = [
                    info.filename for info in archive.infolist()
                    if not info.is_dir() and Path(info.filename).parent.name == "annotation"
                ]
                member = pick(members, str(path))
                return None if member is None else (archive.read(member), f"{path}!{member}")
        except (zipfile.BadZipFile, OSError) as err:
            raise ProductError(f"{path}: not a readable zip archive ({err})") from None
    return None


def annotation_bytes(path: Path, swath: str | None,
                     polarisation: str | None) -> tuple[bytes, str]:
    """The annotation XML's bytes and a source name for messages."""
    found = find_annotation(
        path, lambda names, container: _choose(names, container, swath, polarisation))
    return found if found is not None else (read_bytes(path), str(path))
