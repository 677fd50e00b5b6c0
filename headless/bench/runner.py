"""Run benchmarks, print their tables as Markdown and write them as JSON."""

import argparse
import importlib
import json
import os
import platform
import time

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.environ.get("OCTAWAVE_DATA", os.path.join(os.path.dirname(REPO), "shared", "data"))
BENCHMARKS = ("validate", "parameterize", "geometry_image", "codec", "sequence", "deform", "fuzz", "scale")


def markdown(table):
    """A table as Markdown text; floats get 4 significant digits."""
    def cell(value):
        return f"{value:.4g}" if isinstance(value, float) else str(value)

    lines = [f"### {table['title']}", "", "| " + " | ".join(table["columns"]) + " |",
             "|" + "|".join("---" for _ in table["columns"]) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in table["rows"]]
    return "\n".join(lines) + "\n"


def machine():
    return {"python": platform.python_version(), "machine": platform.machine(), "cores": os.cpu_count(),
            "date": time.strftime("%Y-%m-%d %H:%M:%S")}


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m headless.bench", description=__doc__)
    parser.add_argument("names", nargs="*", metavar="NAME", help=f"benchmarks to run (default: all of {', '.join(BENCHMARKS)})")
    parser.add_argument("--out", default=os.path.join(REPO, "out", "bench"), help="folder for NAME.json")
    parser.add_argument("--plots", help="folder for the PNG plots (default: the --out folder)")
    parser.add_argument("--data", default=DATA, help="shared data folder")
    parser.add_argument("--quick", action="store_true", help="smaller inputs, for a smoke run")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(BENCHMARKS))
    if unknown:
        parser.error(f"unknown benchmark {unknown[0]} (choose from {', '.join(BENCHMARKS)})")
    args.plots = args.plots or args.out
    os.makedirs(args.out, exist_ok=True)
    os.makedirs(args.plots, exist_ok=True)
    for name in args.names or BENCHMARKS:
        module = importlib.import_module(f".{name}", __package__)
        started = time.perf_counter()
        tables = module.run(args)
        for table in tables:
            print(markdown(table))
        result = {"benchmark": name, "description": module.DESCRIPTION, "machine": machine(),
                  "seconds": time.perf_counter() - started, "tables": tables}
        path = os.path.join(args.out, f"{name}.json")
        with open(path, "w", encoding="utf-8") as handle:
            json.dump(result, handle, indent=2)
        print(f"wrote {os.path.relpath(path)}\n")
    return 0
