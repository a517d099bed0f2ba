"""Regenerate docs/viewer-walk.png, the viewing page's screenshot of the 3D viewer.

    python docs/_viewer_screenshot.py

It builds the trial of docs/_walk.md, exports its viewer, opens it in headless Chromium
(tests/support/browser.py), moves to 0.5 s (the left foot on the plate) and saves the page.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))

import c3dxr  # noqa: E402
from tests.support.browser import start_browser  # noqa: E402

LINKS = [("LASI", "RASI"), ("LASI", "LHEE"), ("RASI", "RHEE")]


def main() -> int:
    work = Path(tempfile.mkdtemp(prefix="c3dxr-screenshot-"))
    os.chdir(work)
    exec(re.search(r"```python\n(.*?)```", (DOCS / "_walk.md").read_text(), re.S)[1], {})
    c3dxr.open_dataset("walk.c3d").c3d.view(links=LINKS, title="walk.c3d").save("walk.html")
    browser, reason = start_browser(width=900, height=560)
    if browser is None:
        raise SystemExit(reason)
    with browser:
        browser.open(work / "walk.html")
        browser.wait_for("window.c3dxrViewer.ready")
        browser.evaluate("window.c3dxrViewer.setFrame(50)")
        browser.wait_for("window.c3dxrViewer.frame === 50")
        browser.settled()
        (DOCS / "viewer-walk.png").write_bytes(browser.screenshot())
        if browser.errors:
            raise SystemExit(f"the page logged errors: {browser.errors}")
    print(DOCS / "viewer-walk.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
