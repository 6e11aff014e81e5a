"""The gallery page: its figures and 3-d scenes show in a real browser, offline; one viewer."""

import base64
import html
import io
import json
import re

import numpy as np
import pytest
import umsgpack

from lielib import viz
from lielib.viz import scene as sc
from tests.pages import Browser
from tools import browser

pytestmark = pytest.mark.book

# The first line of meshcat's main.min.js: a page that holds it has inlined the viewer.
VIEWER_HEADER = "For license information please see main.min.js.LICENSE.txt"
SRCDOC = re.compile(r'\ssrcdoc="[^"]*"')


@pytest.fixture(scope="module")
def chromium():
    # No skip: without a browser the scenes would go unchecked (`make test` installs chromium).
    assert browser.find() is not None, "no chromium: run `.venv/bin/python -m tools.browser`"
    with Browser() as b:
        yield b


@pytest.fixture(scope="module")
def gallery(book_html):
    page = book_html / "book" / "gallery.html"
    assert page.exists(), "the gallery is not in the built book (is it in _toc.yml?)"
    return page


def test_the_viewer_ships_once_and_scenes_stay_small(book_html, gallery):
    shipped = book_html / "_static" / "meshcat" / "main.min.js"
    assert shipped.read_bytes() == sc.VIEWER_JS.read_bytes()
    copies = list(book_html.rglob("main.min.js"))
    assert copies == [shipped]
    inlined = [p for p in book_html.rglob("*.html") if VIEWER_HEADER in p.read_text()]
    assert not inlined, f"pages that inline the viewer: {inlined}"

    text = gallery.read_text()
    frames = re.findall(r'<iframe class="lielib-scene".*?</iframe>', text, re.S)
    assert len(frames) >= 6
    assert all(len(f) < 200_000 for f in frames), [len(f) for f in frames]
    assert len(text) < 1_000_000
    # The viewer registers itself with require.js where a page has it: only frames load it.
    outside = SRCDOC.sub("", text)
    assert "meshcat/main.min.js" not in outside
    assert all("_static/meshcat/main.min.js" in f for f in frames)


def test_the_gallery_has_every_kind_of_figure(gallery):
    text = gallery.read_text()
    figures = re.findall(r'<img[^>]+src="(\.\./_images/[^"]+\.png)"', text)
    assert len(figures) >= 6     # frames, chain, ellipsoids, three views, pose cloud, banana
    for src in figures:
        assert (gallery.parent / src).resolve().is_file(), src
    for title in ("frames and a chain", "ellipsoid and samples", "an uncertain pose",
                  "the banana", "a frame along a screw motion", "the arm sweeping joint 2"):
        assert f'title="{title}"' in text, title


def grey(png):
    """A screenshot as grey levels in [0, 255]."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)


def without_objects(frame):
    """The same scene frame with its objects and animation left out: camera, background and
    grid only, which is all that would show if the scene's own objects failed to draw."""
    srcdoc = html.unescape(re.search(r'srcdoc="([^"]*)"', frame).group(1))
    listing = re.search(r'<script id="lielib-commands" type="application/json">(.*?)</script>',
                        srcdoc).group(1)
    keep = []
    for c in json.loads(listing):
        cmd = umsgpack.unpackb(base64.b64decode(c))
        drawn = cmd["type"] == "set_object" and cmd["path"].startswith("/meshcat/")
        if cmd["type"] == "set_animation" or (drawn and cmd["path"] != "/meshcat/grid"):
            continue
        keep.append(c)
    assert 0 < len(keep) < len(json.loads(listing))
    srcdoc = srcdoc.replace(listing, json.dumps(keep))
    return SRCDOC.sub(lambda m: ' srcdoc="' + srcdoc.replace("&", "&amp;").replace('"', "&quot;")
                      + '"', frame)


def grey(png):
    """A screenshot as grey levels in [0, 255]."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)


def frame_shots(chromium, path):
    page = chromium._browser.new_page(viewport={"width": 1200, "height": 900})
    page.goto(path.resolve().as_uri(), wait_until="load")
    page.wait_for_timeout(1000)
    shots = {}
    for frame in page.query_selector_all("iframe.lielib-scene"):
        frame.scroll_into_view_if_needed()
        page.wait_for_timeout(200)
        shots[frame.get_attribute("title")] = grey(frame.screenshot())
    width = page.query_selector("iframe.lielib-scene").bounding_box()["width"]
    page.close()
    return shots, width


@pytest.mark.browser
@pytest.mark.slow
def test_every_scene_gets_webgl_and_draws(book_html, gallery, chromium, tmp_path):
    report = chromium.open(gallery, settle_ms=1500)
    assert not report.problems(), "\n".join(report.problems())
    assert len(report.scenes) >= 6 and all(v == "ok" for _, v in report.scenes)

    shots, width = frame_shots(chromium, gallery)
    frames = re.findall(r'<iframe class="lielib-scene".*?</iframe>', gallery.read_text(), re.S)
    reference = tmp_path / "reference.html"
    reference.write_text(
        f'<!DOCTYPE html><html data-content_root="{book_html.resolve().as_uri()}/"><body '
        f'style="margin: 0"><div style="width: {width}px">{"".join(map(without_objects, frames))}'
        f'<canvas id="blank" width="{int(width)}" height="400" style="display: block; '
        'background: #fff"></canvas></div></body></html>')
    empty, _ = frame_shots(chromium, reference)
    page = chromium._browser.new_page()
    page.set_content('<canvas width="600" height="400" style="background: #fff"></canvas>')
    blank = grey(page.query_selector("canvas").screenshot())
    page.close()

    assert sorted(empty) == sorted(shots)
    for title, img in shots.items():
        ref = empty[title]
        # Sub-pixel layout may differ by a pixel; compare the common part.
        h, w = min(img.shape[0], ref.shape[0]), min(img.shape[1], ref.shape[1])
        assert h > 300 and w > 500, (title, img.shape, ref.shape)
        img, ref = img[:h, :w], ref[:h, :w]
        assert img.std() > blank.std() + 5.0, f"{title}: as flat as a blank canvas"
        changed = np.mean(np.abs(img - ref) > 24.0)
        assert changed > 0.005, (f"{title}: only {100 * changed:.2f} % of its pixels differ "
                                 "from the same scene without its objects")


@pytest.mark.browser
def test_a_scene_without_its_viewer_is_reported(chromium, tmp_path):
    """The page test fails where it should: a frame whose viewer is missing says so."""
    page = tmp_path / "page.html"
    page.write_text(f'<!DOCTYPE html><html data-content_root="./"><body>'
                    f'{viz.Scene().frame("f").iframe(sc.BOOK_VIEWER)}</body></html>')
    report = chromium.open(page, settle_ms=800)
    assert any("lielib scene" in e for e in report.js_errors), report.js_errors
    assert [v for _, v in report.scenes] == ["no canvas"]


@pytest.mark.browser
def test_a_live_scene_inlines_its_viewer_and_draws(chromium, tmp_path, monkeypatch):
    """Outside a book build (a running notebook) the frame carries the viewer itself."""
    monkeypatch.delenv(sc.VIEWER_ENV, raising=False)
    page = tmp_path / "notebook.html"
    scene = viz.Scene().frame("f").ellipsoid("e", [0, 0, 0.5], np.eye(3) / 50)
    page.write_text(f"<!DOCTYPE html><html><body>{scene._repr_html_()}</body></html>")
    report = chromium.open(page, settle_ms=800)
    assert not report.problems(), report.problems()
    assert [v for _, v in report.scenes] == ["ok"]

