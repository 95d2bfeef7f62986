#!/usr/bin/env python3
"""Writes small VOT-format test data: the 2-sequence offline dataset and a complete offline workspace.

Usage:
  vot_dataset.py sequences DIR                      DIR/list.txt, DIR/box_a, DIR/rot_b
  vot_dataset.py workspace WS [--registry INI ...] [--experiments baseline,unsupervised,multistart]
                                                   WS/{config.yaml,stack.yaml,sequences/,results/}

The dataset follows the one described in ../shared/docs/trax-and-vot.md §2.8 (30 frames of 320x240 each):
  box_a  a 40x30 green box on a dark background moving 4 px right and 2 px down per frame; rectangle
         ground truth (`x,y,w,h`)
  rot_b  a 50x24 red rectangle moving the same way and rotating 10 degrees per frame; polygon ground
         truth (4 corners)
so the reference scores recorded there (echo tracker 0.0915, ground-truth oracle 1.0 in the unsupervised
experiment of vot-toolkit 0.9.0) apply to it. Each sequence has `sequence`, `groundtruth.txt`,
`color/%08d.jpg`, `anchor.value` (anchors at frames 1 and 16 forward, 30 backward) and `occlusion.tag`.

The workspace's `stack.yaml` has no `dataset:` key, so the toolkit never downloads anything; the
`unsupervised` experiment runs with vot-toolkit 0.9.0, `baseline` (supervised) and `multistart` need 0.7.4.
`config.yaml` lists the given registries (files such as the repository's tracker.ini), absolute paths.
Needs numpy and Pillow (both come with vot-toolkit).
"""
import argparse
import math
import os
import sys

import numpy as np
from PIL import Image, ImageDraw

WIDTH, HEIGHT, LENGTH = 320, 240, 30
BACKGROUND = (20, 20, 20)

EXPERIMENTS = {
    "baseline": """\
  baseline:            # supervised; needs vot-toolkit 0.7.4
    type: supervised
    repetitions: 1
    skip_initialize: 5
    analyses:
      - type: supervised_average_ar
        sensitivity: 30
      - type: supervised_eao_score
        low: 5
        high: 25
      - type: cumulative_failures
""",
    "unsupervised": """\
  unsupervised:        # runs with vot-toolkit 0.9.0
    type: unsupervised
    repetitions: 1
    analyses:
      - type: average_accuracy
        name: accuracy
        burnin: 1
      - type: average_success_plot
""",
    "multistart": """\
  multistart:          # needs vot-toolkit 0.7.4
    type: multistart
    analyses:
      - type: multistart_average_ar
      - type: multistart_eao_score
        low: 5
        high: 25
""",
}


def centre(i):
    """Target centre in frame i (0-based)."""
    return 60.0 + 4.0 * i, 80.0 + 2.0 * i


def rotated_corners(cx, cy, half_w, half_h, angle):
    """Corners of a half_w x half_h (half sizes) rectangle rotated by angle (radians, +x towards +y)."""
    c, s = math.cos(angle), math.sin(angle)
    return [(cx + dx * c - dy * s, cy + dx * s + dy * c)
            for dx, dy in ((-half_w, -half_h), (half_w, -half_h), (half_w, half_h), (-half_w, half_h))]


def write_sequence(root, name, rotated, length=LENGTH):
    """Writes one sequence to root/name; returns the ground-truth lines."""
    seq = os.path.join(root, name)
    os.makedirs(os.path.join(seq, "color"), exist_ok=True)
    rng = np.random.default_rng(7 if rotated else 3)
    truth = []
    for i in range(length):
        # A little sensor noise so that JPEG blocks and gradients are not perfectly flat.
        noise = rng.integers(-6, 7, size=(HEIGHT, WIDTH, 3))
        base = np.clip(np.array(BACKGROUND)[None, None, :] + noise, 0, 255).astype(np.uint8)
        img = Image.fromarray(base, "RGB")
        draw = ImageDraw.Draw(img)
        cx, cy = centre(i)
        if rotated:
            pts = rotated_corners(cx, cy, 25.0, 12.0, math.radians(10.0 * i))
            draw.polygon(pts, fill=(230, 60, 60))
            truth.append(",".join("%.2f,%.2f" % p for p in pts))
        else:
            x0, y0 = int(cx) - 20, int(cy) - 15
            draw.rectangle([x0, y0, x0 + 39, y0 + 29], fill=(60, 230, 60))
            truth.append("%d,%d,%d,%d" % (x0, y0, 40, 30))
        img.save(os.path.join(seq, "color", "%08d.jpg" % (i + 1)), quality=90)
    anchors = ["1" if i in (0, length // 2) else ("-1" if i == length - 1 else "0") for i in range(length)]
    occlusion = ["1" if 10 <= i < 13 else "0" for i in range(length)]
    for fname, lines in (("groundtruth.txt", truth), ("anchor.value", anchors), ("occlusion.tag", occlusion)):
        with open(os.path.join(seq, fname), "w") as f:
            f.write("\n".join(lines) + "\n")
    with open(os.path.join(seq, "sequence"), "w") as f:
        f.write("channels.color=color/%%08d.jpg\nfps=30\nformat=default\nname=%s\n"
                "width=%d\nheight=%d\nlength=%d\n" % (name, WIDTH, HEIGHT, length))
    return truth


def write_sequences(root):
    """Writes box_a, rot_b and list.txt into root."""
    os.makedirs(root, exist_ok=True)
    write_sequence(root, "box_a", rotated=False)
    write_sequence(root, "rot_b", rotated=True)
    with open(os.path.join(root, "list.txt"), "w") as f:
        f.write("box_a\nrot_b\n")


def write_workspace(ws, registries, experiments=tuple(EXPERIMENTS)):
    """Writes a complete offline workspace into ws, its stack limited to the named experiments."""
    os.makedirs(os.path.join(ws, "results"), exist_ok=True)
    write_sequences(os.path.join(ws, "sequences"))
    with open(os.path.join(ws, "stack.yaml"), "w") as f:
        f.write("title: rotrack offline test stack\nexperiments:\n")
        for name in experiments:
            f.write(EXPERIMENTS[name])
    with open(os.path.join(ws, "config.yaml"), "w") as f:
        f.write("registry:\n")
        for reg in registries:
            f.write("- %s\n" % os.path.abspath(reg))
        f.write("stack: ./stack.yaml\n")


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    s = sub.add_parser("sequences")
    s.add_argument("dir")
    w = sub.add_parser("workspace")
    w.add_argument("dir")
    w.add_argument("--registry", action="append", default=[], help="registry file or folder (repeatable)")
    w.add_argument("--experiments", default=",".join(EXPERIMENTS),
                   help="comma-separated subset of %s (default: all)" % ", ".join(EXPERIMENTS))
    args = ap.parse_args(argv)
    if args.what == "sequences":
        write_sequences(args.dir)
    else:
        names = [e for e in args.experiments.split(",") if e]
        unknown = [e for e in names if e not in EXPERIMENTS]
        if unknown:
            ap.error("unknown experiment(s): %s" % ", ".join(unknown))
        write_workspace(args.dir, args.registry, names)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
