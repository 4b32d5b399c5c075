"""pcassoc.plot.html: the self-contained 3-D page, checked as text and in a real browser.

The browser tests run headless Chromium (Debian package ``chromium``) on the written file
and skip with a reason when no Chromium is installed.  Headless Chromium without a GPU
draws WebGL with its software rasteriser (SwiftShader), so the 3-D scene is really drawn
and the screenshot is checked for its colours.
"""

from __future__ import annotations

import base64
import dataclasses
import fcntl
import io
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pyproj
import pytest

from pcassoc.errors import InputError
from pcassoc.export.palette import OBJECT_PALETTE
from pcassoc.plot.html import DEFAULT_MAX_ELLIPSOIDS, local_origin, view_html, write_view
from pcassoc.plot.scene import Scene
from conftest import one_line

#: RD New ground coordinates of the synthetic scenes (where WebGL's float32 would blur).
X0, Y0, Z0 = 84_500.0, 447_400.0, 0.0


def building_scene(n: int = 6, *, seed: int = 0, series: bool = True) -> Scene:
    """``n`` scatterers on and around one box-shaped building (10 × 8 m, 12 m high).

    Every third scatterer is on the roof (object 0), every third on the east facade
    (object 1), the others unlinked; the background points lie on the roof and ground.
    """
    rng = np.random.default_rng(seed)
    roof = np.array([[0, 0, 12], [10, 0, 12], [10, 8, 12], [0, 8, 12]], float)
    facade = np.array([[10, 0, 0], [10, 8, 0], [10, 8, 12], [10, 0, 12]], float)
    ground = np.array([[-10, -10, 0], [20, -10, 0], [20, 18, 0], [-10, 18, 0]], float)
    shift = np.array([X0, Y0, Z0])
    kind = np.arange(n) % 3
    link = np.where((kind == 0)[:, None], np.c_[rng.uniform(1, 9, n), rng.uniform(1, 7, n),
                                                np.full(n, 12.0)],
                    np.c_[np.full(n, 10.0), rng.uniform(1, 7, n), rng.uniform(1, 11, n)])
    link[kind == 2] = np.nan
    ps = np.where(np.isnan(link), np.c_[rng.uniform(-5, 15, n), rng.uniform(-5, 13, n),
                                        rng.uniform(0, 5, n)], link + rng.normal(0, 0.4, (n, 3)))
    cov = np.zeros((n, 3, 3))
    cov[:] = np.diag([0.3, 1.5, 0.2]) ** 2
    linked = kind != 2
    dates = np.arange("2007-01-01", "2008-01-01", 35, dtype="datetime64[D]")
    years = (dates - dates[0]).astype(float) / 365.25
    velocity = rng.normal(0, 0.004, n)
    grid = np.stack(np.meshgrid(np.linspace(-10, 20, 31), np.linspace(-10, 18, 29)), -1)
    ground_points = np.c_[grid.reshape(-1, 2), np.zeros(31 * 29)]
    roof_points = np.c_[rng.uniform(0, 10, 200), rng.uniform(0, 8, 200), np.full(200, 12.0)]
    return Scene(
        crs=pyproj.CRS.from_epsg(7415), ps_id=np.array([f"PS{i + 1}" for i in range(n)]),
        ps_xyz=ps + shift, ps_cov=cov,
        status=np.where(linked, "linked", "unlinked"), link_xyz=link + shift,
        facet_id=np.where(kind == 0, 0, np.where(kind == 1, 1, -1)).astype(np.int64),
        object_id=np.where(kind == 0, 0, np.where(kind == 1, 1, -1)).astype(np.int64),
        surface=np.where(kind == 0, "roof", np.where(kind == 1, "facade", "")),
        bhattacharyya=np.where(linked, rng.uniform(0.5, 3.0, n), np.nan),
        margin=np.where(kind == 0, rng.uniform(0.1, 2.0, n), np.nan),
        velocity_m_per_yr=velocity if series else None,
        series_dates=dates if series else None,
        series_m=(velocity[:, None] * years + rng.normal(0, 0.001, (n, len(dates))))
        if series else None,
        facet_outline=(roof + shift, facade + shift, ground + shift),
        facet_id_of_outline=np.array([0, 1, 2]), facet_surface=np.array(["roof", "facade",
                                                                          "ground"]),
        facet_object=np.array([0, 1, -1]),
        points_xyz=np.vstack([ground_points, roof_points]) + shift,
        points_label=np.array(["ground"] * len(ground_points) + ["roof"] * len(roof_points)),
        source="in memory")


def page_json(text: str, element_id: str) -> dict:
    match = re.search(rf'<script type="application/json" id="{element_id}">(.*?)</script>',
                      text, re.S)
    assert match, element_id
    return json.loads(match.group(1))


# -- the page as text ---------------------------------------------------------------------


def decoded(spec: dict) -> np.ndarray:
    return np.frombuffer(base64.b64decode(spec["bdata"]), np.dtype(spec["dtype"]).newbyteorder("<"))


def test_local_origin():
    assert local_origin(np.array([[1.4, 2.6, np.nan]])).tolist() == [1.0, 3.0, 0.0]
    assert local_origin(np.empty((0, 3))).tolist() == [0.0, 0.0, 0.0]


def test_ellipsoids_of_the_most_ambiguous_scatterers():
    scene = building_scene(30)
    data = page_json(view_html(scene, max_ellipsoids=4), "pcassoc-data")
    drawn = decoded(data["ellipsoid_rows"])
    assert drawn.tolist() == sorted(scene.most_ambiguous(4).tolist())
    assert np.nanmax(scene.margin[drawn]) <= np.nanmin(np.delete(scene.margin, drawn))
    # more ellipsoids than linked scatterers: the unlinked ones follow
    data = page_json(view_html(scene, max_ellipsoids=25), "pcassoc-data")
    assert len(decoded(data["ellipsoid_rows"])) == 25


def test_page_is_self_contained_and_deterministic(tmp_path):
    scene = building_scene()
    first = write_view(scene, tmp_path / "view.html")
    second = write_view(scene, tmp_path / "again.html")
    assert first == tmp_path / "view.html"
    assert first.read_bytes() == second.read_bytes()
    text = first.read_text(encoding="utf-8")
    # nothing is fetched when the page opens: no external script, style sheet or frame
    assert not re.search(r"<(script|link|img|iframe)[^>]*(src|href)\s*=", text, re.I)
    assert "plotly.js v" in text and "cdn.plot.ly" not in text.split("</script>")[-1]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_page_holds_the_scene_in_local_coordinates(tmp_path):
    scene = building_scene(9)
    text = view_html(scene, "Delft test")
    figure, data = page_json(text, "pcassoc-figure"), page_json(text, "pcassoc-data")
    assert "<title>Delft test</title>" in text
    assert data["origin_m"] == [X0 + 5.0, Y0 + 4.0, 6.0]
    assert figure["layout"]["scene"]["aspectmode"] == "data"
    names = [t["name"] for t in figure["data"]]
    assert names[:4] == ["ground points", "roof points", "facade facets", "ground facets"]
    assert {"links", "scatterers", "2-sigma ellipsoids"} <= set(names)
    ps = figure["data"][data["traces"]["ps"]]
    assert ps["text"] == [f"PS{i}" for i in range(1, 10)]
    x = decoded(ps["x"])
    np.testing.assert_allclose(x + data["origin_m"][0], scene.ps_xyz[:, 0], atol=1e-3)
    assert data["series_dates"][0] == "2007-01-01"


def test_a_large_scene_stays_bounded(tmp_path):
    small = len(view_html(building_scene(3)).encode())
    text = view_html(building_scene(5000, seed=1))
    data = page_json(text, "pcassoc-data")
    # 5000 scatterers with 11-epoch series and 200 ellipsoids: < 1.5 MB on top of plotly.js
    assert len(text.encode()) - small < 1_500_000
    assert len(decoded(data["ellipsoid_rows"])) == DEFAULT_MAX_ELLIPSOIDS
    capped = page_json(view_html(building_scene(5000, seed=1), max_scatterers=1000,
                                 max_series_values=2200), "pcassoc-data")
    assert len(capped["ids"]) == 1000 and capped["n_total"] == 5000
    slots = decoded(capped["series_slot"])
    assert np.count_nonzero(slots >= 0) == 200   # 2200 values // 11 epochs


def test_ids_cannot_break_out_of_the_page():
    scene = building_scene(3)
    scene = dataclasses.replace(scene, ps_id=np.array(["</script><b>x", "PS2", "PS3"]))
    text = view_html(scene)
    assert "</script><b>" not in text
    assert page_json(text, "pcassoc-data")["ids"][0] == "</script><b>x"


def test_empty_scene_is_a_one_line_error(tmp_path):
    scene = building_scene(3)
    empty = dataclasses.replace(scene, **{k: getattr(scene, k)[:0] for k in (
        "ps_id", "ps_xyz", "ps_cov", "status", "link_xyz", "facet_id", "object_id", "surface",
        "bhattacharyya", "margin", "reason", "runner_up_xyz")}, velocity_m_per_yr=None,
        series_m=None, series_dates=None)
    # the facets alone (a pcassoc facets run) are a page
    assert write_view(empty, tmp_path / "facets.html").stat().st_size > 0
    nothing = dataclasses.replace(empty, facet_outline=(), facet_id_of_outline=np.zeros(0, int),
                                  facet_surface=np.zeros(0, str), facet_object=np.zeros(0, int))
    with pytest.raises(InputError) as err:
        write_view(nothing, tmp_path / "view.html")
    one_line(err, "in memory", "no scatterers and no facets")
    assert not (tmp_path / "view.html").exists()


@pytest.mark.parametrize("where", ["missing/view.html", "folder"])
def test_unwritable_path_is_a_one_line_error(tmp_path, where):
    (tmp_path / "folder").mkdir()
    with pytest.raises(InputError) as err:
        write_view(building_scene(3), tmp_path / where)
    one_line(err, str(tmp_path / where))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"]


def test_bad_limit_is_a_one_line_error():
    with pytest.raises(InputError) as err:
        view_html(building_scene(3), max_ellipsoids=-1)
    one_line(err, "max_ellipsoids", "-1")


# -- the page in a browser ----------------------------------------------------------------


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    pytest.skip("no headless browser: install Debian's chromium (apt-get install chromium)")


def run_chromium(url: str, *action: str, timeout_s: float = 90.0) -> subprocess.CompletedProcess:
    """Headless Chromium on ``url`` with no network (a dead proxy) and a fresh profile.

    ``--virtual-time-budget`` lets the page's scripts and plotly's drawing finish before
    the screenshot or DOM dump; WebGL runs on SwiftShader (no GPU needed).
    """
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--proxy-server=http://127.0.0.1:9", f"--user-data-dir={profile}",
             "--window-size=1200,800", "--virtual-time-budget=10000", *action, url],
            capture_output=True, text=True, timeout=timeout_s, check=False)


def test_browser_draws_the_scene(tmp_path):
    from PIL import Image

    page = write_view(building_scene(30), tmp_path / "view.html")
    traces = {t["name"]: t for t in page_json(page.read_text(encoding="utf-8"),
                                              "pcassoc-figure")["data"]}
    ground_outline = traces["ground facets"]["line"]["color"]
    png = tmp_path / "shot.png"
    started = time.perf_counter()
    result = run_chromium(page.as_uri(), f"--screenshot={png}")
    elapsed_s = time.perf_counter() - started
    assert png.is_file(), result.stderr[-2000:]
    rgb = np.asarray(Image.open(png).convert("RGB")).astype(np.int64)
    assert rgb.shape == (800, 1200, 3)
    plot_area = rgb[120:760, 100:800]       # the 3-D scene; the panel is the right 360 px
    assert plot_area.std() > 10.0
    # colours only WebGL draws there (the legend is left of it): the scatterers and links
    # of objects 0 and 1, the ground facet's outline
    for colour in (OBJECT_PALETTE[0], OBJECT_PALETTE[1],
                   np.array([int(ground_outline[k:k + 2], 16) for k in (1, 3, 5)])):
        close = (np.abs(plot_area - colour.astype(np.int64)) <= 25).all(axis=-1)
        assert close.sum() > 100, (colour, elapsed_s)


def test_browser_opens_the_panel_of_the_scatterer_in_the_address(tmp_path):
    scene = building_scene(6)
    page = write_view(scene, tmp_path / "view.html")
    result = run_chromium(page.as_uri() + "#ps=PS4", "--dump-dom")
    dom = result.stdout
    assert 'data-ps="PS4"' in dom, result.stderr[-2000:]
    panel = dom[dom.index('id="pcassoc-selection"'):dom.index('id="pcassoc-series"')]
    assert "<h1>PS4</h1>" in panel
    assert f"{scene.bhattacharyya[3]:.3f}" in panel and f"{scene.margin[3]:.3f}" in panel
    assert "linked" in panel and "roof" in panel
    assert re.search(r'data-render-ms="\d+"', dom), "plotly did not finish drawing"
    series = dom[dom.index('id="pcassoc-series"'):]
    assert "main-svg" in series                     # the 2-D series chart was drawn


class DevTools:
    """Headless Chromium driven over the DevTools protocol on a pipe (fds 3 and 4, JSON
    messages ended by NUL): written here because no CDP client library is installed,
    and a real mouse click on the WebGL canvas needs one."""

    def __init__(self, url: str):
        self._profile = tempfile.TemporaryDirectory(ignore_cleanup_errors=True)
        commands_read, self._commands = os.pipe()
        self._replies, replies_write = os.pipe()
        # the child's fds 3 and 4 must be these pipes: copies on free fds ≥ 10 (never a
        # fixed number: dup2 onto one would close this process's own fd there, e.g. the
        # multiprocessing resource tracker's pipe, and a later pool would hang)
        high = [fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
                for fd in (commands_read, replies_write)]
        os.close(commands_read)
        os.close(replies_write)

        def child_fds():
            os.dup2(high[0], 3)
            os.dup2(high[1], 4)

        self._process = subprocess.Popen(
            [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--proxy-server=http://127.0.0.1:9", f"--user-data-dir={self._profile.name}",
             "--window-size=1200,800", "--remote-debugging-pipe", "about:blank"],
            pass_fds=(3, 4), preexec_fn=child_fds, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        for fd in high:
            os.close(fd)
        self._count, self._buffer, self._session = 0, b"", None
        target = next(t for t in self.send("Target.getTargets")["targetInfos"]
                      if t["type"] == "page")
        self._session = self.send("Target.attachToTarget", targetId=target["targetId"],
                                  flatten=True)["sessionId"]
        self.send("Page.navigate", url=url)
        started = time.perf_counter()
        while not self.js("document.getElementById('pcassoc-plot').dataset.renderMs"):
            assert time.perf_counter() - started < 60, "the page did not finish drawing"
            time.sleep(0.1)
        time.sleep(0.3)  # one more frame

    def send(self, method: str, **params):
        self._count += 1
        message = {"id": self._count, "method": method, "params": params}
        if self._session:
            message["sessionId"] = self._session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        while True:
            while b"\0" not in self._buffer:
                chunk = os.read(self._replies, 1 << 20)
                assert chunk, "chromium closed the DevTools pipe"
                self._buffer += chunk
            raw, self._buffer = self._buffer.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._count:
                assert "error" not in reply, reply["error"]
                return reply["result"]

    def js(self, expression: str):
        return self.send("Runtime.evaluate", expression=expression,
                         awaitPromise=True)["result"].get("value")

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        png = base64.b64decode(self.send("Page.captureScreenshot")["data"])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int64)

    def click(self, x: int, y: int) -> str:
        """Click at (x, y) CSS px; the panel's text after it.  plotly's 3-D click fires
        while the button is down (on the next frame), so the press is held a moment."""
        self.send("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y)
        time.sleep(0.3)
        self.send("Input.dispatchMouseEvent", type="mousePressed", x=x, y=y, button="left",
                  buttons=1, clickCount=1)
        time.sleep(0.3)
        self.send("Input.dispatchMouseEvent", type="mouseReleased", x=x, y=y, button="left",
                  buttons=0, clickCount=1)
        time.sleep(0.3)
        return self.js("document.getElementById('pcassoc-selection').textContent")

    def close(self):
        self._process.kill()
        self._process.wait()
        os.close(self._commands)
        os.close(self._replies)
        self._profile.cleanup()


def _pixels(image: np.ndarray, colour, tolerance: int = 20) -> np.ndarray:
    """(K, 2) (row, column) of the pixels of the 3-D scene (not the legend, not the panel)
    within ``tolerance`` of ``colour``."""
    mask = (np.abs(image - np.asarray(colour, dtype=np.int64)) <= tolerance).all(axis=-1)
    mask[:, :100] = False
    mask[:, -400:] = False
    return np.argwhere(mask)


def test_browser_click_on_a_scatterer_and_its_ellipsoid_opens_its_panel(tmp_path):
    from scipy.spatial import cKDTree

    _chromium()
    scene = building_scene(6)
    # PS4 alone in object 5's colour (pink), the most ambiguous (its ellipsoid the only
    # one drawn), with a round 1 m (2 m at 2 sigma) ellipsoid
    object_id, margin, cov = scene.object_id.copy(), scene.margin.copy(), scene.ps_cov.copy()
    object_id[3], margin[3], cov[3] = 5, 0.05, np.eye(3)
    scene = dataclasses.replace(scene, object_id=object_id, margin=margin, ps_cov=cov)
    page = write_view(scene, tmp_path / "view.html", max_ellipsoids=1)
    browser = DevTools(page.as_uri())
    try:
        assert "PS4" not in browser.js("document.getElementById('pcassoc-selection').textContent")
        pink = OBJECT_PALETTE[5]
        before = browser.screenshot()
        marker = _pixels(before, pink)
        assert len(marker) > 10
        # the marker (or its link line, the same scatterer): the pink pixel nearest their middle
        y, x = marker[np.argmin(((marker - np.median(marker, axis=0)) ** 2).sum(axis=1))]
        text = browser.click(int(x), int(y))
        assert text.startswith("PS4") and f"{scene.bhattacharyya[3]:.3f}" in text, text
        assert browser.js("location.hash") == "#ps=PS4"
        browser.js("history.replaceState(null, '', '#'); document.getElementById("
                   "'pcassoc-selection').textContent = ''")
        # the ellipsoid: the pixels it shades (its opacity set to 0 for a second picture),
        # well inside it and away from the marker and the line
        plot = "document.getElementById('pcassoc-plot')"
        trace = page_json(page.read_text(encoding="utf-8"), "pcassoc-data")["traces"]["ellipsoids"]
        browser.js(f"Plotly.restyle({plot}, {{opacity: 0}}, [{trace}]).then(() => 1)")
        time.sleep(0.3)
        without = browser.screenshot()
        browser.js(f"Plotly.restyle({plot}, {{opacity: 0.3}}, [{trace}]).then(() => 1)")
        time.sleep(0.3)
        shaded = np.abs(before - without).sum(axis=-1) > 30
        shaded[:, :100] = shaded[:, -400:] = False
        from scipy.ndimage import binary_erosion

        inside = np.argwhere(binary_erosion(shaded, iterations=4))
        distance, _ = cKDTree(marker).query(inside)
        far = inside[distance >= 10]
        assert len(far) > 10, (len(inside), len(marker))
        y, x = far[len(far) // 2]
        text = browser.click(int(x), int(y))
        assert text.startswith("PS4"), text
        # an id that is not on the page, from the address
        browser.js("location.hash = '#ps=nobody'")
        time.sleep(0.2)
        assert browser.js("document.getElementById('pcassoc-selection').textContent") == \
            "No scatterer nobody on this page."
    finally:
        browser.close()
