"""A real headless browser for the viewer's tests: Debian's chromium driven by Selenium through
Debian's chromium-driver (the two come from the same package version, so they always match,
and nothing is downloaded). WebGL runs on SwiftShader, the software renderer.

The pixel checks read the 3-D canvas only (the side panel's red e-stop would look like the
arm's orange to a loose colour test)."""

from __future__ import annotations

import io
import time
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


@contextmanager
def chromium() -> Iterator[WebDriver]:
    require_browser()
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for argument in (
        "--headless=new",
        "--no-sandbox",  # CI runs as root
        "--disable-dev-shm-usage",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        "--enable-unsafe-swiftshader",  # WebGL without a GPU
        "--use-angle=swiftshader",
        "--hide-scrollbars",
    ):
        options.add_argument(argument)
    driver = webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
    try:
        yield driver
    finally:
        driver.quit()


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


def page_text(driver: WebDriver) -> str:
    return str(driver.execute_script("return document.body.innerText"))
