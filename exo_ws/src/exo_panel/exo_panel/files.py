"""Where the page's files are: the package's share directory (installed: share/exo_panel/web and
web/vendor, uPlot from npm), else this source tree (web/ and node_modules/uplot/dist)."""
from __future__ import annotations

from pathlib import Path


def web_roots() -> tuple[Path, Path]:
    """(the page's directory, uPlot's directory); FileNotFoundError naming what to run."""
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory("exo_panel")) / "web"
    except (ImportError, KeyError, OSError):   # KeyError: PackageNotFoundError; OSError: no AMENT_PREFIX_PATH
        share = None
    if share is not None and (share / "index.html").is_file():
        return share, share / "vendor"
    src = Path(__file__).resolve().parents[1]
    web, vendor = src / "web", src / "node_modules" / "uplot" / "dist"
    if not (vendor / "uPlot.iife.min.js").is_file():
        raise FileNotFoundError(f"the panel's chart library is not installed: run 'npm ci' in {src}")
    return web, vendor
