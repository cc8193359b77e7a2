"""A real headless browser for the viewer's tests: Debian's chromium driven by Selenium through
Debian's chromium-driver (the two come from the same package version, so they always match,
and nothing is downloaded). WebGL runs on SwiftShader, the software renderer.

Chromium can run without a GPU in two ways (its docs/gpu/swiftshader.md), and the browser
starts in either (RENDERING):

- "software" (the default): all software, SwiftShader for WebGL alone: chrome://gpu says
  "Software only" for compositing, rasterisation and WebGL. This is what a browser on a
  machine without a GPU does.
- "swiftshader-as-gpu": SwiftShader as the GPU's driver, so that Chromium runs its GPU paths
  on it, as its own test bots do: chrome://gpu says "Hardware accelerated" for all three. The
  page's text and panels are then rasterised in software GL in the GPU process, and creating
  the page's WebGL context waits behind that (the viewer's: 0.51 s against 0.02 s, this
  machine). Chromium runs so only when its command line asks; these tests did until this mode
  had a name.

The pixel checks read the 3-D canvas only (the side panel's red e-stop would look like the
arm's orange to a loose colour test)."""

from __future__ import annotations

import io
import json
import time
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pytest
from PIL import Image
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.remote.webdriver import WebDriver

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
WINDOW = (960, 640)  # [px]
ARM_PIXELS = 1000  # an arm in view covers more than this many canvas pixels at WINDOW
T = TypeVar("T")


def require_browser() -> None:
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    if missing:
        pytest.skip(
            f"no headless browser: {', '.join(missing)} missing "
            "(apt-get install chromium chromium-driver; .ci/run installs them)"
        )


RENDERING = {
    "software": ("--use-gl=angle", "--use-angle=swiftshader-webgl"),
    "swiftshader-as-gpu": ("--use-gl=angle", "--use-angle=swiftshader"),
}


@contextmanager
def chromium(rendering: str = "software") -> Iterator[WebDriver]:
    """A headless chromium rendering as RENDERING[`rendering`] says (see the module's text)."""
    require_browser()
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for argument in (
        "--headless=new",
        "--no-sandbox",  # CI runs as root
        "--disable-dev-shm-usage",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        "--enable-unsafe-swiftshader",  # WebGL on SwiftShader is refused without it
        *RENDERING[rendering],
        "--hide-scrollbars",
    ):
        options.add_argument(argument)
    driver = webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
    try:
        yield driver
    finally:
        driver.quit()


def answers(url: str) -> bool:
    """Whether `url` serves a page (the viewer's server is up)."""
    try:
        with urllib.request.urlopen(url, timeout=0.5) as response:
            response.read()
    except OSError:
        return False
    return True


def wait_for(predicate: Callable[[], T], timeout: float, what: str, poll: float = 0.05) -> T:
    """The first truthy value of `predicate` within `timeout` [s], else fail naming `what`."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(poll)


_CANVAS_RECT = """
let best = null;
for (const c of document.querySelectorAll('canvas')) {
  const r = c.getBoundingClientRect();
  if (best === null || r.width * r.height > best.width * best.height) best = r;
}
return best === null ? null : [best.left, best.top, best.width, best.height];
"""


def canvas_rgb(driver: WebDriver) -> np.ndarray:
    """(H, W, 3) uint8: the screenshot's pixels over the largest canvas (the 3-D view)."""
    image = np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"))
    rect = driver.execute_script(_CANVAS_RECT)
    if rect is None:
        return image[:0, :0]
    scale = image.shape[1] / driver.execute_script("return window.innerWidth")
    left, top, width, height = (round(v * scale) for v in rect)
    return image[max(top, 0) : top + height, max(left, 0) : left + width]


def arm_mask(rgb: np.ndarray) -> np.ndarray:
    """Pixels of the arm's orange links (`cellctl.view.ARM_RGB`, lit or shaded): red well
    above green, green well above blue."""
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return (r > 110) & (r - g > 40) & (g - b > 25) & (r - b > 90)


def arm_pixels(driver: WebDriver) -> int:
    return int(arm_mask(canvas_rgb(driver)).sum())


def find(driver: WebDriver, xpath: str, timeout: float = 10.0) -> Any:
    """The first element at `xpath`, once the page has rendered it."""
    return wait_for(lambda: driver.find_elements(By.XPATH, xpath), timeout, xpath)[0]


def button(driver: WebDriver, label: str) -> Any:
    """The page's button whose text is `label`."""
    return find(driver, f"//button[normalize-space(.)='{label}']")


def tab(driver: WebDriver, label: str) -> Any:
    """The side panel's tab named `label`."""
    return find(driver, f"//*[@role='tab'][normalize-space(.)='{label}']")


def choose(driver: WebDriver, label: str, option: str) -> None:
    """Pick `option` in the page's dropdown labelled `label` (a Mantine select: open, click)."""
    select = find(driver, f"//label[normalize-space(.)='{label}']").get_attribute("for")
    driver.find_element(By.ID, select).click()
    find(driver, f"//*[@role='option'][normalize-space(.)='{option}']").click()


def upload(driver: WebDriver, path: Path) -> None:
    """Give the page's upload button the file at `path` (its hidden file input)."""
    find(driver, "//input[@type='file']").send_keys(str(path))


def page_text(driver: WebDriver) -> str:
    return str(driver.execute_script("return document.body.innerText"))


# The page's own clock, for timing the page (bench_viewer.py ready). Polled over WebDriver, the
# E-STOP was seen 0.3–0.8 s after the page marked it: each poll is a round trip through
# chromedriver into the page, queued behind the client's long script tasks, and a screenshot poll
# takes CPU from the page it measures. The page's own script marks instead, on its clock: the
# button in the DOM (then one animation frame: the frame that paints it), and the arm's pixels in
# the 3-D canvas (`arm_mask`'s test, every 30 ms, at half resolution; the WebGL context keeps
# its drawing buffer so that it can be read back). Both marks come after the frame that shows
# them, never before.
_PAGE_CLOCK = """
(() => {
  const label = %s, armPixels = %d, marks = {};
  window.__pageClock = marks;
  const mark = (name) => {
    if (!(name in marks)) marks[name] = performance.timeOrigin + performance.now();
  };
  const getContext = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (kind, attributes) {
    if (String(kind).startsWith('webgl')) attributes = {...attributes, preserveDrawingBuffer: true};
    return getContext.call(this, kind, attributes);
  };
  const probe = document.createElement('canvas');
  const probe2d = probe.getContext('2d', {willReadFrequently: true});
  const look = () => {
    if (!('button' in marks)) {
      for (const b of document.querySelectorAll('button')) {
        if (b.textContent.trim() === label) { requestAnimationFrame(() => mark('button')); break; }
      }
      return;  // the canvas is read only from the button's frame on (see PageClock)
    }
    let view = null;
    for (const c of document.querySelectorAll('canvas')) {
      if (view === null || c.width * c.height > view.width * view.height) view = c;
    }
    if (view === null || view.width < 2 || view.height < 2) return;
    probe.width = view.width >> 1; probe.height = view.height >> 1;
    probe2d.drawImage(view, 0, 0, probe.width, probe.height);
    const d = probe2d.getImageData(0, 0, probe.width, probe.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) {
      const r = d[i], g = d[i + 1], b = d[i + 2];
      if (r > 110 && r - g > 40 && g - b > 25 && r - b > 90) n++;
    }
    if (4 * n > armPixels) mark('arm');
  };
  const timer = setInterval(() => {
    look();
    if ('button' in marks && 'arm' in marks) clearInterval(timer);
  }, 30);
})();
"""


class PageClock:
    """Marks, on the page's own clock, when the page first showed the button labelled `label`
    and the arm (more than ARM_PIXELS of `arm_mask`'s pixels): `times()`, as epoch seconds
    (time.time()). Installed for the pages loaded while it is open (a context manager);
    `close` removes it.

    The arm is looked for only once the button is marked. Reading the 3-D canvas back makes the
    page's thread wait for the GPU process to finish drawing: in "swiftshader-as-gpu", 0.1–0.5 s
    a read while the page is starting. Before the button those waits slowed the very page being
    timed, by several tenths of a second. An arm drawn before the button is therefore marked
    just after the button's frame, as the page is not ready before both are shown."""

    def __init__(self, driver: WebDriver, label: str) -> None:
        self._driver = driver
        source = _PAGE_CLOCK % (json.dumps(label), ARM_PIXELS)
        added = driver.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument", {"source": source})
        self._identifier = added["identifier"]

    def times(self) -> dict[str, float]:
        """{"button": t, "arm": t} [s since the epoch], each once the page has seen it."""
        marks = self._driver.execute_script("return window.__pageClock || {}")
        return {name: float(ms) / 1e3 for name, ms in marks.items()}

    def ready(self, timeout: float) -> dict[str, float]:
        """Both marks, once the page has made them (cheap polls: no screenshots competing with
        the page for the CPU)."""
        return wait_for(
            lambda: {"button", "arm"} <= (m := self.times()).keys() and m, timeout, "the page"
        )

    def close(self) -> None:
        self._driver.execute_cdp_cmd(
            "Page.removeScriptToEvaluateOnNewDocument", {"identifier": self._identifier}
        )

    def __enter__(self) -> PageClock:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
