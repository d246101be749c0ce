"""Where the page's files are: the package's share directory (installed: share/exo_panel/web and
web/vendor, uPlot from npm; found through the ament index, else under this Python's prefix, where
a pip install puts data files), else this source tree (web/ and node_modules/uplot/dist)."""
from __future__ import annotations

import sys
from pathlib import Path


def _shares() -> list[Path]:
    out = []
    try:
        from ament_index_python.packages import get_package_share_directory
        out.append(Path(get_package_share_directory("exo_panel")) / "web")
    except (ImportError, KeyError, OSError):   # KeyError: PackageNotFoundError; OSError: no AMENT_PREFIX_PATH
        pass
    return out + [Path(sys.prefix) / "share" / "exo_panel" / "web"]


def web_roots() -> tuple[Path, Path]:
    """(the page's directory, uPlot's directory); FileNotFoundError naming what to run."""
    for share in _shares():
        if (share / "index.html").is_file() and (share / "vendor" / "uPlot.iife.min.js").is_file():
            return share, share / "vendor"
    src = Path(__file__).resolve().parents[1]
    web, vendor = src / "web", src / "node_modules" / "uplot" / "dist"
    if not (web / "index.html").is_file() or not (vendor / "uPlot.iife.min.js").is_file():
        raise FileNotFoundError("the panel's page or its chart library is not installed: run 'npm ci' in "
                                "exo_ws/src/exo_panel, then install the package (scripts/bootstrap does both)")
    return web, vendor
