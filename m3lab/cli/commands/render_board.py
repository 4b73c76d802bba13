"""`m3lab render-board`: calibration boards and tag36h11 tags as PNG or PDF, to print at true size.

The picture is drawn at the given dpi with every square and tag cell a whole number of pixels,
so the printed sizes are exact when printed at 100 % (no "fit to page"); the command says what
each printed size is, and a 100 mm bar on the page lets the user check the printer's scale.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from m3lab.cli.argtypes import positive_float, positive_int
from m3lab.cli.ids import parse_id_ranges
from m3lab.cli.output import print_json
from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError

if TYPE_CHECKING:
    import numpy as np

MM_PER_INCH = 25.4
#: Largest accepted difference between the asked and the printable (whole-pixel) size.
MAX_SIZE_ERROR = 0.005
SCALE_BAR_MM = 100.0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("render-board", help="print a calibration board or tags at true size", description=__doc__)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--board", help="charuco:COLSxROWS:SQUARE:MARKER[:DICT] or chessboard:COLSxROWS:SQUARE (m)")
    what.add_argument("--tags", help="tag36h11 ids, e.g. 0-3,7")
    p.add_argument("--tag-size", type=positive_float, help="edge of each tag's black square, m (with --tags)")
    p.add_argument("--columns", type=positive_int, default=3, help="tags per row (default 3)")
    p.add_argument("--dpi", type=positive_int, default=300, help="printer resolution, dots per inch (default 300)")
    p.add_argument("--out", required=True, type=Path, help="FILE.png or FILE.pdf, the page to print")
    p.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    p.add_argument("--json", action="store_true", help="print the printed sizes as JSON")
    p.set_defaults(func=run)


def px_for(mm: float, dpi: int, what: str) -> int:
    """Whole pixels for a length, refusing a dpi at which it cannot be printed accurately."""
    px = round(mm / MM_PER_INCH * dpi)
    if px < 1 or abs(px * MM_PER_INCH / dpi - mm) > MAX_SIZE_ERROR * mm:
        raise ConfigError(f"{what} of {mm:g} mm cannot be printed within {MAX_SIZE_ERROR:.1%} at {dpi} dpi; raise --dpi")
    return px


def parse_ids(text: str) -> list[int]:
    ids = parse_id_ranges(text, "--tags", "0-3,7")
    if not ids or min(ids) < 0 or max(ids) > 586:
        raise ConfigError(f"--tags {text!r}: tag36h11 ids run from 0 to 586")
    return ids


def run(args: argparse.Namespace) -> int:
    if args.dpi < 72:
        raise ConfigError(f"--dpi {args.dpi}: too coarse to print a calibration target (use 150 or more)")
    if args.out.suffix.lower() not in (".png", ".pdf"):
        raise ConfigError(f"--out {args.out}: the file must end in .png or .pdf")
    prepare_output(args.out, overwrite=args.overwrite)
    if args.board:
        page, info = board_page(args.board, args.dpi)
    else:
        if args.tag_size is None or args.tag_size <= 0:
            raise ConfigError("--tags needs --tag-size M (the edge of the black square, metres)")
        page, info = tags_page(parse_ids(args.tags), args.tag_size, max(1, args.columns), args.dpi)
    page = add_scale_bar(page, args.dpi)
    save_page(args.out, page, args.dpi)
    height_px, width_px = page.shape
    info |= {
        "out": str(args.out), "dpi": args.dpi,
        "page_mm": [width_px / args.dpi * MM_PER_INCH, height_px / args.dpi * MM_PER_INCH],
        "scale_bar_mm": SCALE_BAR_MM,
    }
    if args.json:
        print_json(info)
    else:
        print(f"{args.out}: {info['what']}")
        print(f"page {info['page_mm'][0]:.1f} x {info['page_mm'][1]:.1f} mm at {args.dpi} dpi; "
              f"print at 100 % (no fit to page) and check that the bar measures {SCALE_BAR_MM:g} mm")
    return 0


def board_page(spec: str, dpi: int) -> tuple[np.ndarray, dict]:
    from m3lab.calibration.boards import parse_board

    board = parse_board(spec)
    square_px = px_for(board.square * 1000, dpi, "a square")
    page = board.image(square_px, margin_squares=0.5)
    square_mm = square_px / dpi * MM_PER_INCH
    info = {"what": f"{board.describe()}; printed square {square_mm:.2f} mm", "square_mm": square_mm}
    if board.kind == "charuco":
        info["marker_mm"] = board.marker * 1000
    return page, info


def tags_page(ids: list[int], size: float, columns: int, dpi: int) -> tuple[np.ndarray, dict]:
    import cv2
    import numpy as np

    from m3lab.drivers.overhead_cams.tags import BLACK_CELLS, TAG_CELLS, official_tag_image

    cell = px_for(size * 1000 / BLACK_CELLS, dpi, "a tag cell")
    tag_px = TAG_CELLS * cell
    gap = 2 * cell
    label_px = max(30, cell)
    rows = -(-len(ids) // columns)
    cols = min(columns, len(ids))
    page = np.full((rows * (tag_px + label_px + gap) + gap, cols * (tag_px + gap) + gap), 255, np.uint8)
    printed_mm = BLACK_CELLS * cell / dpi * MM_PER_INCH
    for k, tag_id in enumerate(ids):
        r, c = divmod(k, columns)
        y, x = gap + r * (tag_px + label_px + gap), gap + c * (tag_px + gap)
        page[y : y + tag_px, x : x + tag_px] = cv2.resize(
            official_tag_image(tag_id), (tag_px, tag_px), interpolation=cv2.INTER_NEAREST
        )
        scale = label_px / 40
        cv2.putText(page, f"tag36h11 {tag_id}  {printed_mm:.1f} mm", (x, y + tag_px + int(0.8 * label_px)),
                    cv2.FONT_HERSHEY_SIMPLEX, scale, 0, max(1, int(2 * scale)), cv2.LINE_AA)
    info = {"what": f"{len(ids)} tag36h11 tags {ids}; black square {printed_mm:.2f} mm (asked {size * 1000:g} mm)",
            "tag_mm": printed_mm, "ids": ids}
    return page, info


def add_scale_bar(page: np.ndarray, dpi: int) -> np.ndarray:
    """A 100 mm black bar with end ticks below the content, to check the printed scale."""
    import cv2
    import numpy as np

    length = px_for(SCALE_BAR_MM, dpi, "the scale bar")
    thick = max(2, dpi // 100)
    pad = dpi // 4
    width = max(page.shape[1], length + 2 * pad)
    strip = np.full((3 * pad, width), 255, np.uint8)
    strip[pad : pad + thick, pad : pad + length] = 0
    for x in (pad, pad + length - thick):
        strip[pad - pad // 3 : pad + pad // 3, x : x + thick] = 0
    cv2.putText(strip, f"{SCALE_BAR_MM:g} mm", (pad, 2 * pad + pad // 2), cv2.FONT_HERSHEY_SIMPLEX, max(0.8, dpi / 150), 0, max(1, dpi // 100), cv2.LINE_AA)
    body = np.full((page.shape[0], width), 255, np.uint8)
    body[:, : page.shape[1]] = page
    return np.vstack([body, strip])


def save_page(path: Path, page: np.ndarray, dpi: int) -> None:
    """Write the page so that one pixel is 1/dpi inch on paper (PNG physical size, PDF page size)."""
    from matplotlib.figure import Figure

    height, width = page.shape
    figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    figure.figimage(page, cmap="gray", vmin=0, vmax=255, origin="upper", resize=False)
    figure.savefig(path, dpi=dpi)
