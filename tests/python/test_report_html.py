"""calib_circles --report-html on a small synthetic board set, judged the way a person sees it: the
page is self-contained, every figure decodes to a drawn (not blank) image, and headless Chromium
loads every figure and paints it where the page lays it out (a screenshot, compared with the
figure). Then the same report for every real circle-grid set in ../shared/datasets, each loaded
in Chromium. Skipped when the CLIs are not built, chromium is absent (Debian package `chromium`,
installed by scripts/setup.sh) or, for the real sets, the datasets are absent."""

from __future__ import annotations

import base64
import html
import json
import math
import os
import pathlib
import re
import shutil
import subprocess

import cv2
import numpy as np
import pytest

import circlemetry as cm
from conftest import SOURCE_DIR, cli

FIGURES = ("fig-coverage", "fig-residuals", "fig-histogram", "fig-view-rms", "fig-uncertainty")
WARNING_KINDS = {"parameter_undetermined", "no_uncertainty", "corner_not_covered",
                 "too_few_tilted_views", "outlier_view"}
WINDOW_WIDTH = 1400


def chromium() -> str:
    path = shutil.which("chromium") or "/usr/bin/chromium"
    if not pathlib.Path(path).exists():
        pytest.skip("chromium not installed (Debian package `chromium`; scripts/setup.sh adds it)")
    return path


def run_chromium(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([chromium(), "--headless", "--no-sandbox", "--disable-gpu",
                           "--hide-scrollbars", "--force-device-scale-factor=1",
                           "--run-all-compositor-stages-before-draw",
                           "--virtual-time-budget=10000", *args],
                          capture_output=True, text=True, timeout=180)


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    root = tmp_path_factory.mktemp("report_html")
    cm.BoardSpec(rows=5, cols=7, spacing_mm=10.0, diameter_mm=5.0).save(str(root / "board.yaml"))
    subprocess.run([str(cli("synth_board")), "--preset", "paper_mild_quarter", "--board",
                    str(root / "board.yaml"), "--views", "6", "--seed", "11", "--noise-dn", "1",
                    "-q", "--out", str(root / "boards")], check=True)
    r = subprocess.run([str(cli("calib_circles")), "--board", str(root / "boards/board.yaml"),
                        "--compare", "zhang", "--out", str(root / "camera.json"),
                        "--report-html", str(root / "report"), str(root / "boards")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return root / "report" / "report.html"


def figure_sources(page: str) -> dict[str, str]:
    return dict(re.findall(r'<img id="([^"]+)"[^>]*? src="data:image/png;base64,([^"]+)"', page))


def ink(image: np.ndarray) -> float:
    """Fraction of pixels that are not (nearly) white."""
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    return float(np.mean(gray < 245))


def test_the_page_is_self_contained_and_every_figure_is_drawn(report: pathlib.Path) -> None:
    page = report.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>")
    # Nothing is fetched: no links, scripts or remote sources; every image is a PNG data URI.
    for forbidden in ("http://", "https://", "<script", "<link", "url("):
        assert forbidden not in page, forbidden
    assert all(s.startswith("data:image/png;base64,") for s in re.findall(r'src="([^"]*)"', page))
    sources = figure_sources(page)
    assert sorted(sources) == sorted(FIGURES)
    for name, data in sources.items():
        image = cv2.imdecode(np.frombuffer(base64.b64decode(data), np.uint8), cv2.IMREAD_COLOR)
        assert image is not None, name
        assert image.shape[1] >= 600 and image.shape[0] >= 300, (name, image.shape)
        # Drawn on: axes, labels and data cover several percent; blank or nearly blank fails.
        assert ink(image) > 0.03, (name, ink(image))
        # More than black text on white: the data are drawn in colour.
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        assert np.mean(hsv[..., 1] > 80) > 0.002, name


def test_the_page_names_its_numbers(report: pathlib.Path) -> None:
    page = report.read_text(encoding="utf-8")
    camera = json.loads((report.parent.parent / "camera.json").read_text())
    # The comparison table carries the written camera's values, ours first, then Zhang.
    table = re.search(r'<table id="comparison".*?</table>', page, re.S)
    assert table is not None
    fx_row = re.search(r"<tr><th>fx</th>(.*?)</tr>", table.group(0))
    assert fx_row is not None
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", fx_row.group(1))
    assert float(cells[0]) == pytest.approx(camera["K"][0][0], abs=1e-4)
    assert "<th>zhang</th>" in table.group(0)
    # ... and says whether OpenCV alone (its own start) would have reached Zhang's minimum.
    alone = re.search(r'<p id="unseeded-opencv"[^>]*>(.*?)</p>', page, re.S)
    assert alone is not None and alone.group(1).startswith("zhang: OpenCV alone"), page[-3000:]
    assert "reaches the same minimum" in alone.group(1) or "would not have" in alone.group(1)
    # Every warning says why and what to do.
    warnings = re.findall(r'<li class="warning" data-kind="([^"]+)"[^>]*>(.*?)</li>', page, re.S)
    assert warnings or 'id="no-warnings"' in page
    for kind, text in warnings:
        assert kind in WARNING_KINDS
        assert "What to do: " in text


def probe(report: pathlib.Path) -> dict:
    """Layout and load state of every <img> as Chromium sees it: a copy of the page with a script
    that writes them into the DOM after the load event, read back with --dump-dom."""
    page = report.read_text(encoding="utf-8")
    script = """<script>
window.addEventListener('load', () => {
  const images = [...document.images].map(i => ({
    id: i.id, complete: i.complete, natural: [i.naturalWidth, i.naturalHeight],
    rect: [i.getBoundingClientRect().left + window.scrollX,
           i.getBoundingClientRect().top + window.scrollY,
           i.getBoundingClientRect().width, i.getBoundingClientRect().height]}));
  const pre = document.createElement('pre');
  pre.id = 'probe';
  pre.textContent = JSON.stringify({images: images,
                                    height: document.documentElement.scrollHeight});
  document.body.appendChild(pre);
});
</script>"""
    probe_page = report.with_name("probe.html")
    probe_page.write_text(page.replace("</body>", script + "</body>"), encoding="utf-8")
    r = run_chromium(f"--window-size={WINDOW_WIDTH},6000", "--dump-dom", probe_page.as_uri())
    found = re.search(r'<pre id="probe">(.*?)</pre>', r.stdout, re.S)
    assert found, f"no probe in Chromium's DOM: {r.stderr[-2000:]}"
    return json.loads(html.unescape(found.group(1)))


def test_chromium_loads_and_paints_every_figure(report: pathlib.Path) -> None:
    layout = probe(report)
    images = {i["id"]: i for i in layout["images"]}
    assert sorted(images) == sorted(FIGURES)
    sources = figure_sources(report.read_text(encoding="utf-8"))
    for name, i in images.items():
        assert i["complete"] and i["natural"][0] > 0 and i["natural"][1] > 0, i

    height = max(6000, int(layout["height"]) + 20)
    shot = report.with_name("screenshot.png")
    r = run_chromium(f"--window-size={WINDOW_WIDTH},{height}", f"--screenshot={shot}",
                     report.as_uri())
    assert shot.exists(), r.stderr[-2000:]
    screen = cv2.imread(str(shot), cv2.IMREAD_COLOR)
    assert screen is not None and screen.shape[1] == WINDOW_WIDTH
    for name, i in images.items():
        x, y, w, h = (math.floor(v + 0.5) for v in i["rect"])
        assert w >= 300 and h >= 200, (name, i["rect"])
        assert x >= 2 and x + w + 2 <= screen.shape[1] and y + h + 2 <= screen.shape[0], \
            (name, i["rect"])
        assert ink(screen[y:y + h, x:x + w]) > 0.03, (name, ink(screen[y:y + h, x:x + w]))
        # What is painted there is this figure (not a broken-image icon or another figure). The
        # layout has fractional positions that Chromium snaps to pixels: allow 2 px of shift.
        figure = cv2.imdecode(np.frombuffer(base64.b64decode(sources[name]), np.uint8),
                              cv2.IMREAD_GRAYSCALE)
        figure = cv2.resize(figure, (w, h), interpolation=cv2.INTER_AREA).astype(float).ravel()
        gray = cv2.cvtColor(screen, cv2.COLOR_BGR2GRAY).astype(float)
        correlation = max(
            np.corrcoef(figure, gray[y + dy:y + dy + h, x + dx:x + dx + w].ravel())[0, 1]
            for dy in range(-2, 3) for dx in range(-2, 3))
        assert correlation > 0.99, (name, correlation)


@pytest.mark.parametrize("extra, words", [
    (["--report-depth-mm", "800"], ["--report-depth-mm needs --report-html"]),
    (["--report-html", "{root}/r", "--report-depth-mm", "-5"], ["--report-depth-mm"]),
    (["--report-html", "{root}/board.yaml"], ["--report-html", "board.yaml"]),
])
def test_bad_report_options_are_refused_before_the_work(report: pathlib.Path, tmp_path: pathlib.Path,
                                                        extra: list[str], words: list[str]) -> None:
    root = report.parent.parent
    before = report.read_bytes()
    r = subprocess.run([str(cli("calib_circles")), "--board", str(root / "boards/board.yaml"),
                        "--out", str(tmp_path / "c.json"),
                        *[e.format(root=root) for e in extra], str(root / "boards")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    for w in words:
        assert w in r.stderr, r.stderr
    assert not (tmp_path / "c.json").exists() and report.read_bytes() == before


# The real circle-grid sets: tests/cpp/real_circle_sets.h (board specs from each folder's README),
# and the BoofCV 2016 stills and movie frames (their README.txt). Only images of the set's main
# size: OpenCV's circles12.png is of another camera. (name, folder, files, board.yaml)
REAL_SETS = [
    ("opencv_circles_7x7", "opencv_extra_cameracalibration_2013/circles",
     [f"circles{i}.png" for i in range(1, 15) if i != 12], "symmetric_circles", 7, 7, 10, 5),
    ("opencv_acircles_7x13", "opencv_extra_cameracalibration_2013/asymmetric_circles",
     [f"acircles{i}.png" for i in (1, 2, 3)], "asymmetric_circles", 13, 7, 10, 6),
    ("opencv_acircles_5x5", "opencv_extra_cameracalibration_2013/asymmetric_circles",
     [f"acircles{i}.png" for i in (4, 5, 6)], "asymmetric_circles", 5, 5, 10, 6),
    ("opencv_acircles_3x9", "opencv_extra_cameracalibration_2013/asymmetric_circles",
     [f"acircles{i}.png" for i in (7, 8, 9)], "asymmetric_circles", 9, 3, 10, 6),
    ("boofcv_regular_8x10", "boofcv_data_calibration/mono/Sony_DSC-HX5V_CircleRegular",
     [f"image0000{i}.jpg" for i in range(6)], "symmetric_circles", 8, 10, 25, 15),
    ("boofcv_hexagonal_24x14", "boofcv_data_calibration/mono/Sony_DSC-HX5V_CircleHexagonal",
     [f"image0{i}.jpg" for i in range(1, 8)], "hexagonal_circles", 24, 14, 12, 10),
    ("industrial_10x10",
     "industrial_calibration_modified_circle_grid_10x10/test_set_10x10/images",
     [f"{i}.png" for i in range(15)], "symmetric_circles", 10, 10, 25.4, 12),
    ("boofcv2016_asym_stills", "boofcv_2016_circle_asym_and_regular_movie/asymmetric_stills",
     [f"image0{i}.jpg" for i in range(1, 10)], "asymmetric_circles", 5, 4, 30, 20),
    ("boofcv2016_regular_movie", "boofcv_2016_circle_asym_and_regular_movie/regular_movie_frames",
     None, "symmetric_circles", 8, 10, 25, 15),  # None: the whole folder
]


def datasets_dir() -> pathlib.Path | None:
    env = os.environ.get("CIRCLEMETRY_DATA")
    if env and pathlib.Path(env).is_dir():
        return pathlib.Path(env)
    beside = SOURCE_DIR.parent / "shared" / "datasets"
    return beside.resolve() if beside.is_dir() else None


@pytest.fixture(scope="module")
def real_reports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, pathlib.Path]:
    data = datasets_dir()
    if data is None:
        pytest.skip("datasets absent: set CIRCLEMETRY_DATA or place shared/datasets beside the "
                    f"checkout (looked in {SOURCE_DIR.parent / 'shared' / 'datasets'})")
    root = tmp_path_factory.mktemp("real_reports")
    pages = {}
    for name, folder, files, pattern, rows, cols, spacing, diameter in REAL_SETS:
        if not (data / folder).is_dir():
            continue
        out = root / name
        out.mkdir()
        (out / "board.yaml").write_text(f"pattern: {pattern}\nrows: {rows}\ncols: {cols}\n"
                                        f"spacing_mm: {spacing}\ndiameter_mm: {diameter}\n")
        images = [str(data / folder / f) for f in files] if files else [str(data / folder)]
        r = subprocess.run([str(cli("calib_circles")), "--board", str(out / "board.yaml"),
                            "--compare", "zhang", "--out", str(out / "camera.json"),
                            "--report-html", str(out / "report"), "-q", *images],
                           capture_output=True, text=True)
        assert r.returncode == 0, f"{name}: {r.stderr}"
        pages[name] = out / "report" / "report.html"
    if not pages:
        pytest.skip(f"none of the real circle-grid sets is in {data}")
    return pages


def test_every_real_set_gets_a_complete_report(real_reports: dict[str, pathlib.Path]) -> None:
    for name, page_path in real_reports.items():
        page = page_path.read_text(encoding="utf-8")
        assert "http://" not in page and "https://" not in page and "<script" not in page, name
        sources = figure_sources(page)
        assert sorted(sources) == sorted(FIGURES), name
        for figure, data in sources.items():
            image = cv2.imdecode(np.frombuffer(base64.b64decode(data), np.uint8), cv2.IMREAD_COLOR)
            assert image is not None and ink(image) > 0.03, (name, figure)
        for kind, text in re.findall(r'<li class="warning" data-kind="([^"]+)"[^>]*>(.*?)</li>',
                                     page, re.S):
            assert kind in WARNING_KINDS and "What to do: " in text, (name, kind)


def test_chromium_loads_every_real_set_report(real_reports: dict[str, pathlib.Path],
                                              tmp_path: pathlib.Path) -> None:
    """One browser run for all sets: an index page holds each report in an iframe, and a script
    reads every iframe's images after the load event (file:// frames need
    --allow-file-access-from-files to be readable from the index)."""
    frames = "\n".join(f'<iframe src="{p.as_uri()}" width="{WINDOW_WIDTH}" height="800"></iframe>'
                       for p in real_reports.values())
    script = """<script>
window.addEventListener('load', () => {
  const out = [...document.querySelectorAll('iframe')].map(f => ({
    src: f.getAttribute('src'),
    images: [...f.contentDocument.images].map(i => [i.id, i.complete, i.naturalWidth,
                                                    i.naturalHeight])}));
  const pre = document.createElement('pre');
  pre.id = 'probe';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""
    index = tmp_path / "index.html"
    index.write_text(f"<!DOCTYPE html><html><body>{frames}{script}</body></html>", encoding="utf-8")
    r = run_chromium("--allow-file-access-from-files", f"--window-size={WINDOW_WIDTH},2000",
                     "--dump-dom", index.as_uri())
    found = re.search(r'<pre id="probe">(.*?)</pre>', r.stdout, re.S)
    assert found, f"no probe in Chromium's DOM: {r.stderr[-2000:]}"
    frames_seen = json.loads(html.unescape(found.group(1)))
    assert len(frames_seen) == len(real_reports)
    for frame, (name, page) in zip(frames_seen, real_reports.items()):
        assert frame["src"] == page.as_uri(), name
        assert sorted(i[0] for i in frame["images"]) == sorted(FIGURES), name
        for figure, complete, width, height in frame["images"]:
            assert complete and width > 0 and height > 0, (name, figure)
