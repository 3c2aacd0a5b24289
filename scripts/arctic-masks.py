#!/usr/bin/env python3
"""Writes the ship masks of ../shared/data/arctic (255 = sea, 0 = ship / dark lens corner)
as data/arctic/mask_cam0.png and mask_cam1.png (2448 x 2048, raw image geometry).

The polygons were drawn by eye on frame 1 at quarter scale (x4 below) with a margin of
~60 px of sea beyond the railing; the ship is rigid with the cameras, so one mask serves
every frame. Usage: /usr/bin/python3 scripts/arctic-masks.py [OUT_DIR]"""
import pathlib
import sys

from PIL import Image, ImageDraw

W, H = 2448, 2048
POLYGONS = {
    # cam0: the railing and deck strip at the lower left
    "mask_cam0.png": [[(0, 255), (20, 285), (50, 350), (75, 420), (105, 512), (0, 512)]],
    # cam1: deck and railing on the left, and the dark corners of the lens at the top
    "mask_cam1.png": [[(0, 140), (25, 185), (60, 245), (110, 300), (170, 360), (230, 420), (305, 512), (0, 512)],
                      [(0, 0), (60, 0), (0, 50)],
                      [(552, 0), (612, 0), (612, 50)]],
}


def main():
    out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[1] / "data" / "arctic")
    out.mkdir(parents=True, exist_ok=True)
    for name, polygons in POLYGONS.items():
        mask = Image.new("L", (W, H), 255)
        draw = ImageDraw.Draw(mask)
        for poly in polygons:
            draw.polygon([(4 * x, 4 * y) for x, y in poly], fill=0)
        mask.convert("1").save(out / name, optimize=True)
        print(out / name)


if __name__ == "__main__":
    main()
