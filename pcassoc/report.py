"""Short human-readable summaries of results (used by the CLI and pipelines)."""

from __future__ import annotations

from collections import Counter

import numpy as np

from .constants import LAS_CLASS_BUILDING, LAS_CLASS_GROUND, Surface
from .facets.footprint_walls import NO_FOOTPRINT, NO_LIDAR, WALLS, FootprintCheck
from .types import Facets, Links

__all__ = ["deformation_summary", "facets_summary", "kind_summary", "links_summary",
           "missing_classes_note", "truth_summary"]


def missing_classes_note(classification: np.ndarray, facets: Facets) -> str | None:
    """Why there are no building or no ground facets, when the points say why: no
    building (class 6) or no ground (class 2) points among ``classification`` (N,) LAS
    classes; None when both kinds of facet are there, or the points hold both classes
    (then the segmentation found no plane large enough)."""
    counts = np.bincount(np.asarray(classification, dtype=np.int64), minlength=256)
    present = ", ".join(f"{c}: {counts[c]:,}" for c in np.flatnonzero(counts)[:8])
    notes = []
    for surfaces, code, word in (((Surface.ROOF, Surface.FACADE), LAS_CLASS_BUILDING,
                                  "building"), ((Surface.GROUND,), LAS_CLASS_GROUND, "ground")):
        if not np.isin(facets.surface, surfaces).any() and counts[code] == 0:
            notes.append(f"no {word} facets: the points read hold no class-{code} ({word}) "
                         "points")
    if not notes:
        return None
    return "; ".join(notes) + f" (their classes and point counts: {present or 'none'})"


def facets_summary(facets: Facets, classification: np.ndarray | None = None) -> str:
    """A few lines: facet counts per surface kind, reconstructed facades, objects, points;
    with the points' (N,) LAS ``classification``, a line on why building or ground facets
    are missing (:func:`missing_classes_note`)."""
    lines = []
    n_objects = len(np.unique(facets.object_id[facets.object_id >= 0]))
    lines.append(f"{len(facets)} facets on {n_objects} buildings, {len(facets.point_xyz)} member points")
    note = None if classification is None else missing_classes_note(classification, facets)
    if note:
        lines.append(f"  {note}")
    for surface in Surface:
        mask = facets.surface == surface
        if not mask.any():
            continue
        recon = mask & facets.reconstructed
        on_footprints = int((recon & np.isin(facets.object_id, list(facets.object_names))).sum())
        parts = [f"{int(recon.sum()) - on_footprints} reconstructed from roof outlines"
                 ] if recon.sum() > on_footprints else []
        parts += [f"{on_footprints} on footprints"] if on_footprints else []
        extra = f" ({', '.join(parts)})" if parts else ""
        area = float(facets.area_m2[mask].sum())
        lines.append(f"  {surface.label:<7} {int(mask.sum()):>5} facets, {area:>10.1f} m²{extra}")
    return "\n".join(lines)


def footprints_summary(check: FootprintCheck, shown: int = 8) -> str:
    """Where the footprints and the LiDAR disagree: footprints without LiDAR building
    points (demolished, or the scan is older) and LiDAR buildings outside every footprint
    (new, or not in the register), naming the first ``shown`` of each."""
    missing = check.footprint_id[check.of(NO_LIDAR)].tolist()
    outside = check.object_id[check.of(NO_FOOTPRINT)].tolist()

    def first(items: list) -> str:
        more = f", … ({len(items) - shown} more)" if len(items) > shown else ""
        return ", ".join(map(str, items[:shown])) + more

    read = int((~check.of(NO_FOOTPRINT)).sum())
    lines = [f"footprints {check.source}: {read} read, {int(check.of(WALLS).sum())} with "
             "LiDAR building points (walls on their edges)"]
    if missing:
        lines.append(f"  {len(missing)} without LiDAR building points: {first(missing)}")
    if outside:
        lines.append(f"  {len(outside)} LiDAR buildings outside every footprint (walls under "
                     f"their roof outlines): objects {first(outside)}")
    return "\n".join(lines)


def links_summary(links: Links, ambiguous_margin: float) -> str:
    """A few lines: linked and unlinked counts (with reasons), links per object and
    surface, and the ambiguous links (runner-up within ``ambiguous_margin`` of B)."""
    n = len(links)
    linked = links.status == "linked"
    lines = [f"{int(linked.sum())} of {n} scatterers linked ({links.method}, gate "
             f"{links.gate_probability:g}, {int(links.n_candidates.sum())} gated candidates)"]
    for reason in sorted(set(links.reason[~linked].tolist())):
        lines.append(f"  unlinked, {reason.replace('_', ' ')}: "
                     f"{int((links.reason == reason).sum())}")
    labels = np.array([s.label for s in Surface])
    per_object: dict[int, Counter] = {}
    for obj, surface in zip(links.object_id[linked].tolist(),
                            labels[links.surface[linked]].tolist()):
        per_object.setdefault(obj, Counter())[surface] += 1
    if per_object:
        lines.append("  links per object and surface:")
    for obj in sorted(per_object, key=lambda o: (o < 0, o)):
        name = f"object {obj}" if obj >= 0 else "no object"
        counts = ", ".join(f"{k} {v}" for k, v in sorted(per_object[obj].items()))
        lines.append(f"    {name:<13} {counts}")
    ambiguous = linked & (links.margin < ambiguous_margin)
    lines.append(f"  ambiguous (runner-up on another object or surface within ΔB < {ambiguous_margin:.2f}): "
                 f"{int(ambiguous.sum())}")
    if links.objects is not None:
        evidence = links.objects
        unsure = linked & evidence.ambiguous
        lines.append(f"  object decided by {links.decide}: {int(unsure.sum())} with a competing "
                     f"object at least 1/{evidence.AMBIGUOUS_RATIO:g} as probable "
                     f"({int((unsure & (evidence.competing_object_id == -1)).sum())} of them "
                     "the street)")
    return "\n".join(lines)


def truth_summary(tables: dict[str, dict[str, tuple[float, float]]], n: int) -> str:
    """Lines scoring ``n`` scatterers against the planted truth.

    ``tables`` maps a label (``""`` for a single unlabelled table, e.g. ``"with
    visibility"``) to ``{method: (share right object, share right facet)}``; within a
    table every method was linked on the same candidates.  The best share of each measure
    in each table is marked ``*`` (ties all marked), so a baseline that wins shows it.
    """
    lines = [f"against the planted truth ({n} scatterers; every method on the same "
             "candidates, * the best of each column):"]
    for label, shares in tables.items():
        indent = "  "
        if label:
            lines.append(f"  {label}:")
            indent = "    "
        best = [max((s[k] for s in shares.values() if np.isfinite(s[k])), default=np.nan)
                for k in (0, 1)]
        for method, values in shares.items():
            marks = ["*" if len(shares) > 1 and np.isfinite(v) and np.isclose(v, b)
                     else " " for v, b in zip(values, best)]
            facet = (f"{100 * values[1]:5.1f} %" if np.isfinite(values[1])
                     else "    — ")
            lines.append(f"{indent}{method:<13} right object {100 * values[0]:5.1f} %"
                         f"{marks[0]} right facet {facet}{marks[1]}")
    return "\n".join(lines)


def kind_summary(kinds: np.ndarray, true_object: np.ndarray,
                 found: dict[str, np.ndarray]) -> str:
    """Lines: per kind of true phase centre (``kinds`` (N,) labels), the share of
    scatterers whose found object (``found``: name → (N,) object ids, -1 the street)
    is the true one, and in the last column the share that is right on building or
    street alone (a house for a house, the street for the street)."""
    names = sorted(set(kinds.tolist()))
    lines = ["right object per kind of phase centre (%; last column: building or street "
             "right):",
             "  " + " " * 13 + "".join(f"{name[:9]:>10}" for name in names)
             + f"{'all':>8}{'b/s':>8}"]
    for method, objects in found.items():
        right = objects == true_object
        cells = "".join(f"{100 * right[kinds == name].mean():10.1f}" for name in names)
        # unlinked (-2) is neither
        either = ((objects >= 0) == (true_object >= 0)) & (objects >= -1)
        lines.append(f"  {method:<13}{cells}{100 * right.mean():8.1f}"
                     f"{100 * either.mean():8.1f}")
    counts = "".join(f"{int((kinds == name).sum()):10d}" for name in names)
    lines.append(f"  {'(scatterers)':<13}{counts}{len(kinds):8d}")
    return "\n".join(lines)


def deformation_summary(result) -> str:
    """A few lines of a :class:`~pcassoc.deformation.ObjectDeformation`: the series, the
    models fitted, and the most seasonal objects (whole-object rows) and the ground, with
    their velocity, annual amplitude and temperature correlation."""
    fit = result.scatterer_fit
    models = Counter(fit.model.tolist())
    lines = [f"deformation: {len(fit)} series of {len(result.dates)} epochs "
             f"({result.dates[0]} … {result.dates[-1]}); models fitted: "
             + ", ".join(f"{name} {models[name]}" for name in
                         ("linear+seasonal", "linear", "none") if models[name])]
    whole = np.flatnonzero((result.surface == "all") & (result.n_scatterers > 0))
    if len(whole):
        # the most seasonal objects first (the paper's church), and always the ground
        amplitude = np.nan_to_num(result.mean_fit.amplitude_m[whole], nan=-1.0)
        order = whole[np.argsort(-amplitude, kind="stable")]
        shown = list(order[:4])
        shown += [g for g in order[4:] if result.object_id[g] < 0]
        lines.append("  per object (mean series; LOS, + towards the sensor), most seasonal "
                     "first:")
        tracks = result.track if result.has_tracks else None
        for g in shown:
            obj = int(result.object_id[g])
            name = f"object {obj}" if obj >= 0 else "no object"
            if tracks is not None:
                name += f" ({tracks[g]})"
            text = (f"    {name:<{13 if tracks is None else 24}} "
                    f"{int(result.n_scatterers[g]):>4} PS, "
                    f"{1000 * result.mean_fit.velocity_m_per_yr[g]:+.1f} mm/yr")
            amplitude_m = result.mean_fit.amplitude_m[g]
            if np.isfinite(amplitude_m):
                text += (f", annual amplitude {1000 * amplitude_m:.1f} mm peaking on day "
                         f"{result.mean_fit.peak_day_of_year[g]:.0f}")
            if np.isfinite(result.correlation[g]):
                text += f", r(temperature) {result.correlation[g]:+.2f}"
            lines.append(text)
    if result.motion is not None:
        lines.append(motion_summary(result))
    return "\n".join(lines)


def motion_summary(result) -> str:
    """One line on the east/up decomposition of an ObjectDeformation's objects."""
    first = np.zeros(len(result), dtype=bool)
    first[result.object_rows()] = True
    motion = result.motion
    done = first & np.isfinite(motion.up_m_per_yr)
    if not done.any():
        notes = Counter(str(n) for n in motion.note[first] if n)
        if set(notes) == {"one track"}:
            return ("  east and up: none: every object is seen by one track (give a table "
                    "per track, --ps A.csv --ps D.csv, to combine them)")
        why = "; ".join(f"{n} on {k} objects" for n, k in notes.most_common(2))
        return f"  east and up: none ({why or 'no members'})"
    tracks = int(motion.n_tracks[done].max())
    flagged = int((motion.tracks_disagree[first] == "yes").sum())
    buildings = first & (result.object_id >= 0)
    ground = " and the ground" if (done & (result.object_id < 0)).any() else ""
    text = (f"  east and up (north taken as zero) of {int((done & buildings).sum())} of "
            f"{int(buildings.sum())} objects{ground} from "
            f"{tracks if tracks > 2 else 'two'} tracks: objects.csv "
            "up_velocity_m_per_yr, east_velocity_m_per_yr")
    if (motion.n_tracks[done] >= 3).any():
        text += f"; tracks disagree on {flagged}"
    annual = motion.up_annual
    if annual is not None and np.isfinite(annual.amplitude_m[done]).any():
        rows = np.flatnonzero(done)
        g = rows[np.nanargmax(annual.amplitude_m[rows])]
        name = f"object {result.object_id[g]}" if result.object_id[g] >= 0 else "the ground"
        text += (f"\n  most seasonal up: {name}, annual amplitude "
                 f"{1000 * annual.amplitude_m[g]:.2f} ± {1000 * annual.amplitude_se_m[g]:.2f}"
                 f" mm peaking on day {annual.peak_day_of_year[g]:.0f} (east "
                 f"{1000 * motion.east_annual.amplitude_m[g]:.2f} mm)")
    return text
