"""``batch INPUT… --out DIR``: one harness command over many meshes, in parallel worker processes."""

import glob
import os
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor, as_completed

from .. import cli
from ..errors import Refused
from ..launch import harness_command
from ..scene import MESH_SUFFIXES

NEEDS_BLENDER = False  # each job runs the harness in a process of its own
OUTPUT_SUFFIX = {"info": None, "parameterize": ".obj", "bake": ".exr", "compress": ".owv"}


def add_parser(sub):
    parser = sub.add_parser("batch", help="run a command on many meshes in parallel, with a summary",
                            description="Run COMMAND on every mesh named by INPUT (files, globs or folders) in "
                                        "worker processes; write one report per input and summary.json to --out. "
                                        "Keeps going past refused files; exits 2 if any was refused.")
    parser.add_argument("inputs", nargs="+", metavar="INPUT",
                        help=f"mesh files ({', '.join(MESH_SUFFIXES)}), globs or folders")
    parser.add_argument("--command", dest="batch_command", choices=sorted(OUTPUT_SUFFIX), default="compress",
                        help="harness command to run on each mesh (default compress)")
    parser.add_argument("--out", required=True, help="folder for outputs, per-input reports and summary.json")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: cores)")
    parser.add_argument("--close-holes", action="store_true", help="passed on to every command")
    parser.add_argument("--report", metavar="PATH", help="also write the summary to PATH")
    return parser


def expand(inputs):
    """Mesh files named by files, globs and folders, sorted, without duplicates."""
    found = []
    for item in inputs:
        if os.path.isdir(item):
            found += [os.path.join(item, n) for n in os.listdir(item) if n.lower().endswith(MESH_SUFFIXES)]
        elif any(c in item for c in "*?["):
            found += glob.glob(item)
        else:
            found.append(item)
    return sorted(dict.fromkeys(os.path.abspath(p) for p in found))


def _one(command, path, out, close_holes):
    stem = os.path.splitext(os.path.basename(path))[0]
    report = os.path.join(out, f"{stem}.json")
    argv = harness_command() + [command, path, "--report", report]
    if OUTPUT_SUFFIX[command]:
        argv += ["--out", os.path.join(out, stem + OUTPUT_SUFFIX[command])]
    if close_holes:
        argv.append("--close-holes")
    started = time.perf_counter()
    result = subprocess.run(argv, capture_output=True, text=True,
                            cwd=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    lines = [l for l in result.stderr.strip().splitlines() if l.startswith(f"octawave {command}:")]
    reason = lines[-1].split("refused: ", 1)[-1] if lines else (result.stderr.strip().splitlines() or [""])[-1]
    status = {0: "ok", 2: "refused"}.get(result.returncode, "error")
    return {"input": path, "status": status, "exit": result.returncode, "seconds": time.perf_counter() - started,
            "report": report if os.path.exists(report) else None, "reason": None if status == "ok" else reason}


def run(args):
    if args.jobs < 1:
        raise Refused(f"--jobs must be at least 1, not {args.jobs}")
    paths = expand(args.inputs)
    if not paths:
        raise Refused("no mesh files match the inputs")
    os.makedirs(args.out, exist_ok=True)
    results = []
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:  # each worker waits on its own process
        futures = [pool.submit(_one, args.batch_command, p, args.out, args.close_holes) for p in paths]
        for done, future in enumerate(as_completed(futures), start=1):
            r = future.result()
            results.append(r)
            note = f" — {r['reason']}" if r["reason"] else ""
            print(f"[{done}/{len(paths)}] {r['status']:<7} {os.path.basename(r['input'])} ({r['seconds']:.1f} s){note}",
                  flush=True)
    results.sort(key=lambda r: r["input"])
    print("\n| input | status | seconds | reason |\n|---|---|---|---|")
    for r in results:
        print(f"| {os.path.basename(r['input'])} | {r['status']} | {r['seconds']:.1f} | {r['reason'] or ''} |")
    summary = {"command": "batch", "batch_command": args.batch_command, "results": results}
    cli.write_report(os.path.join(args.out, "summary.json"), summary)
    failed = [r for r in results if r["status"] != "ok"]
    if failed:
        raise Refused(f"{len(failed)} of {len(results)} inputs failed or were refused (see summary.json)", summary)
    return summary
