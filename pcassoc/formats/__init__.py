"""File formats at the lowest level, shared by every reader and writer of pcassoc.

One module per format family, each reading and writing columns of arrays with the
project's one-line errors (file, row, column): :mod:`~pcassoc.formats.ply` (binary
little-endian PLY), :mod:`~pcassoc.formats.csv_table` (CSV tables) and
:mod:`~pcassoc.formats.geojson` (RFC 7946 text).  They know files, not pcassoc's types:
they import only :mod:`pcassoc.errors` and :mod:`pcassoc.constants`, so :mod:`pcassoc.io`,
:mod:`pcassoc.export` and :mod:`pcassoc.plot` can all build on them.
"""
