"""The dashboard's layout at 1024 x 768 and 1920 x 1080 in real headless Chromium (issue #14).

With the real service and the mock vehicles flying a plan: no document horizontal scroll, no
card or label wider than its box, no value broken mid-word (``disarm/ed``, ``RETURN_/TO_LAUN/CH``
were), the legend on at most ~12 % of the map, readable text in the cards and the camera panel.
Screenshots are kept as test artefacts (pytest's tmp dir and out/test-artifacts/, not tracked).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest

from test_dashboard import ROOT, assert_clean, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(420)]

ARTIFACTS = ROOT / "out" / "test-artifacts"
SIZES = [(1024, 768), (1920, 1080)]

#: Everything measured in the page: overflow of cards and their labels, words broken, legend share.
MEASURE = """() => {
  const out = {doc: {scroll: document.documentElement.scrollWidth, client: document.documentElement.clientWidth},
               overflow: [], outside: [], broken: [], small: [], styles: []};
  const cards = [...document.querySelectorAll(
    '.vehicle-card, .column section, .report-card, .mission, .topbar, .legend, .events-section')];
  const folded = (e) => e.tagName !== 'SUMMARY' && e.closest('details:not([open])') && !e.matches('details');
  const visible = (e) => e.getClientRects().length > 0 && getComputedStyle(e).visibility !== 'hidden' && !folded(e);
  const name = (e) => `${e.tagName.toLowerCase()}${e.id ? '#' + e.id : ''}.${[...e.classList].join('.')}` +
                      ` "${(e.textContent || '').trim().slice(0, 40)}"`;
  for (const card of cards.filter(visible)) {
    const box = card.getBoundingClientRect();
    if (card.scrollWidth > card.clientWidth + 1)
      out.overflow.push(`${name(card)} ${card.scrollWidth}>${card.clientWidth}`);
    const labels = 'dt, dd, label, h2, h3, button, .pill, .mission-label, output, p, li, legend, summary';
    for (const e of card.querySelectorAll(labels)) {
      if (!visible(e) || e.closest('.leaflet-container')) continue;
      if (e.scrollWidth > e.clientWidth + 1 && e.clientWidth > 0)
        out.overflow.push(`${name(e)} ${e.scrollWidth}>${e.clientWidth}`);
      const r = e.getBoundingClientRect();
      if (r.right > box.right + 1 || r.left < box.left - 1) out.outside.push(`${name(e)} in ${name(card)}`);
      const size = parseFloat(getComputedStyle(e).fontSize);
      if (size < 12) out.small.push(`${name(e)} ${size}px`);
    }
  }
  // vehicle values (mode, armed ...) and mission labels: one line each, never broken inside a word
  for (const e of document.querySelectorAll('.vehicle-fields dd, .vehicle-fields dt, .mission-label strong')) {
    if (!visible(e) || !e.textContent.trim()) continue;
    const s = getComputedStyle(e);
    out.styles.push([e.dataset.field || e.tagName, s.overflowWrap, s.wordBreak]);
    const range = document.createRange();
    range.selectNodeContents(e);
    const lines = new Set([...range.getClientRects()].map((r) => Math.round(r.top)));
    if (lines.size > 1) out.broken.push(`${name(e)} on ${lines.size} lines`);
  }
  const map = document.querySelector('.map-panel').getBoundingClientRect();
  const legend = document.querySelector('.legend').getBoundingClientRect();
  out.legend_share = (legend.width * legend.height) / (map.width * map.height);
  out.map = [map.width, map.height];
  out.modes = [...document.querySelectorAll('[data-field="mode"]')].map((e) => e.textContent);
  return out;
}"""


def _keep(shot: Path) -> None:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shutil.copy(shot, ARTIFACTS / shot.name)


def _check(page: Any, where: str) -> dict[str, Any]:
    found = page.evaluate(MEASURE)
    assert found["doc"]["scroll"] <= found["doc"]["client"], f"{where}: the document scrolls sideways: {found['doc']}"
    assert found["overflow"] == [], f"{where}: wider than their box: {found['overflow']}"
    assert found["outside"] == [], f"{where}: out of their card: {found['outside']}"
    assert found["broken"] == [], f"{where}: values broken across lines: {found['broken']}"
    assert found["small"] == [], f"{where}: text under 12 px: {found['small']}"
    for field, wrap, word_break in found["styles"]:
        assert (wrap, word_break) == ("normal", "normal"), f"{where}: {field} may break mid-word ({wrap}, {word_break})"
    assert found["legend_share"] <= 0.12, f"{where}: the legend covers {found['legend_share']:.0%} of the map"
    return found  # type: ignore[no-any-return]


def _open(page: Any, system: Any, size: tuple[int, int]) -> None:
    page.set_viewport_size({"width": size[0], "height": size[1]})
    page.goto(f"{system.url}/?token={system.token}")
    page.locator('[data-vehicle="uav1"] [data-field="mode"]').wait_for(timeout=60_000)
    page.locator('[data-vehicle="asv1"] [data-field="mode"]').wait_for(timeout=60_000)


def test_layout_while_the_vehicles_fly_a_plan(demo_running: Any, watched_page: Any, tmp_path: Path) -> None:
    page, watch = watched_page
    for size in SIZES:
        where = f"{size[0]}x{size[1]}"
        _open(page, demo_running, size)
        # both vehicles armed in their missions, both mission rows and the operation's report card shown
        wait_for(page, lambda: page.locator('.vehicle-card[data-armed="true"]').count() == 2, 120,
                 "both vehicles armed")
        wait_for(page, lambda: page.locator("#missions .mission").count() >= 2, 60, "the mission rows")
        page.wait_for_timeout(3000)   # a few refreshes: the longest texts (link age, items) are in
        shot = tmp_path / f"dashboard-flying-{where}.png"
        page.screenshot(path=str(shot))
        _keep(shot)
        found = _check(page, where)
        assert all(m and m != "–" for m in found["modes"]), found["modes"]
        # the legend is still reachable where it is folded
        assert page.locator("#legend summary").is_visible()
    assert_clean(watch)


def test_layout_with_the_vehicles_on_the_ground(manual_system: Any, watched_page: Any, tmp_path: Path) -> None:
    page, watch = watched_page
    # this service runs no operation pipeline: a state the page reads (200), not an error it logs
    assert manual_system.get("/api/operation")["pipeline"] is False
    for size in SIZES:
        where = f"{size[0]}x{size[1]}"
        _open(page, manual_system, size)
        note = page.locator("#camera-note")
        note.wait_for(state="visible", timeout=60_000)
        assert "on the ground" in note.inner_text()
        assert float(note.evaluate("e => parseFloat(getComputedStyle(e).fontSize)")) >= 14
        wait_for(page, lambda: "no operation pipeline" in page.locator("#operation-line").inner_text(), 60,
                 "the operation line saying there is no pipeline")
        assert page.locator("#survey-form").is_hidden()
        assert page.locator("#operation-status").is_hidden()
        shot = tmp_path / f"dashboard-landed-{where}.png"
        page.screenshot(path=str(shot))
        _keep(shot)
        _check(page, where)
    assert_clean(watch)
