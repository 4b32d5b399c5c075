"""Element access for the XML files of Sentinel-1 products (annotations, ``.EOF`` orbits):
every lookup that fails raises one :class:`~pcassoc.errors.ProductError` naming the file
and the element path.

Annotation times are UTC with microsecond digits; :meth:`XmlNode.time` parses them
exactly into ``datetime64[ns]`` (never through float seconds).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from ...errors import ProductError

__all__ = ["XmlNode", "parse_xml", "read_bytes", "seconds_since"]

_T = TypeVar("_T")

_ISO_UTC = re.compile(r"^\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(\.\d{1,9})?$")


class XmlNode:
    """An XML element with its file and path, so that every lookup error names both."""

    __slots__ = ("elem", "source", "path")

    def __init__(self, elem: ET.Element, source: str, path: str) -> None:
        self.elem = elem
        self.source = source
        self.path = path

    def _where(self, key: str) -> str:
        return f"{self.path}/{key}" if self.path else key

    def error(self, key: str, problem: str) -> ProductError:
        return ProductError(f"{self.source}: {self._where(key)}: {problem}")

    def child(self, key: str) -> XmlNode:
        elem = self.elem.find(key)
        if elem is None:
            raise self.error(key, "missing element")
        return XmlNode(elem, self.source, self._where(key))

    def children(self, key: str) -> list[XmlNode]:
        return [XmlNode(e, self.source, self._where(key)) for e in self.elem.findall(key)]

    def has(self, key: str) -> bool:
        return self.elem.find(key) is not None

    def text(self, key: str) -> str:
        text = (self.child(key).elem.text or "").strip()
        if not text:
            raise self.error(key, "empty element")
        return text

    def _parsed(self, key: str, parse: Callable[[str], _T], expected: str) -> _T:
        text = self.text(key)
        try:
            return parse(text)
        except ValueError:
            raise self.error(key, f"expected {expected}, got {text!r}") from None

    def float(self, key: str) -> float:
        return self._parsed(key, float, "a number")

    def int(self, key: str) -> int:
        return self._parsed(key, int, "an integer")

    def time(self, key: str, prefix: str = "") -> np.datetime64:
        text = self.text(key)
        value = text[len(prefix):] if prefix and text.startswith(prefix) else text
        if value.endswith("Z"):
            value = value[:-1]
        if not _ISO_UTC.match(value):
            raise self.error(
                key, f"expected a UTC time like {prefix}2022-01-04T17:05:58.215093, got {text!r}"
            )
        try:
            return np.datetime64(value, "ns")
        except ValueError:
            raise self.error(key, f"invalid UTC time {text!r}") from None

    def ints(self, key: str) -> np.ndarray:
        text = self.child(key).elem.text or ""
        try:
            return np.array([int(v) for v in text.split()], dtype=np.int64)
        except ValueError:
            raise self.error(key, "expected whitespace-separated integers") from None


def _strip_namespaces(root: ET.Element) -> None:
    for elem in root.iter():
        if isinstance(elem.tag, str) and elem.tag.startswith("{"):
            elem.tag = elem.tag.split("}", 1)[1]


def parse_xml(data: bytes, source: str, root_tag: str, what: str) -> XmlNode:
    """Parse ``data``; ProductError unless it is XML with root element ``root_tag``."""
    try:
        root = ET.fromstring(data)
    except ET.ParseError as err:
        raise ProductError(f"{source}: not an XML file ({err}); expected {what}") from None
    _strip_namespaces(root)
    if root.tag != root_tag:
        raise ProductError(
            f"{source}: root element <{root.tag}>, expected <{root_tag}> ({what})"
        )
    return XmlNode(root, source, "")


def read_bytes(path: Path) -> bytes:
    """The bytes of the file at ``path``; ProductError if it is missing, a folder or
    unreadable."""
    if not path.exists():
        raise ProductError(f"{path}: no such file")
    if path.is_dir():
        raise ProductError(f"{path}: is a folder, expected a file")
    try:
        return path.read_bytes()
    except OSError as err:
        raise ProductError(f"{path}: cannot be read ({err.strerror or err})") from None


def seconds_since(times: np.ndarray, reference: np.datetime64) -> np.ndarray:
    """(K,) float64 seconds from ``reference`` to (K,) datetime64 ``times``, through
    whole nanoseconds."""
    return (times - reference).astype("timedelta64[ns]").astype(np.int64) * 1e-9
