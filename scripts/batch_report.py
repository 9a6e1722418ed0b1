#!/usr/bin/env python3
"""The report of a batch (scripts/batch --report OUT): every run of OUT/runs.tsv, from its
OUT/NAME/summary.json and the last line of OUT/NAME.log, into OUT/report.json, OUT/report.md and
OUT/report.png (ATE and frames per second per run). Runs whose names differ only in a `seed<N>`
part are also summarised together (mean ± σ of the ATE and fps). Exits 1 while any run has not
completed."""
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile


def last_line(path):
    try:
        with open(path, errors="replace") as f:
            lines = [l.strip() for l in f if l.strip()]
        return lines[-1] if lines else ""
    except OSError:
        return ""


def run_row(out, name):
    row = {"name": name, "completed": False, "error": None, "frames": None, "frames_tracked": None,
           "fps": None, "ate_percent": None, "loops_closed": None, "wall_s": None}
    try:
        with open(os.path.join(out, name, "summary.json")) as f:
            s = json.load(f)
    except (OSError, ValueError):
        s = {}
    row["completed"] = bool(s.get("completed", False))
    for key in ("frames", "frames_tracked", "fps", "loops_closed", "wall_s"):
        row[key] = s.get(key)
    if isinstance(s.get("ate"), dict):
        row["ate_percent"] = s["ate"].get("ate_percent_of_path")
    if not row["completed"]:
        line = last_line(os.path.join(out, name + ".log"))
        row["error"] = s.get("error") or (line if line.startswith("srslam:") else "") or "did not complete"
    return row


def seed_groups(rows):
    groups = {}
    for r in rows:
        key = re.sub(r"[-_.]?seed\d+", "", r["name"])
        if key != r["name"]:
            groups.setdefault(key, []).append(r)
    out = []
    for key, members in sorted(groups.items()):
        done = [r for r in members if r["completed"]]
        entry = {"group": key, "runs": len(members), "completed": len(done)}
        for field, label in (("ate_percent", "ate_percent"), ("fps", "fps")):
            values = [r[field] for r in done if r[field] is not None]
            entry[label + "_mean"] = statistics.mean(values) if values else None
            entry[label + "_std"] = statistics.stdev(values) if len(values) > 1 else (0.0 if values else None)
        out.append(entry)
    return out


def number(v, digits):
    return "–" if v is None else f"{v:.{digits}f}"


def write_markdown(path, rows, groups):
    lines = ["| run | completed | frames (tracked) | fps | ATE (% of path) | loops | wall (s) | error |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        frames = "–" if r["frames"] is None else f"{r['frames']} ({r['frames_tracked']})"
        error = (r["error"] or "").replace("|", "\\|")
        lines.append(f"| {r['name']} | {'yes' if r['completed'] else 'no'} | {frames} | {number(r['fps'], 1)} | "
                     f"{number(r['ate_percent'], 4)} | {r['loops_closed'] if r['loops_closed'] is not None else '–'} | "
                     f"{number(r['wall_s'], 1)} | {error} |")
    if groups:
        lines += ["", "| runs differing only in seed | completed | ATE mean ± σ (%) | fps mean ± σ |", "|---|---|---|---|"]
        for g in groups:
            lines.append(f"| {g['group']} | {g['completed']} / {g['runs']} | {number(g['ate_percent_mean'], 4)} ± "
                         f"{number(g['ate_percent_std'], 4)} | {number(g['fps_mean'], 1)} ± {number(g['fps_std'], 1)} |")
    with open(path + ".tmp", "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(path + ".tmp", path)


def write_plot(path, rows):
    done = [r for r in rows if r["completed"]]
    if not done:
        return
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "runs.dat")
        with open(data, "w") as f:
            for i, r in enumerate(done):
                ate = r["ate_percent"] if r["ate_percent"] is not None else float("nan")
                f.write(f"{i} \"{r['name']}\" {ate} {r['fps'] or 0}\n")
        script = f"""set terminal pngcairo size 900,500
set output '{path}.tmp.png'
set title 'srslam batch: ATE and frames per second per run'
set style data histograms
set style fill solid 0.6
set boxwidth 0.4
set xtics rotate by -30
set ylabel 'ATE (% of path)'
set y2label 'frames per second'
set y2tics
set ytics nomirror
plot '{data}' using ($1-0.2):3:xtic(2) with boxes title 'ATE', '' using ($1+0.2):4 axes x1y2 with boxes title 'fps'
"""
        try:
            subprocess.run(["gnuplot"], input=script, text=True, check=True, capture_output=True)
            os.replace(path + ".tmp.png", path)
        except (OSError, subprocess.CalledProcessError) as e:
            print(f"batch: {path}: gnuplot failed: {e}", file=sys.stderr)


def main():
    if len(sys.argv) != 2:
        print("usage: batch_report.py OUT", file=sys.stderr)
        return 2
    out = sys.argv[1]
    runs = os.path.join(out, "runs.tsv")
    try:
        with open(runs) as f:
            names = [l.split("\t")[0] for l in f if l.strip()]
    except OSError:
        print(f"batch: {runs}: cannot read (is {out} the OUT of scripts/batch?)", file=sys.stderr)
        return 2
    rows = [run_row(out, n) for n in names]
    groups = seed_groups(rows)
    report = {"runs": rows}
    if groups:
        report["seed_groups"] = groups
    with open(os.path.join(out, "report.json.tmp"), "w") as f:
        json.dump(report, f, indent=2)
        f.write("\n")
    os.replace(os.path.join(out, "report.json.tmp"), os.path.join(out, "report.json"))
    write_markdown(os.path.join(out, "report.md"), rows, groups)
    write_plot(os.path.join(out, "report.png"), rows)
    failed = [r for r in rows if not r["completed"]]
    print(f"batch: {len(rows) - len(failed)} of {len(rows)} runs complete; report in {out}/report.md")
    for r in failed:
        print(f"batch: {r['name']}: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
