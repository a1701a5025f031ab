"""Reads a VGT run log (the CSV of `vgt launch --record` / `vgt simulate --record`).

The format is `controller::record`'s (docs there): `# key: value` metadata lines, then the
column header, then one row of numbers per control step. `read(path)` returns the metadata
(a dict), the column names and the rows (lists of floats, `nan` and `inf` as written).

Run as a program, it prints one JSON object describing the log: its metadata, its columns,
the number of rows, the rows per verdict code, and the last row's `t_s`, `stage` and
`verdict` (the Rust tests compare it with what they read themselves).
"""

import json
import math
import sys


def read(path):
    metadata = {}
    columns = None
    rows = []
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, start=1):
            line = line.rstrip("\n")
            if columns is None:
                if line.startswith("#"):
                    key, sep, value = line[1:].partition(":")
                    if not sep:
                        raise ValueError(f"{path}:{number}: a comment that is not `# key: value`")
                    metadata[key.strip()] = value.strip()
                    continue
                columns = line.split(",")
                continue
            values = [float(v) for v in line.split(",")]
            if len(values) != len(columns):
                raise ValueError(
                    f"{path}:{number}: {len(values)} values for {len(columns)} columns"
                )
            rows.append(values)
    if columns is None:
        raise ValueError(f"{path}: no column header")
    return metadata, columns, rows


def main():
    metadata, columns, rows = read(sys.argv[1])
    verdict = columns.index("verdict")
    per_verdict = {}
    for r in rows:
        code = str(int(r[verdict]))
        per_verdict[code] = per_verdict.get(code, 0) + 1
    last = rows[-1] if rows else None

    def number(v):
        return v if math.isfinite(v) else str(v)

    print(
        json.dumps(
            {
                "metadata": metadata,
                "columns": columns,
                "rows": len(rows),
                "per_verdict": per_verdict,
                "last": None
                if last is None
                else {
                    k: number(last[columns.index(k)]) for k in ("t_s", "stage", "verdict")
                },
            }
        )
    )


if __name__ == "__main__":
    main()
