"""exo-bag: look at and repair the suite's rosbag2 bags without a ROS 2 install.

    exo-bag info BAG       files, span and per-topic counts from BAG/metadata.yaml (as `ros2 bag info`)
    exo-bag recover BAG    after a recorder was killed (SIGKILL, power loss): rewrite the readable part
                           of each unclosed split and rebuild BAG/metadata.yaml
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ruamel.yaml import YAML

from .bag import closed_bag_problem, recover, unclosed


def info_text(info: dict) -> str:
    start = info["starting_time"]["nanoseconds_since_epoch"] * 1e-9
    lines = [f"files:    {', '.join(info['relative_file_paths'])}",
             f"storage:  {info['storage_identifier']}, metadata version {info['version']}",
             f"duration: {info['duration']['nanoseconds'] * 1e-9:.3f} s from {start:.3f} s since the epoch",
             f"messages: {info['message_count']}"]
    for t in info["topics_with_message_count"]:
        m = t["topic_metadata"]
        lines.append(f"  {m['name']:28s} {m['type']:36s} {t['message_count']:8d}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="exo-bag", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("info", help="summary of a bag").add_argument("bag", type=Path)
    sub.add_parser("recover", help="repair a bag whose recorder was killed").add_argument("bag", type=Path)
    args = ap.parse_args(argv)
    try:
        if args.cmd == "recover":
            report = recover(args.bag)
            for name, (n, why) in report["recovered"].items():
                print(f"exo-bag: {name}: {n} messages recovered (reading stopped at: {why or 'end of file'})")
            if not report["recovered"]:
                print("exo-bag: no open split found; metadata.yaml rebuilt from the storage files")
            print(info_text(report["info"]))
        else:
            meta = args.bag / "metadata.yaml"
            if not meta.exists():
                raise FileNotFoundError(closed_bag_problem(args.bag))
            print(info_text(YAML(typ="safe").load(meta.read_text())["rosbag2_bagfile_information"]))
            for left in unclosed(args.bag):
                print(f"{left.name}{'/ (open split)' if left.is_dir() else ''} not in metadata.yaml: recording, "
                      f"or its recorder was killed (then `exo-bag recover {args.bag}`)")
    except (FileNotFoundError, ValueError) as exc:
        print(f"exo-bag: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
