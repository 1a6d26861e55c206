"""The leaderboard site: built by `snakemake all`, from bundles that merge, checked in headless Chromium.

Three real workflow runs on the embedded dataset: A (SeqSLAM and SAD, the whole workflow), B (HOG,
the same dataset copied from A) and C (SAD on a changed dataset: another seed).
"""

from __future__ import annotations

import functools
import html
import http.server
import json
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
    a = make_project(base / "a", benchmark={**TINY_BENCHMARK, "adapters": ["seqslam", "sad"]})
    _run(a, "all")
    no_loops = {k: v for k, v in TINY_BENCHMARK.items() if k != "loop_closure"}
    b = make_project(base / "b", benchmark={**no_loops, "adapters": ["hog"]})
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
        # The same page works from file://: every image loads.
        browser.get((out / "tiny" / "index.html").as_uri())
        assert browser.run("return Array.from(document.images).every(i => i.complete && i.naturalWidth > 0)")
        assert browser.run("return document.images.length") > 10
