"""A headless browser for the panel's tests (test equipment): Debian's chromium driven by its
chromedriver through Selenium, the paths given so that Selenium's manager downloads nothing.

The browser stands for the therapist's tablet, which is not the exo computer; here it shares the
graph's two cores, so it runs at nice 15 (a rendering browser took the CPU the walking graph's
normal-priority threads needed)."""
from __future__ import annotations

import os
import shutil
import socket
import tempfile
from pathlib import Path

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
NICE = int(os.environ.get("EXO_BROWSER_NICE", "15"))


def chromium(width: int = 1400, height: int = 1100) -> webdriver.Chrome:
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not shutil.which(p)]
    if missing:
        raise RuntimeError(f"{', '.join(missing)} missing: scripts/test installs Debian's chromium and "
                           "chromium-driver (apt-get install chromium chromium-driver)")
    wrapper = Path(tempfile.mkdtemp(prefix="exo-browser-")) / "chromium"
    wrapper.write_text(f'#!/bin/sh\nexec nice -n {NICE} {CHROMIUM} "$@"\n')
    wrapper.chmod(0o755)
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(wrapper)
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              f"--window-size={width},{height}", "--disable-extensions", "--no-first-run"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (for a panel, or a page of another origin)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
