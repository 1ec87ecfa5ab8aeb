"""Open a page in headless Chromium (selenium, the system's chromedriver): what the page's test
and the docs' screenshot use to see what a reader's browser draws.

Debian's packages: ``apt-get install chromium chromium-driver``; as root Chromium needs
``--no-sandbox``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

CHROMEDRIVER = "/usr/bin/chromedriver"
HOW_TO_INSTALL = (
    "headless Chromium and its driver are needed: apt-get install chromium chromium-driver "
    "(Debian/Ubuntu), and pip install selenium"
)
READ_FIGURES = """
return Array.from(document.querySelectorAll('.plotly-graph-div')).map(function (d) {
  return {
    id: d.id,
    drawn: !!(d._fullLayout && d.querySelector('.main-svg')),
    traces: (d.data || []).map(function (t, i) {
      // What plotly made of the trace (its arrays decoded); a hidden one keeps only its
      // visibility there, so name and meta come from the trace as given.
      var full = (d._fullData || []).filter(function (f) { return f.index === i; })[0] || {};
      var n = (full._length != null) ? full._length : ((full.z || full.x || full.y || []).length);
      return {type: full.type || t.type, name: t.name || null, meta: t.meta || null,
              points: n, visible: full.visible};
    }),
  };
});
"""
"""The page's figures as plotly drew them: read from the plot objects, not the HTML text."""


def chromium_missing() -> str | None:
    """Why a browser cannot be started here, or None."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return f"selenium is not installed; {HOW_TO_INSTALL}"
    driver = shutil.which("chromedriver") or (CHROMEDRIVER if Path(CHROMEDRIVER).exists() else None)
    if driver is None:
        return f"no chromedriver on PATH nor at {CHROMEDRIVER}; {HOW_TO_INSTALL}"
    if not (shutil.which("chromium") or shutil.which("chromium-browser")):
        return f"no chromium on PATH; {HOW_TO_INSTALL}"
    return None


def open_chromium(width: int = 1400, height: int = 1000) -> Any:
    """A headless Chromium that keeps its console log (selenium ``webdriver.Chrome``)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for arg in (
        "--headless=new",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        f"--window-size={width},{height}",
    ):
        options.add_argument(arg)
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        options.add_argument("--no-sandbox")  # Chromium refuses to run as root otherwise
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    binary = shutil.which("chromium") or shutil.which("chromium-browser")
    if binary:
        options.binary_location = binary
    driver = shutil.which("chromedriver") or CHROMEDRIVER
    return webdriver.Chrome(service=Service(driver), options=options)


def read_page(driver: Any, page: Path, timeout_s: float = 30.0) -> list[dict[str, Any]]:
    """Load ``page`` from its file:// URL, wait until every figure is drawn, and return the
    figures as plotly holds them (:data:`READ_FIGURES`)."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(page.resolve().as_uri())
    WebDriverWait(driver, timeout_s).until(
        lambda d: (
            d.execute_script("return document.readyState") == "complete"
            and all(f["drawn"] for f in d.execute_script(READ_FIGURES))
        )
    )
    figures: list[dict[str, Any]] = driver.execute_script(READ_FIGURES)
    return figures


def console_errors(driver: Any) -> list[str]:
    """The browser console's errors (SEVERE) since the last call."""
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def screenshot(driver: Any, path: Path, full_page: bool = True) -> Path:
    """A PNG of the page (the whole scroll height when ``full_page``)."""
    if full_page:
        height = driver.execute_script("return document.body.scrollHeight")
        width = driver.execute_script("return document.body.scrollWidth")
        driver.set_window_size(max(width, 1200), min(int(height) + 40, 16000))
    driver.save_screenshot(str(path))
    return path


__all__ = ["chromium_missing", "console_errors", "open_chromium", "read_page", "screenshot"]
