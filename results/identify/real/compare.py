"""Compare the modes ``mstd-bench identify`` found in the measured records with the references.

For each identification NAME with both its record's ``reference_*.csv`` (reference.py) and
``NAME_modes.csv`` (``identify --format csv``), every reference mode is paired with the
identified mode nearest in frequency; ``comparison_NAME.csv`` and the markdown table ``comparison.md`` (in the README) are
written beside this file. Run from the repository root after analyse.sh's identify runs.
"""

import csv
from pathlib import Path

HERE = Path(__file__).parent
# (identification, reference): the hammer test is identified from its free response and, with
# --input, from its force and response.
RUNS = (("hammer", "hammer"), ("hammer_forced", "hammer"), ("slab", "slab"))


def rows(path):
    """The CSV file's rows as dictionaries."""
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def modes(path):
    """One row per identified mode (the CSV repeats a mode once per channel)."""
    seen = {}
    for r in rows(path):
        seen.setdefault(r["mode"], r)
    return list(seen.values())


def pair(name, record):
    """Reference modes with their nearest identified mode, as comparison rows."""
    ours = modes(HERE / f"{name}_modes.csv")
    out = []
    for ref in rows(HERE / f"reference_{record}.csv"):
        fr, zr = float(ref["frequency_hz"]), float(ref["damping"])
        m = min(ours, key=lambda r: abs(float(r["frequency_hz"]) - fr))
        f, z = float(m["frequency_hz"]), float(m["damping"])
        lo, hi = m.get("damping_ci_low", ""), m.get("damping_ci_high", "")
        out.append({"record": name, "mode": m["mode"], "reference_frequency_hz": fr,
                    "frequency_hz": f, "frequency_diff_pct": 100 * (f - fr) / fr,
                    "reference_damping": zr, "reference_damping_spread":
                        float(ref["damping_spread"]), "damping": z,
                    "damping_diff_points": 100 * (z - zr),
                    "damping_ci_low": lo, "damping_ci_high": hi,
                    "order": m["order"], "mpc": m.get("mpc", "")})
    return out


def markdown(table):
    """The README's comparison table."""
    lines = ["| record | mode | f ref (Hz) | f (Hz) | diff | ζ ref (%) | ζ (%) | 95 % interval (%) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in table:
        ci = (f"[{100 * float(r['damping_ci_low']):.3f}, {100 * float(r['damping_ci_high']):.3f}]"
              if r["damping_ci_low"] else "–")
        lines.append(
            f"| {r['record']} | {r['mode']} | {r['reference_frequency_hz']:.3f} | "
            f"{r['frequency_hz']:.3f} | {r['frequency_diff_pct']:+.3f} % | "
            f"{100 * r['reference_damping']:.3f} ± {100 * r['reference_damping_spread']:.3f} | "
            f"{100 * r['damping']:.3f} | {ci} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    table = []
    for name, record in RUNS:
        if not (HERE / f"{name}_modes.csv").exists():
            print(f"skipped: {name}_modes.csv not written (see analyse.sh)")
            continue
        part = pair(name, record)
        with open(HERE / f"comparison_{name}.csv", "w", encoding="utf-8", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(part[0]))
            w.writeheader()
            w.writerows(part)
        table += part
    (HERE / "comparison.md").write_text(markdown(table), encoding="utf-8")
    print(markdown(table))
