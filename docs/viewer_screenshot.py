"""Take the README's screenshot of the mission viewer (docs/viewer.png).

    python docs/viewer_screenshot.py out/mission.html [--out docs/viewer.png] [--time 2955]

Opens the page in Debian's headless Chromium with Playwright (the test
extra), zooms the map on the third cluster, selects UAV 2, moves the time to
``--time`` and saves the top of the page, downscaled to 1110 px and reduced
to 256 colours (Pillow) so that the PNG stays small.
"""

from __future__ import annotations

import argparse
import io
import shutil
import tempfile
from pathlib import Path

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]

_ZOOM = """([cx, cy, span]) => {
    const doc = Bokeh.documents[0], fig = doc.get_model_by_name('map'), view = Bokeh.index.find_one(fig);
    const ratio = view.frame.bbox.height / view.frame.bbox.width;
    for (const r of [fig.x_range, fig.y_range]) { r.have_updated_interactively = true; }
    fig.x_range.setv({start: cx - span / 2, end: cx + span / 2});
    fig.y_range.setv({start: cy - span / 2 * ratio, end: cy + span / 2 * ratio});
    doc.get_model_by_name('uav_pick').active = 2;
}"""


def main() -> None:
    """Command line."""
    from PIL import Image
    from playwright.sync_api import sync_playwright

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("page", type=Path)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "viewer.png")
    parser.add_argument("--time", type=float, default=2955.0)
    parser.add_argument("--centre", type=float, nargs=2, default=(11900.0, 2900.0))
    parser.add_argument("--span", type=float, default=3400.0, help="width of the map shown [m]")
    args = parser.parse_args()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=shutil.which("chromium"), headless=True, args=ARGS)
        page = browser.new_page(viewport={"width": 1480, "height": 1330})
        page.goto(args.page.resolve().as_uri())
        page.wait_for_selector("body[data-ptr-ready='1']", state="attached")
        page.evaluate(_ZOOM, [*args.centre, args.span])
        page.evaluate(f"window.ptrViewer.jumpTo({args.time})")
        page.wait_for_timeout(500)
        png = page.screenshot(full_page=True)
        browser.close()
    image = Image.open(io.BytesIO(png)).convert("RGB")
    image = image.crop((0, 0, image.width, min(image.height, 1190)))
    image = image.resize((1110, round(image.height * 1110 / image.width)), Image.LANCZOS)
    with tempfile.NamedTemporaryFile(suffix=".png", dir=args.out.parent, delete=False) as tmp:
        image.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(tmp, optimize=True)
    Path(tmp.name).replace(args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
