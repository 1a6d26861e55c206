"""The leaderboard site: built by `snakemake all`, from bundles that merge, checked in headless Chromium.

Three real workflow runs on the embedded dataset: A (SeqSLAM and SAD, the whole workflow, with loop
closure and a route map of its GPS logs), B (HOG, the same dataset copied from A, the same route
map) and C (SAD on a changed dataset: another seed).
"""

from __future__ import annotations

import functools
import html
import http.server
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import urllib.request
from pathlib import Path

import pandas as pd
import pytest

from ci_helpers import skip_unless_ci
from workflow_helpers import TINY_BENCHMARK, make_project, snakemake

REPO = Path(__file__).resolve().parents[1]
PLACEBENCH = [sys.executable, "-m", "placebench.cli"]
HOSTILE = "<script>alert(1)</script>"


def _run(root: Path, *targets: str) -> None:
    result = snakemake(root, *targets)
    assert result.returncode == 0, result.stderr[-3000:]


def _placebench(*args) -> subprocess.CompletedProcess:
    return subprocess.run([*PLACEBENCH, *map(str, args)], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("site")
    # The route map's logs must exist when the workflow starts: the dataset is generated first.
    route = {"dataset": "embedded", "logs": {"summer": "summer.gps.csv", "winter": "winter.gps.csv"}}
    a = make_project(base / "a", benchmark={**TINY_BENCHMARK, "adapters": ["seqslam", "sad"], "route_map": route})
    _run(a, "resources/embedded/dataset.json")
    _run(a, "all")
    no_loops = {k: v for k, v in TINY_BENCHMARK.items() if k != "loop_closure"}
    b = make_project(base / "b", benchmark={**no_loops, "adapters": ["hog"], "route_map": route})
    shutil.copytree(a / "resources" / "embedded", b / "resources" / "embedded")
    _run(b, "results/bundles/tiny")
    c = make_project(base / "c", benchmark={**no_loops, "adapters": ["sad"]}, duration_s=30)
    _run(c, "results/bundles/tiny")
    return {"a": a, "b": b, "c": c, "base": base}


def _cells(page: str, table_id: str) -> list[list[str]]:
    body = page.split(f"id='{table_id}'", 1)[1].split("</table>", 1)[0].split("<tbody>", 1)[1]
    return [re.findall(r"<td[^>]*>(.*?)</td>", row) for row in body.split("</tr>") if "<td" in row]


def test_all_writes_the_site_with_the_leaderboard_and_raw_results(runs):
    site = runs["a"] / "site"
    index = (site / "index.html").read_text()
    page = (site / "tiny" / "index.html").read_text()
    assert "href='tiny/index.html'" in index and "Tiny embedded route" in index
    metrics = pd.read_parquet(runs["a"] / "results" / "tables" / "tiny" / "metrics.parquet")
    full = metrics[(metrics["protocol"] == "seasons") & (metrics["view"] == "full")]
    # The matrix cell of each adapter is its AUC-PR mean over the two season pairs.
    for adapter, label in (("sad", "SAD"), ("seqslam", "SeqSLAM")):
        mean = full[full["adapter"] == adapter]["auc_pr"].mean()
        row = re.search(rf"<td class='text'>{label}</td><td data-v='([^']+)'>", index)
        assert row and float(row.group(1)) == pytest.approx(mean, abs=1e-12)
    ranked = [cells[2] for cells in _cells(page, "leaderboard")]
    order = full.groupby("label")["auc_pr"].mean().sort_values(ascending=False).index.tolist()
    assert ranked == order
    # Raw results are the workflow's own tables, as Parquet and CSV.
    pd.testing.assert_frame_equal(pd.read_parquet(site / "tiny" / "metrics.parquet"), metrics)
    queries = pd.read_parquet(runs["a"] / "results" / "tables" / "tiny" / "queries.parquet")
    assert len(pd.read_csv(site / "tiny" / "matches.csv")) == len(queries)
    for link in re.findall(r"(?:href|src)='([^']+)'", page):
        if link == "data:,":  # the empty icon, so that no browser asks for /favicon.ico
            continue
        assert "://" not in link and (site / "tiny" / link).resolve().is_file(), link
    commit = json.loads((runs["a"] / "results" / "bundles" / "tiny" / "bundle.json").read_text())["provenance"]
    assert html.escape(commit["git_commit"]) in page
    assert f"git checkout {commit['git_commit'].removesuffix('-dirty')} &amp;&amp; snakemake -j2" in page


def _column(page: str, table_id: str, heading: str) -> list[tuple[str, str]]:
    """(data-v, shown text) of every cell of one column of a table of ``page``."""
    head = page.split(f"id='{table_id}'", 1)[1].split("</thead>", 1)[0]
    index = [html.unescape(h) for h in re.findall(r"<th[^>]*>(.*?)</th>", head)].index(heading)
    body = page.split(f"id='{table_id}'", 1)[1].split("</table>", 1)[0].split("<tbody>", 1)[1]
    return [re.findall(r"<td(?: data-v='([^']*)')?[^>]*>(.*?)</td>", row)[index]
            for row in body.split("</tr>") if "<td" in row]


def _benchmark_rows(root: Path, adapter: str) -> list[dict]:
    """The Snakemake benchmark files of ``adapter``'s match jobs on the ranked protocol, as rows."""
    files = sorted((root / "logs" / "benchmarks" / "matches" / "tiny" / "seasons").glob(f"*/{adapter}.tsv"))
    return [pd.read_csv(f, sep="\t").iloc[0].to_dict() for f in files]


def test_costs_are_what_the_runs_measured_and_stay_out_of_the_tables(runs):
    a = runs["a"]
    record = json.loads((a / "results" / "costs" / "tiny.json").read_text())
    # seasons pairs of the tiny benchmark, 7 views per job; one tile per case, so one job per pair
    query_frames = sum(len(pd.read_parquet(a / "results" / "cases" / "tiny" / "seasons" / pair / "query.parquet"))
                       for pair in ("summer-winter", "summer-dusk"))
    for adapter in ("seqslam", "sad"):
        rows = _benchmark_rows(a, adapter)
        assert len(rows) == 2
        cost = record["adapters"][adapter]
        assert cost["seconds_per_query"] == pytest.approx(sum(r["s"] for r in rows) / (7 * query_frames))
        assert cost["peak_memory_mb"] == pytest.approx(max(r["max_rss"] for r in rows))
        # both compare 64x32 grey images of one byte a pixel (SeqSLAM's patch-normalised)
        assert cost["descriptor_bytes"] == 64 * 32
    # one describe job per traversal the ranked pairs use at their rate: summer (the database of
    # both pairs) through 3 column windows (full, the crops' columns 8-55 and the offset view's
    # 0-37), winter and dusk (each a query) through 7 (full, one per crop shift, the offset view's)
    describe = [pd.read_csv(f, sep="\t").iloc[0]["s"] for f in
                sorted((a / "logs" / "benchmarks" / "features" / "tiny").glob("*/1fps/sad.tsv"))]
    sides = {(pair, side): pd.read_parquet(a / "results" / "cases" / "tiny" / "seasons" / pair / f"{side}.parquet")
             for pair in ("summer-winter", "summer-dusk") for side in ("db", "query")}
    summer = set(sides["summer-winter", "db"]["frame_index"]) | set(sides["summer-dusk", "db"]["frame_index"])
    described = 3 * len(summer) + 7 * (len(sides["summer-winter", "query"]) + len(sides["summer-dusk", "query"]))
    assert len(describe) == 3
    assert record["adapters"]["sad"]["encode_seconds_per_frame"] == pytest.approx(sum(describe) / described)
    assert record["machine"]["cores"] == os.cpu_count() and record["machine"]["cpu"].strip()
    hog = json.loads((runs["b"] / "results" / "costs" / "tiny.json").read_text())["adapters"]["hog"]
    assert hog["descriptor_bytes"] == 7 * 3 * 4 * 9 * 4  # 7 x 3 blocks of 2 x 2 cells, 9 bins, float32
    # the bundle carries the record with its machine; the result tables have no cost in them
    bundle = json.loads((a / "results" / "bundles" / "tiny" / "bundle.json").read_text())
    assert bundle["costs"]["machine"] == record["machine"] and bundle["costs"]["adapters"] == record["adapters"]
    assert sorted(p.name for p in (a / "results" / "tables" / "tiny").iterdir()) == [
        "curves.csv", "curves.parquet", "metrics.csv", "metrics.parquet", "queries.parquet"]
    board = pd.read_csv(a / "reports" / "tiny" / "leaderboard.csv")
    assert not [c for c in board.columns if "time" in c or "memory" in c or "bytes" in c]
    # the leaderboard of the site shows them: milliseconds per query, bytes per frame
    page = (a / "site" / "tiny" / "index.html").read_text()
    labels = [cells[2] for cells in _cells(page, "leaderboard")]
    times = _column(page, "leaderboard", "match time per query (ms)")
    for label, (value, _) in zip(labels, times):
        adapter = {"SAD": "sad", "SeqSLAM": "seqslam"}[label]
        assert float(value) == pytest.approx(1000 * record["adapters"][adapter]["seconds_per_query"])
    assert [shown for _, shown in _column(page, "leaderboard", "descriptor bytes")] == ["2048"] * 2
    assert [shown for _, shown in _column(page, "leaderboard", "cost machine")] == ["m1", "m1"]
    assert html.escape(record["machine"]["cpu"]) in page
    # neither adapter fits: the record says so and the leaderboard has no fit columns
    assert [record["adapters"][a]["fit_seconds"] for a in ("seqslam", "sad")] == [None, None]
    assert "fit time (s)" not in page and "fit peak memory" not in page


def test_merged_bundles_keep_the_machine_of_each_row(runs, tmp_path):
    other = tmp_path / "other-machine"
    shutil.copytree(runs["b"] / "results" / "bundles" / "tiny", other)
    meta = json.loads((other / "bundle.json").read_text())
    meta["costs"]["machine"] = {"cpu": "Example CPU 9000", "cores": 64, "platform": "Linux-example"}
    (other / "bundle.json").write_text(json.dumps(meta))
    out = tmp_path / "site"
    result = _placebench("publish", runs["a"] / "results" / "bundles" / "tiny", other, "-o", out)
    assert result.returncode == 0, result.stderr
    page = (out / "tiny" / "index.html").read_text()
    labels = [cells[2] for cells in _cells(page, "leaderboard")]
    machines = dict(zip(labels, (shown for _, shown in _column(page, "leaderboard", "cost machine"))))
    assert machines["SAD"] == machines["SeqSLAM"] != machines["HOG"]
    own = json.loads((runs["a"] / "results" / "costs" / "tiny.json").read_text())["machine"]
    legend = page.split("Machines: ", 1)[1].split("</p>", 1)[0]
    assert f"{machines['HOG']}: Example CPU 9000, 64 cores" in legend
    assert f"{machines['SAD']}: {html.escape(own['cpu'])}, {own['cores']} cores" in legend
    times = dict(zip(labels, (float(v) for v, _ in _column(page, "leaderboard", "match time per query (ms)"))))
    assert times["HOG"] == pytest.approx(1000 * meta["costs"]["adapters"]["hog"]["seconds_per_query"])


def test_the_page_shows_the_pareto_picture_distance_matrices_and_route_map(runs, tmp_path):
    out = tmp_path / "site"
    result = _placebench("publish", runs["a"] / "results" / "bundles" / "tiny",
                         runs["b"] / "results" / "bundles" / "tiny", "-o", out)
    assert result.returncode == 0, result.stderr
    page = (out / "tiny" / "index.html").read_text()
    assert "<img src='pareto.png'" in page and (out / "tiny" / "pareto.png").stat().st_size > 0
    assert "Not measured, so not drawn" not in page  # every adapter here has a describe stage
    # a bundle whose record lacks a figure (as one of an adapter with only match() would): named, not drawn
    unmeasured = tmp_path / "unmeasured"
    shutil.copytree(runs["a"] / "results" / "bundles" / "tiny", unmeasured)
    meta = json.loads((unmeasured / "bundle.json").read_text())
    meta["costs"]["adapters"]["sad"]["descriptor_bytes"] = None
    (unmeasured / "bundle.json").write_text(json.dumps(meta))
    result = _placebench("publish", unmeasured, "-o", tmp_path / "site-unmeasured")
    assert result.returncode == 0, result.stderr
    assert ("Not measured, so not drawn: SAD (descriptor bytes)."
            in (tmp_path / "site-unmeasured" / "tiny" / "index.html").read_text())
    # each picture is the declared output of the rule that drew it, carried through the bundle
    matrix = out / "tiny" / "figures" / "loops-summer+winter-sad.png"
    assert "src='figures/loops-summer+winter-sad.png'" in page
    assert matrix.read_bytes() == (runs["a"] / "reports" / "tiny" / "loops" / "summer+winter-sad.png").read_bytes()
    # a distance matrix per case of the ranked protocol and per algorithm with a describe stage
    for pair in ("summer-winter", "summer-dusk"):
        for describer in ("seqslam", "sad", "hog"):
            name = f"pair-seasons-{pair}-{describer}.png"
            assert f"src='figures/{name}'" in page, name
        assert ((out / "tiny" / "figures" / f"pair-seasons-{pair}-sad.png").read_bytes()
                == (runs["a"] / "reports" / "tiny" / "matrices" / "seasons" / pair / "sad.png").read_bytes())
    assert "src='figures/route_map.png'" in page
    assert ((out / "tiny" / "figures" / "route_map.png").read_bytes()
            == (runs["a"] / "reports" / "tiny" / "route_map.png").read_bytes())
    alone = tmp_path / "alone"
    result = _placebench("publish", runs["c"] / "results" / "bundles" / "tiny", "-o", alone)
    assert result.returncode == 0, result.stderr
    page = (alone / "tiny" / "index.html").read_text()
    # C has no loop closure and no route map, but its pair has its distance matrix
    assert "<h2>Distance matrices</h2>" not in page and "Route map" not in page
    assert "src='figures/pair-seasons-summer-winter-sad.png'" in page


def test_two_runs_with_different_adapters_merge_into_one_leaderboard(runs, tmp_path):
    out = tmp_path / "site"
    result = _placebench("publish", runs["a"] / "results" / "bundles" / "tiny",
                         runs["b"] / "results" / "bundles" / "tiny", "-o", out)
    assert result.returncode == 0, result.stderr
    page = (out / "tiny" / "index.html").read_text()
    labels = sorted(cells[2] for cells in _cells(page, "leaderboard"))
    assert labels == ["HOG", "SAD", "SeqSLAM"]
    metrics = pd.read_parquet(out / "tiny" / "metrics.parquet")
    assert sorted(metrics["adapter"].unique()) == ["hog", "sad", "seqslam"]
    hog = pd.read_parquet(runs["b"] / "results" / "tables" / "tiny" / "metrics.parquet")
    hog_full = hog[(hog["protocol"] == "seasons") & (hog["view"] == "full")]["auc_pr"].mean()
    row = next(cells for cells in _cells(page, "leaderboard") if cells[2] == "HOG")
    assert row[3].startswith(f"{hog_full:.3f} [")


def test_a_bundle_of_a_changed_dataset_is_refused_naming_it(runs, tmp_path):
    changed = runs["c"] / "results" / "bundles" / "tiny"
    out = tmp_path / "site"
    result = _placebench("publish", runs["a"] / "results" / "bundles" / "tiny", changed, "-o", out)
    assert result.returncode == 1
    assert str(changed) in result.stderr and "dataset checksums differ" in result.stderr
    assert not out.exists()


def test_a_bundle_that_breaks_the_schema_is_refused_naming_it(runs, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(runs["b"] / "results" / "bundles" / "tiny", broken)
    meta = json.loads((broken / "bundle.json").read_text())
    meta["schema_version"] = 99
    (broken / "bundle.json").write_text(json.dumps(meta))
    result = _placebench("publish", broken, "-o", tmp_path / "site")
    assert result.returncode == 1
    assert str(broken) in result.stderr and "schema_version" in result.stderr


def _hostile_bundle(source: Path, target: Path) -> None:
    """A copy of ``source`` whose adapter label carries a script tag (a contributed bundle is untrusted)."""
    shutil.copytree(source, target)
    meta = json.loads((target / "bundle.json").read_text())
    for spec in meta["adapters"].values():
        spec["label"] = f"HOG {HOSTILE}"
    (target / "bundle.json").write_text(json.dumps(meta))
    for name in ("metrics", "curves", "queries"):
        table = pd.read_parquet(target / f"{name}.parquet")
        table["label"] = f"HOG {HOSTILE}"
        table.to_parquet(target / f"{name}.parquet", index=False)


@pytest.fixture
def served_site(runs, tmp_path):
    hostile = tmp_path / "hostile"
    _hostile_bundle(runs["b"] / "results" / "bundles" / "tiny", hostile)
    out = tmp_path / "site"
    result = _placebench("publish", runs["a"] / "results" / "bundles" / "tiny", hostile, "-o", out)
    assert result.returncode == 0, result.stderr
    handler = functools.partial(_QuietHandler, directory=str(out))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield out, f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()
    thread.join(timeout=10)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


def _check_page(browser, url: str, base: str, shots: Path, name: str) -> None:
    browser.get(url)
    errors = [entry for entry in browser.console() if entry["level"] in ("SEVERE", "WARNING")]
    assert not errors, errors
    broken = browser.run("return Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0))"
                         ".map(i => i.src)")
    assert not broken
    links = browser.run("return Array.from(document.querySelectorAll('a[href], link[href], script[src], img[src]'))"
                        ".map(e => e.href || e.src)")
    for link in links:
        if link.startswith("data:"):
            continue
        assert link.startswith(base), f"{name}: {link} is not on the site"
        with urllib.request.urlopen(link.split("#")[0], timeout=10) as response:
            assert response.status == 200, link
    width, inner = browser.run("return [document.documentElement.scrollWidth, window.innerWidth]")
    assert width <= inner == 1280, f"{name} is {width} px wide"
    height = browser.run("return document.documentElement.scrollHeight")
    browser.set_size(1280, min(height + 160, 16000))
    browser.screenshot(shots / f"{name}.png")
    browser.set_size(1280, 900)


def test_the_site_in_headless_chromium(served_site):
    from webdriver import Browser, WebDriverError, find_browser

    found = find_browser()
    if found is None:
        skip_unless_ci("chromium and chromedriver are not installed")
    out, base = served_site
    shots = REPO / "logs" / "site"
    shots.mkdir(parents=True, exist_ok=True)
    with Browser(*found) as browser:
        _check_page(browser, base + "index.html", base, shots, "index")
        _check_page(browser, base + "tiny/index.html", base, shots, "tiny")

        def column(index: int) -> list[float]:
            return browser.run(f"return Array.from(document.querySelectorAll('#leaderboard tbody tr'))"
                               f".filter(r => r.style.display !== 'none').map(r => r.cells[{index}].getAttribute('data-v'))")

        heads = browser.run("return Array.from(document.querySelectorAll('#leaderboard thead th')).map(h => h.textContent)")
        auc = heads.index("AUC-PR")
        before = [float(v) for v in column(auc)]
        assert before == sorted(before, reverse=True) and len(set(before)) == 3
        browser.click(f"#leaderboard thead th:nth-child({auc + 1})")
        assert [float(v) for v in column(auc)] == sorted(before)
        browser.click(f"#leaderboard thead th:nth-child({auc + 1})")
        assert [float(v) for v in column(auc)] == before
        browser.run("const s = document.querySelector('select.family-filter'); s.value = 'hog';"
                    "s.dispatchEvent(new Event('change'));")
        assert len(column(auc)) == 1
        # The hostile label is shown as text: no alert, no script element but the site's own.
        text = browser.run("return document.body.innerText")
        assert f"HOG {HOSTILE}" in text
        assert browser.run("return Array.from(document.scripts).map(s => s.getAttribute('src'))") == ["../site.js"]
        with pytest.raises(WebDriverError, match="no such alert"):
            browser._session("GET", "/alert/text")
        browser.run("const s = document.querySelector('select.family-filter'); s.value = '';"
                    "s.dispatchEvent(new Event('change'));")
        # The new pictures load, and the leaderboard fits the page without scrolling sideways.
        for selector in ("img[src='pareto.png']", "img[src^='figures/loops-']", "img[src^='figures/pair-']",
                         "img.route"):
            assert browser.run(f"const i = document.querySelector(\"{selector}\"); "
                               "return i !== null && i.complete && i.naturalWidth > 0"), selector
        box = browser.run("const d = document.getElementById('leaderboard').parentElement; "
                          "return [d.scrollWidth, d.clientWidth]")
        assert box[0] <= box[1], f"the leaderboard is {box[0]} px wide in {box[1]} px"
        # Cost columns sort by their measured values; 'not measured' goes last.
        for heading in ("encode time per frame (ms)", "match time per query (ms)", "descriptor bytes"):
            index = heads.index(heading)
            browser.click(f"#leaderboard thead th:nth-child({index + 1})")
            values = column(index)
            measured = [float(v) for v in values if v]
            assert measured == sorted(measured) and values[:len(measured)] == [repr(v) for v in measured]
        assert len([v for v in column(heads.index("match time per query (ms)")) if v]) == 3
        # The same page works from file://: every image loads.
        browser.get((out / "tiny" / "index.html").as_uri())
        assert browser.run("return Array.from(document.images).every(i => i.complete && i.naturalWidth > 0)")
        assert browser.run("return document.images.length") > 10
