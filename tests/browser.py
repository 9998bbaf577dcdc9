"""A real browser for the report's page: Debian's headless Chromium, installed on first use
where this machine allows it (root with apt-get), else the tests that need it skip."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

#: Runs in the page after load; writes what the test asserts into the DOM.
PROBE = """
<script>
window.addEventListener('load', function () {
  var vw = window.innerWidth;
  var wide = [];
  document.querySelectorAll('table').forEach(function (t, i) {
    var box = (t.closest('.scroll') || t).getBoundingClientRect();
    if (box.right > vw + 1) wide.push(i);
  });
  var broken = [];
  document.querySelectorAll('a[href^="#"]').forEach(function (a) {
    var id = a.getAttribute('href').slice(1);
    if (!document.getElementById(id)) broken.push(id);
  });
  var p = document.querySelector('p');
  var out = document.createElement('pre');
  out.id = 'probe';
  out.textContent = JSON.stringify({
    viewport: vw,
    page_width: document.documentElement.scrollWidth,
    wide_tables: wide,
    broken_links: broken,
    links: document.querySelectorAll('nav a').length,
    paragraph_align: p ? getComputedStyle(p).textAlign : '',
    figures: document.querySelectorAll('figure img').length,
    images_loaded: Array.from(document.querySelectorAll('figure img')).every(
      function (i) { return i.naturalWidth > 0; })
  });
  document.body.appendChild(out);
});
</script>
"""


def chromium() -> str:
    """The browser's path; installs Debian's chromium when missing and allowed."""
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("ROUNDOFF_NO_BROWSER_INSTALL") or not shutil.which("apt-get"):
        pytest.skip("no chromium, and installing it is not possible here")
    if os.geteuid() != 0:
        pytest.skip("no chromium, and not root to install it")
    try:
        subprocess.run(["apt-get", "update", "-qq"], check=True, capture_output=True, timeout=300)
        subprocess.run(
            ["apt-get", "install", "-y", "-qq", "chromium"],
            check=True,
            capture_output=True,
            timeout=600,
            env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"},
        )
    except (subprocess.SubprocessError, OSError) as exc:
        pytest.skip(f"chromium could not be installed: {exc}")
    path = shutil.which("chromium")
    if not path:
        pytest.skip("chromium did not install")
    return path


def probe_page(html: str, folder: Path, width: int = 1400) -> tuple[dict[str, object], Path]:
    """Open the page at ``width`` px in headless Chromium: the probe's findings and a
    screenshot of the top of the page."""
    browser = chromium()
    page = folder / "page.html"
    page.write_text(html.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    profile = folder / "profile"
    base = [browser, *FLAGS, f"--user-data-dir={profile}", f"--window-size={width},1000"]
    dom = subprocess.run(
        [*base, "--virtual-time-budget=10000", "--dump-dom", page.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
    ).stdout
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert found, "the probe did not run (no DOM from the browser)"
    shot = folder / "page.png"
    subprocess.run([*base, f"--screenshot={shot}", page.as_uri()], capture_output=True, timeout=120)
    text = found.group(1).replace("&quot;", '"').replace("&amp;", "&")
    return json.loads(text), shot
