"""python -m pixood.ray detect|eval: pixood over a Ray cluster (docs/scale.md)."""
import argparse
import sys

from . import run_detect, run_eval


def common(p):
    p.add_argument("-m", "--model", required=True, help="Model file (.pixood)")
    p.add_argument("--workers", type=int, default=2, help="Actors, one Model and one Session each (default 2)")
    p.add_argument("--threads", type=int, default=1, help="Threads of each worker's Session (default 1)")
    p.add_argument("--batch", type=int, default=4, help="Frames per task (eval: per shard; default 4)")
    p.add_argument("--address", default=None,
                   help="A running cluster (e.g. 127.0.0.1:6379 or 'auto'); default: a local Ray started here")
    p.add_argument("--size", type=int, default=0, help="Resolution label S (default: the model's)")
    p.add_argument("--scoring", default="lut", help="lut | exact | baseline")
    p.add_argument("--classes", default=None, help="Classes of 1 - max (default: the model's)")
    p.add_argument("--backend", default="cpu", help="cpu | ref | cuda")
    p.add_argument("--precision", default="fp32", help="fp32 | bf16 | fp16 | int8")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m pixood.ray", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    d = sub.add_parser("detect", help="pixood detect's outputs for an image or a folder tree")
    common(d)
    d.add_argument("-i", "--input", required=True, help="An image or a folder, searched recursively")
    d.add_argument("-o", "--out", "--output", dest="output", default="detect-out",
                   help="Output folder (--output: the same); a rerun skips the frames whose input and outputs are "
                        "unchanged")
    d.add_argument("--threshold", type=float, default=-1, help="Overlay threshold (default: the model's)")
    d.add_argument("--save-heatmap", action="store_true", help="Also write NAME.heatmap.png")
    d.add_argument("--save-classes", action="store_true", help="Also write NAME.classes.png")
    e = sub.add_parser("eval", help="pixood eval's report folder for a model on a dataset, its frames in shards")
    common(e)
    e.add_argument("--dataset", required=True, help="laf | fs_laf | ra21 | ro21 | osdar_ar | folder")
    e.add_argument("--root", required=True, help="The dataset's root folder")
    e.add_argument("--protocol", default="", help="Comma-separated protocols (default: the dataset's first)")
    e.add_argument("--subset", default="")
    e.add_argument("--mask-map", default="")
    e.add_argument("--mask-suffix", default="")
    e.add_argument("--laf-root", default="")
    e.add_argument("--roi", default="")
    e.add_argument("--compat", default="exact", help="Comma-separated metric computations (as pixood eval)")
    e.add_argument("--segments", action="store_true", help="Also the SMIYC segment metrics (on the driver)")
    e.add_argument("--track", default="", help="Segment size filters: anomaly or obstacle (with --segments)")
    e.add_argument("--worst", type=int, default=5, help="Overlays of the N worst frames (default 5)")
    e.add_argument("-o", "--out", "--output", dest="out", default="eval-out",
                   help="Report folder (as pixood eval's); a rerun skips finished shards")
    args = ap.parse_args(argv)
    if args.workers < 1 or args.batch < 1:
        ap.error("--workers and --batch must be positive")
    import pixood
    try:
        if args.command == "detect":
            computed, skipped = run_detect(args)
            print(f"{computed + skipped} image(s) -> {args.output} ({computed} computed, {skipped} already done)")
        else:
            r = run_eval(args)
            print(f"{r['frames']} frame(s) of {args.dataset} ({r['subset']}), {r['runs']} run(s) -> {r['report']}")
            for row in r["rows"]:
                pct = {k: f"{100 * row[k]:6.2f}" for k in ("ap", "fpr95", "auroc")}
                print(f"  {row['run']:<28} {row['protocol']:<7} AP {pct['ap']}  FPR95 {pct['fpr95']}  AUROC "
                      f"{pct['auroc']}  ({row['compat']}; a constant score: AP {100 * row['constant_ap']:.2f})")
    except pixood.Error as err:
        print(f"Error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
